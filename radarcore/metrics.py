"""The published RadarHD point-cloud metric (conventions doc, section 4), NumPy/SciPy only.

One implementation for every method: the original model's predictions, our checkpoints, CFAR on
real radar images and CFAR on simulated heatmaps all reach these functions as 256 × 512 polar
images.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from radarcore.geometry import polar_image_to_points


class FrameScore(NamedTuple):
    """The published metric of one method on one frame: one row of ``radarhd.evaluate.evaluate``
    (and of its CSV)."""

    traj: str
    frame: int
    method: str
    chamfer_m: float
    mhd_m: float
    label_points: int
    pred_points: int


@dataclass(frozen=True)
class FrameDistances:
    """Distances between one frame's label and predicted point clouds [m]."""

    chamfer_m: float
    mhd_m: float  #: modified Hausdorff distance
    label_points: int
    pred_points: int


#: cKDTree is built with sliding-midpoint splits (``balanced_tree=False``; the nearest neighbours
#: are exact either way): its median splits crash the process (SIGSEGV) on a full polar image's
#: points (512 near-duplicates at range 0) once subnormals are flushed, which ``radarhd.models``
#: turns on for the whole process (tests/radarhd/test_metrics.py guards it in a subprocess).
KDTREE = {"balanced_tree": False}


def nearest_distances(from_points: np.ndarray, to_points: np.ndarray) -> np.ndarray:
    """``[n]`` Euclidean distance [m] from each of ``from_points [n, d]`` to its nearest
    neighbour in ``to_points [m, d]``."""
    distances, _ = cKDTree(to_points, **KDTREE).query(from_points, k=1)
    return np.asarray(distances, dtype=np.float64)


def point_cloud_distances(label_points: np.ndarray, pred_points: np.ndarray) -> FrameDistances:
    """Chamfer and modified Hausdorff distance between two non-empty point clouds ``[n, 2]``.

    Chamfer = ½·mean d(a, B) + ½·mean d(b, A);
    modified Hausdorff = max(median d(a, B), median d(b, A)).
    """
    if len(label_points) == 0 or len(pred_points) == 0:
        raise ValueError("point clouds must be non-empty; an empty image is the point (0, 0)")
    label_to_pred = nearest_distances(label_points, pred_points)
    pred_to_label = nearest_distances(pred_points, label_points)
    return FrameDistances(
        chamfer_m=float(0.5 * label_to_pred.mean() + 0.5 * pred_to_label.mean()),
        mhd_m=float(max(np.median(label_to_pred), np.median(pred_to_label))),
        label_points=len(label_points),
        pred_points=len(pred_points),
    )


def label_image(lidar_image: np.ndarray) -> np.ndarray:
    """The evaluation label of a lidar image: occupancy binarised to 0 / 255, ``[256, 512]``."""
    return np.where(lidar_image > 0, 255, 0).astype(np.uint8)


def frame_distances(lidar_image: np.ndarray, pred_image: np.ndarray) -> FrameDistances:
    """The published metric for one frame, from a lidar image and a prediction image.

    Args:
        lidar_image: ``[256 range, 512 azimuth]`` uint8 lidar image (binarised here).
        pred_image: ``[256 range, 512 azimuth]`` uint8 prediction (sigmoid × 255) or CFAR image.
    """
    return point_cloud_distances(polar_image_to_points(label_image(lidar_image)),
                                 polar_image_to_points(pred_image))


def summarise(chamfer_m: np.ndarray, mhd_m: np.ndarray, label_points: np.ndarray,
              pred_points: np.ndarray) -> dict:
    """Summary statistics over frames, keyed as in the JSON report.

    ``pred_points_per_label_point`` is total predicted points over total label points.
    """
    chamfer_m, mhd_m = np.asarray(chamfer_m, float), np.asarray(mhd_m, float)
    if len(chamfer_m) == 0:
        raise ValueError("no frames to summarise")
    return {
        "frames": int(len(chamfer_m)),
        "chamfer_median_m": float(np.median(chamfer_m)),
        "chamfer_mean_m": float(np.mean(chamfer_m)),
        "chamfer_p90_m": float(np.percentile(chamfer_m, 90)),
        "mhd_median_m": float(np.median(mhd_m)),
        "mhd_mean_m": float(np.mean(mhd_m)),
        "mhd_p90_m": float(np.percentile(mhd_m, 90)),
        "pred_points_per_label_point": float(np.sum(pred_points) / np.sum(label_points)),
    }
