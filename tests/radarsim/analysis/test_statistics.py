"""Dataset statistics on datasets whose answers are known: pixel counts, occupancy, and zero
distance between a dataset and itself."""

import numpy as np
import pytest

from radarhd.data import RadarHDDataset, write_png
from radarhd.layout import frame_path
from radarsim.analysis.statistics import compare_statistics, frame_statistics, summarise_statistics

RANGE_BIN_M = 10.8 / 255  #: spacing of the 256-row range grid [m]


def _dataset(root, radar_row: int, frames: int = 4):
    """Radar frames with one bright row (``radar_row``, all 64 columns), lidar frames with 10 pixels."""
    for i in range(frames):
        radar = np.zeros((256, 64), np.uint8)
        radar[radar_row] = 200
        lidar = np.zeros((256, 512), np.uint8)
        lidar[100, :10] = 255
        write_png(frame_path(root, "radar", "1", i), radar)
        write_png(frame_path(root, "lidar", "1", i), lidar)
    return RadarHDDataset.open(root)


def test_counts_and_occupancy_of_a_known_dataset(tmp_path):
    stats = frame_statistics(_dataset(tmp_path / "a", radar_row=50), every=2)
    assert stats["frames"] == 2  # frames 0 and 2
    assert np.all(stats["radar_nonzero"] == 64) and np.all(stats["lidar_nonzero"] == 10)
    assert stats["radar_range_occupancy"][50] == 1.0 and stats["radar_range_occupancy"].sum() == 1.0
    assert np.all(stats["radar_azimuth_occupancy"] == 1 / 256)
    summary = summarise_statistics(stats)
    assert summary["radar_mean_range_m"] == pytest.approx(50 * RANGE_BIN_M)


def test_distances_are_zero_to_itself_and_grow_with_a_range_shift(tmp_path):
    a = frame_statistics(_dataset(tmp_path / "a", radar_row=50))
    b = frame_statistics(_dataset(tmp_path / "b", radar_row=60))
    same = compare_statistics(a, a)
    assert all(v == 1.0 if k.endswith("_ratio") else abs(v) < 1e-12 for k, v in same.items())
    assert compare_statistics(a, b)["radar_range_emd_m"] == pytest.approx(10 * RANGE_BIN_M, rel=1e-6)
