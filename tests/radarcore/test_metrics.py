import numpy as np
import pytest

from radarcore.geometry import (
    CART_X_GRID_M,
    CART_Y_GRID_M,
    LIDAR_AZIMUTH_GRID_DEG,
    RANGE_GRID_M,
    cartesian_image_to_points,
    polar_to_cartesian,
)
from radarcore.metrics import frame_distances, point_cloud_distances

DIST_TOL_M = 1e-12


def brute_force(a, b):
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
    ab, ba = d.min(1), d.min(0)
    return 0.5 * ab.mean() + 0.5 * ba.mean(), max(np.median(ab), np.median(ba))


def polar_to_cartesian_loop(a):
    """Plain-loop reference of the original pol_to_cart: argmax of grid >= value, last write wins."""
    out = np.zeros_like(a)
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if a[i, j] > 0:
                s = np.sin(LIDAR_AZIMUTH_GRID_DEG[j] * np.pi / 180)
                x = RANGE_GRID_M[i] * np.sqrt(1 - s**2)
                y = RANGE_GRID_M[i] * s
                out[np.argmax(CART_X_GRID_M >= x), np.argmax(CART_Y_GRID_M >= y)] = a[i, j]
    return out


def test_distances_against_brute_force(np_rng):
    for n, m in ((1, 1), (3, 50), (200, 70)):
        a, b = np_rng.normal(size=(n, 2)), np_rng.normal(size=(m, 2)) * 3
        chamfer, mhd = brute_force(a, b)
        d = point_cloud_distances(a, b)
        assert d.chamfer_m == pytest.approx(chamfer, abs=DIST_TOL_M)
        assert d.mhd_m == pytest.approx(mhd, abs=DIST_TOL_M)


def test_hand_computed_case():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.0, 3.0]])
    d = point_cloud_distances(a, b)
    # a→b: 0, 1 (mean 0.5, median 0.5); b→a: 0, 3 (mean 1.5, median 1.5)
    assert d.chamfer_m == pytest.approx(1.0)
    assert d.mhd_m == pytest.approx(1.5)


def test_identical_clouds_are_zero(np_rng):
    a = np_rng.normal(size=(30, 2))
    d = point_cloud_distances(a, a.copy())
    assert d.chamfer_m == 0 and d.mhd_m == 0


def test_empty_images_become_the_origin():
    empty = np.zeros((256, 512), np.uint8)
    assert np.array_equal(cartesian_image_to_points(empty), [[0.0, 0.0]])
    assert frame_distances(empty, empty).chamfer_m == 0
    lidar = empty.copy()
    lidar[100, 256] = 200  # one point at range 10.8*100/255 on the boresight
    d = frame_distances(lidar, empty)
    r = RANGE_GRID_M[100]
    assert d.label_points == 1 and d.pred_points == 1
    assert d.chamfer_m == pytest.approx(np.hypot(CART_X_GRID_M[np.argmax(CART_X_GRID_M >= r)],
                                                 CART_Y_GRID_M[256]), abs=1e-9)


def test_polar_to_cartesian_matches_the_loop_reference(np_rng):
    a = np.zeros((256, 512), np.uint8)
    mask = np_rng.random((256, 512)) > 0.97
    a[mask] = np_rng.integers(1, 256, mask.sum())
    assert np.array_equal(polar_to_cartesian(a), polar_to_cartesian_loop(a))


def test_threshold_drops_values_of_one():
    cart = np.zeros((256, 512), np.uint8)
    cart[10, 20] = 1
    cart[11, 21] = 2
    points = cartesian_image_to_points(cart)
    assert np.allclose(points, [[CART_X_GRID_M[11], CART_Y_GRID_M[21]]])


def test_label_is_binarised():
    lidar = np.zeros((256, 512), np.uint8)
    lidar[50, 300] = 1  # a faint lidar return still counts as occupied in the label
    d = frame_distances(lidar, lidar)
    # the label keeps the point (255 after binarising); the prediction's value 1 is thresholded
    # away and the empty prediction becomes the origin, 2.1 m from the label point
    assert d.label_points == 1 and d.pred_points == 1
    assert d.chamfer_m == pytest.approx(RANGE_GRID_M[50], abs=0.05)


def test_a_full_image_is_scored_in_a_process_that_flushes_subnormals():
    """Importing radarhd.models flushes subnormals process-wide; scipy's balanced cKDTree then
    crashed (SIGSEGV) on the points of a fully lit polar image. Run in a subprocess so a crash
    fails this test rather than the session; the distances must equal those of a plain process."""
    import subprocess
    import sys

    script = """
import sys
import numpy as np
if sys.argv[1] == "flush":
    import radarhd.models  # noqa: F401  (flushes subnormals)
from radarapps.experiments.ghosts import ghost_metrics
from radarcore.metrics import frame_distances
full = np.full((256, 512), 76, np.uint8)
lidar = np.zeros((256, 512), np.uint8)
lidar[100, 200:260] = 255
d = frame_distances(lidar, full)
g = ghost_metrics(lidar, full, np.zeros((256, 64), np.uint8))
print(repr((d.chamfer_m, d.mhd_m, g["recall"], g["ghost_rate"])))
"""
    outputs = []
    for mode in ("flush", "plain"):
        result = subprocess.run([sys.executable, "-c", script, mode], capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, f"{mode}: exit {result.returncode}\n{result.stderr[-2000:]}"
        outputs.append(result.stdout.strip())
    assert outputs[0] == outputs[1]
