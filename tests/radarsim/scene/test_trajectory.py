"""Trajectories: walks stay in free space within their speed bounds, static viewpoints, the walking
band, TUM files round trip and bad pose files name the pose."""

from pathlib import Path

import numpy as np
import pytest

from radarcore.poses import read_tum_rows
from radarsim.scene.office import generate_office, load_preset
from radarsim.scene.trajectory import (
    GRID_M,
    WALKING_BAND_M,
    Trajectory,
    WalkConfig,
    blocks_walking,
    free_space,
    static_trajectory,
    walk,
)

TUM_POSITION_TOL_M = 1e-6  #: TUM files keep six decimals
TUM_YAW_TOL_RAD = 1e-5  #: yaw from six-decimal quaternion components
SPEED_TOL_M_PER_S = 1e-6


def static_pose_file(path: Path, n: int = 4, rate_hz: float = 20.0) -> Path:
    """A TUM file of ``n`` identical poses at ``rate_hz``."""
    static_trajectory([2.0, 2.0, 1.0], 0.0, n, rate_hz).write_tum(path)
    return path


def edit_tum_line(path: Path, line: int, column: int, value: str) -> None:
    """Replace value ``column`` of pose ``line`` (0-based, comments not counted) of a TUM file."""
    rows = [r for r in path.read_text().splitlines() if not r.startswith("#")]
    fields = rows[line].split()
    fields[column] = value
    rows[line] = " ".join(fields)
    path.write_text("\n".join(rows) + "\n")


def test_walks_stay_in_free_space():
    office = generate_office(load_preset("office_default"))
    obstacles = office.obstacles_2d()
    extent = (office.config.width_m, office.config.depth_m)
    config = WalkConfig(duration_s=30, seed=7)
    trajectory = walk(obstacles, extent, config)
    assert len(trajectory) == 600
    cells = np.round(trajectory.positions_m[:, :2] / GRID_M).astype(int)
    clearance_map = free_space(obstacles, extent, config.clearance_m - GRID_M)  # one cell of rounding
    assert clearance_map[cells[:, 0], cells[:, 1]].all()
    speeds = np.linalg.norm(np.diff(trajectory.positions_m, axis=0), axis=1) * config.rate_hz
    assert speeds.max() <= config.max_speed_m_per_s + SPEED_TOL_M_PER_S
    moving = speeds[speeds > 0.05]
    assert moving.min() >= config.min_speed_m_per_s - SPEED_TOL_M_PER_S and (speeds < 1e-9).any()  # stops and turns


def test_a_slower_walk_keeps_its_speed_bound():
    office = generate_office(load_preset("single_room"))
    config = WalkConfig(duration_s=10, min_speed_m_per_s=0.2, max_speed_m_per_s=0.5, seed=3)
    trajectory = walk(office.obstacles_2d(), (office.config.width_m, office.config.depth_m), config)
    speeds = np.linalg.norm(np.diff(trajectory.positions_m, axis=0), axis=1) * config.rate_hz
    assert speeds.max() <= config.max_speed_m_per_s + SPEED_TOL_M_PER_S
    assert np.allclose(np.diff(trajectory.times_s), 1 / config.rate_hz)
    assert np.all(trajectory.positions_m[:, 2] == config.sensor_height_m)


def test_static_trajectory_stands_still():
    trajectory = static_trajectory([1.0, 2.0, 1.5], 30.0, 5, rate_hz=10.0)
    assert len(trajectory) == 5
    assert np.allclose(trajectory.times_s, np.arange(5) / 10.0)
    assert np.all(trajectory.positions_m == [1.0, 2.0, 1.5]) and np.allclose(trajectory.yaw_rad, np.radians(30.0))
    assert all(np.array_equal(trajectory.velocity(i), np.zeros(3)) for i in range(5))
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    assert np.allclose(trajectory.rotation(0)[:, 0], [c, s, 0.0])  # x forward along the yaw


def test_tum_round_trip(tmp_path):
    office = generate_office(load_preset("single_room"))
    original = walk(office.obstacles_2d(), (office.config.width_m, office.config.depth_m),
                    WalkConfig(duration_s=5, seed=1))
    path = tmp_path / "sub" / "walk.tum"
    original.write_tum(path)  # creates the folder
    assert path.read_text().startswith("# t x y z qx qy qz qw\n")
    back = Trajectory.read_tum(path)
    assert len(back) == len(original)
    assert np.allclose(back.times_s, original.times_s, atol=TUM_POSITION_TOL_M)
    assert np.allclose(back.positions_m, original.positions_m, atol=TUM_POSITION_TOL_M)
    wrapped = (back.yaw_rad - original.yaw_rad + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(wrapped).max() < TUM_YAW_TOL_RAD
    rows = read_tum_rows(path)  # the same reader radarhd's odometry uses
    assert rows.shape == (len(original), 8) and np.allclose(np.linalg.norm(rows[:, 4:], axis=1), 1, atol=1e-5)


@pytest.mark.parametrize("line, column, value, message", [
    (2, 1, "nan", r"pose 3 has a NaN or infinite value"),
    (2, 0, "0.0", r"timestamps must increase; pose 3 \(t = 0.000000 s\) does not come after pose 2"),
    (1, 0, "0.0", r"timestamps must increase; pose 2"),
    (0, 7, "0", r"pose 1 has a quaternion of norm 0, not a rotation"),
])
def test_bad_pose_files_name_the_pose(tmp_path, line, column, value, message):
    path = static_pose_file(tmp_path / "walk.tum")
    edit_tum_line(path, line, column, value)
    with pytest.raises(ValueError, match=message):
        Trajectory.read_tum(path)


def test_pose_file_with_the_wrong_columns_is_named(tmp_path):
    path = tmp_path / "short.tum"
    path.write_text("0.0 1 2 3\n0.05 1 2 3\n")
    with pytest.raises(ValueError, match=r"short.tum: TUM lines need 8 values .* got 4"):
        Trajectory.read_tum(path)


def test_walking_band():
    low, high = WALKING_BAND_M
    assert not blocks_walking(-0.05, 0.0)  # the floor slab
    assert blocks_walking(0.72, 0.75)  # a desk top
    assert not blocks_walking(2.1, 2.8)  # a door lintel
    assert blocks_walking(0.0, 2.8)  # a wall
    assert not blocks_walking(high + 0.1, high + 0.5) and not blocks_walking(0.0, low)
    assert blocks_walking(10.72, 10.75, floor_m=10.0) and not blocks_walking(0.72, 0.75, floor_m=10.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_walks_keep_to_the_middle_of_a_corridor(seed):
    """A 2.4 m corridor around a 5.2 m block (centre line 1.2 m from both sides): with the preferred
    clearance of 1 m, 90 % of poses lie ≥ 0.85 m from the nearest obstacle (the grid's 0.1 m cells
    and the turns in place at corners take the rest); shortest paths (preference 0) hug the block
    at the 0.45 m minimum, so the same check fails for them."""
    from radarsim.scene.trajectory import obstacle_distance

    obstacles, extent = [(np.array([2.4, 2.4]), np.array([7.6, 7.6]))], (10.0, 10.0)
    distance = obstacle_distance(obstacles, extent)
    p10 = {}
    for preferred in (1.0, 0.0):
        trajectory = walk(obstacles, extent, WalkConfig(duration_s=30, seed=seed, preferred_clearance_m=preferred))
        cells = np.round(trajectory.positions_m[:, :2] / GRID_M).astype(int)
        p10[preferred] = np.percentile(distance[cells[:, 0], cells[:, 1]], 10)
    assert p10[1.0] >= 0.85
    assert p10[0.0] < 0.6


def test_a_room_too_small_for_a_leg_still_gives_every_pose():
    """A 2 m × 2 m room has no waypoint 3 m away: the walk goes to the farthest cell and on."""
    trajectory = walk([], (2.0, 2.0), WalkConfig(duration_s=5, seed=0))
    assert len(trajectory) == 100 and np.isfinite(trajectory.positions_m).all()


@pytest.mark.parametrize("minimum", [0.45, 0.8])
def test_generate_walks_keep_the_minimum_clearance(minimum):
    """``generate --walk-min-clearance``: through ``GenerateConfig`` and ``trajectory_for``, no pose of
    a 30 s walk around a block comes nearer to it (or to the floor's edge) than the minimum, within
    the grid's 0.1 m cells (distances are measured between cell centres)."""
    from radarsim.dataset.config import GenerateConfig
    from radarsim.dataset.world import World, trajectory_for
    from radarsim.scene.trajectory import obstacle_distance

    obstacles, extent = [(np.array([2.4, 2.4]), np.array([7.6, 7.6]))], (10.0, 10.0)
    config = GenerateConfig(out="unused", frames=600, walk_min_clearance_m=minimum, seed=5)
    trajectory = trajectory_for(config, 0, World(None, obstacles, extent, np.zeros(3)))
    cells = np.round(trajectory.positions_m[:, :2] / GRID_M).astype(int)
    nearest = obstacle_distance(obstacles, extent)[cells[:, 0], cells[:, 1]].min()
    assert minimum - GRID_M <= nearest < minimum + 0.5  # kept, and the walk still goes round the block
