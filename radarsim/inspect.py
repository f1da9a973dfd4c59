"""Dataset statistics shared by ``radarsim inspect`` and the tests: the radar/lidar orientation
check (conventions doc §2) and per-frame image statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarhd.data import RadarHDDataset
from radarhd.geometry import LIDAR_AZIMUTH_BINS, RADAR_AZIMUTH_BINS


def lidar_to_radar_columns(lidar_image: np.ndarray) -> np.ndarray:
    """Max-pool a ``[256, 512]`` lidar image to the radar's 64 azimuth columns → ``[256, 64]``."""
    factor = LIDAR_AZIMUTH_BINS // RADAR_AZIMUTH_BINS
    return lidar_image.reshape(lidar_image.shape[0], RADAR_AZIMUTH_BINS, factor).max(axis=-1)


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    a = a.astype(np.float64).ravel() - a.mean()
    b = b.astype(np.float64).ravel() - b.mean()
    denominator = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / denominator) if denominator > 0 else 0.0


@dataclass(frozen=True)
class OrientationCheck:
    """Pearson correlation of radar images with max-pooled lidar images, as stored and mirrored."""

    frames: int
    correlation_unmirrored: float  #: mean over frames
    correlation_mirrored: float
    unmirrored_wins: float  #: share of frames where the stored orientation correlates better


def orientation_check(dataset: RadarHDDataset, every: int = 40) -> OrientationCheck:
    """Do radar and lidar images agree better as stored or with the radar mirrored in azimuth?
    Uses every ``every``-th frame of each trajectory, starting at 0."""
    straight, mirrored = [], []
    for traj, frames in dataset.frames.items():
        for frame in frames[::every]:
            radar = dataset.radar(traj, frame)
            pooled = lidar_to_radar_columns(dataset.lidar(traj, frame))
            straight.append(_correlation(radar, pooled))
            mirrored.append(_correlation(radar[:, ::-1], pooled))
    straight_a, mirrored_a = np.array(straight), np.array(mirrored)
    return OrientationCheck(len(straight_a), float(straight_a.mean()), float(mirrored_a.mean()),
                            float(np.mean(straight_a > mirrored_a)))
