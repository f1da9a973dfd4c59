"""Floor plans from 2-D scan points: walls, obstacles and their meshes, against the rooms that made
the points."""

import numpy as np
import pytest

pytest.importorskip("skimage")

from radarsim.scene.floorplan import Floorplan, FloorplanSettings, fit_floorplan, occupied_cells  # noqa: E402
from radarsim.scene.materials import default_library  # noqa: E402
from radarsim.scene.meshes import build_scene, load_scene, write_meshes  # noqa: E402

CELL_M = FloorplanSettings().cell_m
#: a fitted wall's end lies within a cell and a half of the true corner (cells quantise the points)
END_TOL_M = 1.5 * CELL_M


def wall_points(rng, a, b, n=4000, noise_m=0.01):
    t = rng.uniform(0, 1, (n, 1))
    return np.asarray(a) + t * (np.asarray(b) - np.asarray(a)) + noise_m * rng.standard_normal((n, 2))


def room(rng, pillar=(3.0, 2.0)):
    corners = [(0, 0), (6, 0), (6, 4), (0, 4)]
    walls = [(corners[k], corners[(k + 1) % 4]) for k in range(4)]
    points = [wall_points(rng, a, b) for a, b in walls]
    points.append(np.asarray(pillar) + 0.03 * rng.standard_normal((500, 2)))  # a post: a small blob
    points.append(rng.uniform(0, 1, (200, 2)) * [6, 4])  # stray points: fewer than min_hits per cell
    return walls, np.vstack(points)


def _matches(segment, a, b):
    ends = np.array([segment.start, segment.end])
    return min(np.abs(ends - [a, b]).max(), np.abs(ends - [b, a]).max())


def test_a_rectangular_room_gives_its_four_walls_and_the_post():
    rng = np.random.default_rng(0)
    walls, points = room(rng)
    plan = fit_floorplan(points, np.array([[1.0, 1.0], [5.0, 3.0]]))
    assert len(plan.segments) == 4
    for a, b in walls:
        assert min(_matches(s, a, b) for s in plan.segments) < END_TOL_M
    (lo, hi), = plan.objects
    assert np.all(lo <= [3.0, 2.0]) and np.all(hi >= [3.0, 2.0]) and np.all(hi - lo < 0.3)
    assert plan.explained_share > 0.99
    assert all(s.rms_m < CELL_M for s in plan.segments)  # 1 cm noise on 5 cm cells


def test_walls_are_slabs_behind_the_line_seen_from_the_walk():
    """The face the walk saw sits on the fitted line; the wall's thickness lies beyond it."""
    rng = np.random.default_rng(1)
    walls, points = room(rng)
    plan = fit_floorplan(points, np.array([[3.0, 1.0]]))
    meshes = {name: v for name, v, f, material in plan.meshes()}
    south = next(k for k, s in enumerate(plan.segments) if max(abs(s.start[1]), abs(s.end[1])) < 0.1)
    segment = plan.segments[south]
    d = (segment.end - segment.start) / segment.length_m
    normal = np.array([-d[1], d[0]]) * np.sign(d[0])  # towards +y: into the room, where the walk is
    offset = meshes[f"wall_{south}"][:, :2] @ normal
    assert offset.max() == pytest.approx(segment.start @ normal, abs=1e-9)  # the face is on the line
    assert offset.max() - offset.min() == pytest.approx(plan.settings.wall_thickness_m, abs=1e-9)
    z = meshes[f"wall_{south}"][:, 2]
    assert (z.min(), z.max()) == (pytest.approx(0.0), pytest.approx(plan.settings.height_m))


def test_plan_meshes_round_trip_through_glb_with_their_materials(tmp_path):
    rng = np.random.default_rng(2)
    _, points = room(rng)
    plan = fit_floorplan(points, np.array([[1.0, 1.0]]), FloorplanSettings(metal_share=1.0))
    meshes = plan.meshes()
    materials = {name.split("_")[0]: material for name, *_, material in meshes}
    assert materials == {"wall": "plasterboard", "obstacle": "metal", "floor": "carpet", "ceiling": "ceiling_board"}
    built = build_scene(meshes, default_library())
    loaded = load_scene(write_meshes(tmp_path / "twin.glb", meshes))
    assert loaded.n_faces == built.n_faces
    assert sorted(loaded.material_names()) == sorted(built.material_names())
    assert np.allclose(np.sort(loaded.vertices_m, axis=0), np.sort(built.vertices_m, axis=0), atol=1e-5)


def test_clutter_wider_than_object_max_is_boxed_tile_by_tile():
    rng = np.random.default_rng(3)
    blob = rng.uniform([1.0, 1.0], [2.0, 1.4], (20000, 2))  # a 1 m × 0.4 m desk seen as a filled patch
    plan = fit_floorplan(blob, np.zeros((1, 2)), FloorplanSettings(min_line_cells=10_000))  # no lines
    assert plan.segments == [] and len(plan.objects) >= 2
    assert all(np.all(hi - lo <= plan.settings.object_max_m) for lo, hi in plan.objects)
    assert plan.explained_share == 1.0


def test_occupied_cells_count_hits_and_empty_plans_are_empty():
    points = np.array([[0.01, 0.01], [0.02, 0.02], [0.03, 0.04], [1.0, 1.0]])
    assert np.allclose(occupied_cells(points, 0.05, 3), [[0.025, 0.025]])
    plan = fit_floorplan(np.zeros((0, 2)), np.zeros((0, 2)))
    assert isinstance(plan, Floorplan) and plan.segments == [] and plan.objects == []
    assert [name for name, *_ in plan.meshes()] == ["floor", "ceiling"]


def test_an_unknown_wall_material_is_refused_before_any_fit():
    with pytest.raises(ValueError, match="unknown radar material 'drywall'"):
        fit_floorplan(np.zeros((0, 2)), np.zeros((0, 2)), FloorplanSettings(wall_material="drywall"))


def test_free_space_carving_drops_what_the_scans_looked_through():
    """A blob that three scans hit but six later scans see through (a person walking by) is not a
    wall; the walls those scans hit stay."""
    rng = np.random.default_rng(4)
    origins = np.array([[1.0, 2.0]] * 9)
    wall = [wall_points(rng, (5, 0), (5, 4), n=400) for _ in range(9)]  # every scan hits the wall at x = 5
    person = [np.array([3.0, 2.0]) + 0.02 * rng.standard_normal((30, 2)) for _ in range(3)]  # three scans hit
    points = np.vstack(wall + person)
    scans = np.concatenate([np.full(400, k) for k in range(9)] + [np.full(30, k) for k in range(3)])
    kept = occupied_cells(points, CELL_M, 3, scans)
    carved = occupied_cells(points, CELL_M, 3, scans, origins, carve_every=1)
    near_person = np.linalg.norm(kept - [3.0, 2.0], axis=1) < 0.1
    assert near_person.any()  # without carving the person is a cell cluster
    assert not (np.linalg.norm(carved - [3.0, 2.0], axis=1) < 0.1).any()
    assert np.sum(np.abs(carved[:, 0] - 5.0) < 0.06) >= 0.9 * np.sum(np.abs(kept[:, 0] - 5.0) < 0.06)


def test_priors_add_frame_posts_at_wall_ends_and_a_grid_of_ceiling_lights():
    """What the lidar slice cannot see (FloorplanSettings): a metal post at each end of each wall,
    inside the room on the wall's seen face, and metal lights on a grid just below the ceiling."""
    from dataclasses import replace

    rng = np.random.default_rng(2)
    _, points = room(rng)
    plan = fit_floorplan(points, np.array([[1.0, 1.0], [5.0, 3.0]]))
    plan = replace(plan, settings=replace(plan.settings, frame_post_m=0.06, ceiling_light_spacing_m=2.0))
    groups = {name: (v, material) for name, v, f, material in plan.meshes()}
    posts = [v for name, (v, m) in groups.items() if name.startswith("frame_post_")]
    assert len(posts) == 2 * len(plan.segments) == 8
    assert all(groups[n][1] == "metal" for n in groups if n.startswith(("frame_post_", "ceiling_light_")))
    for v in posts:
        centre = v[:, :2].mean(axis=0)
        assert np.all((centre > -END_TOL_M) & (centre < np.array([6.0, 4.0]) + END_TOL_M))  # on the seen face
        assert np.ptp(v[:, 0]) == pytest.approx(0.06) and np.ptp(v[:, 2]) == pytest.approx(plan.settings.height_m)
    lo, hi = plan.bounds()
    expected = np.prod([len(np.arange(lo[i] + 1.0, hi[i], 2.0)) for i in range(2)])
    lights = [v for name, (v, m) in groups.items() if name.startswith("ceiling_light_")]
    assert len(lights) == expected > 0
    assert all(v[:, 2].max() == pytest.approx(plan.settings.height_m) for v in lights)
    default = {name for name, *_ in fit_floorplan(points, np.array([[1.0, 1.0]])).meshes()}
    assert not any(n.startswith(("frame_post_", "ceiling_light_")) for n in default)
