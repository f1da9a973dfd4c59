"""Odometry and mapping: evo metrics on known cases, KISS-ICP on scans of a 2-D room."""

import numpy as np
import pytest

pytest.importorskip("kiss_icp")
pytest.importorskip("evo")

from radarapps.experiments.odometry import (  # noqa: E402
    accumulate_map,
    image_to_cloud,
    kiss_icp_poses,
    map_error_m,
    trajectory_errors,
)
from radarcore.geometry import points_to_polar_image  # noqa: E402

ATE_TOL_M = 1e-6


def planar_poses(xy, yaw):
    poses = np.tile(np.eye(4), (len(xy), 1, 1))
    c, s = np.cos(yaw), np.sin(yaw)
    poses[:, 0, 0], poses[:, 0, 1], poses[:, 1, 0], poses[:, 1, 1] = c, -s, s, c
    poses[:, :2, 3] = xy
    return poses


def test_errors_are_zero_for_a_rigidly_moved_copy():
    t = np.linspace(0, 10, 101)
    reference = planar_poses(np.column_stack([0.3 * t, np.sin(t)]), 0.1 * t)
    moved = np.eye(4)
    moved[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    moved[:3, 3] = [5, -2, 1]
    errors = trajectory_errors(t, reference, np.einsum("ij,njk->nik", moved, reference))
    assert errors.ate_rmse_m == pytest.approx(0.0, abs=ATE_TOL_M)
    assert errors.rpe_rmse_m == pytest.approx(0.0, abs=ATE_TOL_M)


def test_ate_of_a_known_offset_path():
    """A circular path whose radial error alternates ±e: the best alignment is the identity, so
    ATE = e."""
    t = np.arange(100) * 0.05
    radius = 4.0 + np.where(np.arange(100) % 2 == 0, 0.05, -0.05)
    reference = planar_poses(4.0 * np.column_stack([np.cos(t), np.sin(t)]), t)
    estimate = planar_poses(radius[:, None] * np.column_stack([np.cos(t), np.sin(t)]), t)
    assert trajectory_errors(t, reference, estimate).ate_rmse_m == pytest.approx(0.05, abs=1e-4)


def room_scan(pose_xy, yaw, walls, n_rays=720, max_range=10.0):
    """2-D lidar scan of wall segments from a pose: points in the sensor frame."""
    angles = np.linspace(-np.pi, np.pi, n_rays, endpoint=False) + yaw
    d = np.stack([np.cos(angles), np.sin(angles)], 1)
    best = np.full(n_rays, np.inf)
    for a, b in walls:
        e = b - a
        denom = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = a - pose_xy
            t = (rel[0] * (-e[1]) - rel[1] * (-e[0])) / denom
            u = (d[:, 0] * rel[1] - d[:, 1] * rel[0]) / denom
        ok = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.where(ok & (t < best), t, best)
    hit = best < max_range
    world = pose_xy + d[hit] * best[hit, None]
    c, s = np.cos(yaw), np.sin(yaw)
    local = (world - pose_xy) @ np.array([[c, -s], [s, c]])
    return local


def test_kiss_icp_follows_a_walk_through_a_room_from_radarhd_lidar_images():
    corners = np.array([[-1, -3], [9, -3], [9, 4], [4, 4], [4, 2], [-1, 2]], float)
    walls = [(corners[i], corners[(i + 1) % len(corners)]) for i in range(len(corners))]
    walls += [(np.array([2.0, -1.0]), np.array([2.5, -1.0])), (np.array([6.0, 0.5]), np.array([6.0, 1.5]))]
    n = 120
    t = np.arange(n) / 20
    xy = np.column_stack([0.5 + 0.6 * t * 1.0, 0.3 * np.sin(0.8 * t)])
    yaw = 0.15 * np.sin(0.5 * t)
    clouds = []
    for p, a in zip(xy, yaw, strict=True):
        local = room_scan(p, a, walls)
        local = local[local[:, 0] > 0]  # RadarHD images cover the forward half
        image = points_to_polar_image(local[:, 0], local[:, 1], np.ones(len(local)), 512)  # forward half only
        clouds.append(image_to_cloud(image))
    first = np.linalg.inv(planar_poses(xy[:1], yaw[:1])[0])
    reference = np.einsum("ij,njk->nik", first, planar_poses(xy, yaw))
    estimate = kiss_icp_poses(clouds)
    errors = trajectory_errors(t, reference, estimate)
    path = np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))
    assert path > 3.0
    assert errors.ate_rmse_m < 0.1  # a few RadarHD pixels (4.2 cm range bins)
    truth_map = accumulate_map(clouds, reference)
    assert map_error_m(accumulate_map(clouds, estimate, errors.alignment), truth_map) < 0.1
    assert map_error_m(truth_map, truth_map) == 0.0


def test_real_capture_without_poses_is_scored_against_the_lidar_odometry(tmp_path):
    """A capture with no meta/<traj>/poses.tum (the real data): --reference auto falls back to KISS-ICP
    on its lidar images, which recovers the walk, and scores CFAR against it; lidar is not a source."""
    import json

    from typer.testing import CliRunner

    from radarapps.experiments.odometry import REAL_FRAME_PERIOD_S, lidar_reference_tum, poses_from_tum
    from radarapps.hd_cli import app
    from radarcore.data import RadarHDDataset, write_png
    from radarcore.layout import LIDAR_DIR, RADAR_DIR, frame_path

    corners = np.array([[-1, -3], [9, -3], [9, 4], [4, 4], [4, 2], [-1, 2]], float)
    walls = [(corners[i], corners[(i + 1) % len(corners)]) for i in range(len(corners))]
    walls += [(np.array([2.0, -1.0]), np.array([2.5, -1.0])), (np.array([6.0, 0.5]), np.array([6.0, 1.5]))]
    n = 90
    t = np.arange(n) / 20
    xy = np.column_stack([0.5 + 0.6 * t, 0.3 * np.sin(0.8 * t)])
    yaw = 0.15 * np.sin(0.5 * t)
    rng = np.random.default_rng(0)
    root = tmp_path / "capture"
    for k, (p, a) in enumerate(zip(xy, yaw, strict=True)):
        local = room_scan(p, a, walls)
        local = local[local[:, 0] > 0]
        lidar = points_to_polar_image(local[:, 0], local[:, 1], np.ones(len(local)), 512)
        write_png(frame_path(root, LIDAR_DIR, "5", k), (lidar > 0).astype(np.uint8) * 255)
        write_png(frame_path(root, RADAR_DIR, "5", k), rng.integers(0, 40, (256, 64), dtype=np.uint8))
    rows = lidar_reference_tum(RadarHDDataset.open(root), "5")
    assert rows.shape == (n, 8) and np.allclose(rows[:, 0], np.arange(n) * REAL_FRAME_PERIOD_S)
    first = np.linalg.inv(planar_poses(xy[:1], yaw[:1])[0])
    truth = np.einsum("ij,njk->nik", first, planar_poses(xy, yaw))
    assert trajectory_errors(t, truth, poses_from_tum(rows)).ate_rmse_m < 0.1  # as the test above

    out = tmp_path / "odo"
    result = CliRunner().invoke(app, ["odometry", str(root), "--cfar-threshold", "5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "reference: lidar odometry" in result.output
    (record,) = json.loads((out / "odometry.json").read_text())["trajectories"]
    assert record["reference"] == "lidar odometry" and list(record["sources"]) == ["cfar_5dB (best)"]
    result = CliRunner().invoke(app, ["odometry", str(root), "--reference", "truth", "--out", str(out)])
    assert result.exit_code == 2 and "--reference lidar scores against the lidar's own odometry" in result.output
