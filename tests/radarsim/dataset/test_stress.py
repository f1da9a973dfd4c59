"""Stress sweeps: matched geometry and walks, only the swept property changes."""

import json

import numpy as np
import pytest

from radarcore.data import RadarHDDataset
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.stress import run_stress
from radarsim.dataset.world import build_world
from radarsim.scene.trajectory import Trajectory

SMALL = dict(preset="office_default", trajectories=1, frames=2, rays=20_000, max_depth=2, workers=1)


def test_material_share_sweep_keeps_geometry_and_walks(tmp_path):
    base = GenerateConfig(out=str(tmp_path / "s"), **SMALL)
    manifest = run_stress(base, "metal_share", [0.0, 1.0], progress=False)
    assert [e["value"] for e in manifest["datasets"]] == [0.0, 1.0]
    scene_a, scene_b = (build_world(base.model_copy(update={"overrides": {"office.metal_share": v}}), 0).scene
                        for v in (0.0, 1.0))
    assert np.array_equal(scene_a.vertices_m, scene_b.vertices_m)  # same geometry
    metal = [sum(s.materials[i].name == "metal" for i in s.face_material) for s in (scene_a, scene_b)]
    assert metal[1] > metal[0]  # only the materials changed
    poses = [Trajectory.read_tum(tmp_path / "s" / f"metal_share={v:g}" / "meta" / "900" / "poses.tum").positions_m
             for v in (0.0, 1.0)]
    assert np.array_equal(poses[0], poses[1])  # same walk
    for v in (0.0, 1.0):
        ds = RadarHDDataset.open(tmp_path / "s" / f"metal_share={v:g}")
        assert ds.frames == {"900": [0, 1]}
        assert (tmp_path / "s" / f"metal_share={v:g}" / "multipath" / "M_900_0.png").exists()
    assert json.loads((tmp_path / "s" / "sweep.json").read_text())["parameter"] == "metal_share"


def test_depth_sweep_changes_multipath_only(tmp_path):
    # a walk that starts 0.45 m from the furniture, where 20k rays at depth 2 find multipath in frame 0
    base = GenerateConfig(out=str(tmp_path / "d"), **SMALL, walk_min_clearance_m=0.45)
    run_stress(base, "max_depth", [1, 2], progress=False)
    from PIL import Image

    labels = [np.asarray(Image.open(tmp_path / "d" / f"max_depth={d}" / "multipath" / "M_900_0.png"))
              for d in (1, 2)]
    assert labels[0].max() == 0  # one bounce: no multipath energy anywhere
    assert labels[1].max() > 0


def test_bad_sweeps():
    base = GenerateConfig(out="unused", **SMALL)
    with pytest.raises(ValueError, match="cannot sweep 'colour'"):
        run_stress(base, "colour", [1.0], progress=False)
    with pytest.raises(ValueError, match="office knob"):
        run_stress(base.model_copy(update={"mesh": "x.glb"}), "metal_share", [0.5], progress=False)


def test_material_knobs_act_on_a_user_mesh(tmp_path):
    """office.roughness_scale, diffuse_scale and transmission scale a mesh's materials exactly as an
    office's (radarsim.scene.materials.scaled_material); realism defaults included."""
    from radarsim.scene.materials import default_library
    from radarsim.scene.meshes import box_mesh, write_meshes

    write_meshes(tmp_path / "wall.glb", [("wall", *box_mesh([3, 0, 1], [0.1, 4, 2]), "plasterboard")])
    base = GenerateConfig(out=str(tmp_path / "out"), mesh=str(tmp_path / "wall.glb"), realism_defaults=False)
    plasterboard = default_library()["plasterboard"]
    (plain,) = build_world(base, 0).scene.materials
    assert plain == plasterboard
    knobs = {"office.roughness_scale": 2.0, "office.diffuse_scale": 3.0, "office.transmission": 0.0,
             "office.permittivity_scale": 1.5}
    (scaled,) = build_world(base.model_copy(update={"overrides": knobs}), 0).scene.materials
    assert scaled.roughness_deg == pytest.approx(2 * plasterboard.roughness_deg)
    assert scaled.diffuse_fraction == pytest.approx(min(3 * plasterboard.diffuse_fraction, 1.0))
    assert plasterboard.thickness_m > 0 and scaled.thickness_m == 0.0
    # the complex permittivity scales as a whole: ε' and σ, so the loss tangent stays
    assert scaled.relative_permittivity == pytest.approx(1.5 * plasterboard.relative_permittivity)
    assert scaled.conductivity_s_per_m == pytest.approx(1.5 * plasterboard.conductivity_s_per_m)
    loss = scaled.permittivity(77e9).imag / scaled.permittivity(77e9).real
    assert loss == pytest.approx(plasterboard.permittivity(77e9).imag / plasterboard.permittivity(77e9).real)


def test_permittivity_scale_keeps_a_physical_permittivity():
    from radarsim.scene.materials import default_library, scaled_material

    for material in default_library().values():
        assert scaled_material(material, permittivity_scale=0.01).relative_permittivity >= 1.0
