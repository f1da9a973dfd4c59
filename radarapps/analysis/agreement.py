"""Paired agreement between a real radar frame and the simulator's twin of it (same pose, geometry
rebuilt from the capture's lidar): how well the simulator predicts *this* frame, not a
distribution.

Per pair of radar images ``[256 range, 64 azimuth]`` (uint8, RadarHD's):
- ``chamfer_m`` / ``mhd_m``: the published metric (``radarcore.metrics``, both symmetric) between
  their CA-CFAR point sets at one threshold (an empty set is the origin point, as published);
- ``image_corr``: Pearson correlation of the two images (pixel values as stored);
- ``range_corr``: Pearson correlation of their range profiles (row means).

Read beside two baselines (``radarsim twin``): the real frame against the twin of *another* pose
of the walk (what agreement costs with the wrong geometry) and against the next real frame (the
floor: two captures 50 ms apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarcore.cfar import cfar_radar_image, detections_to_lidar_image
from radarcore.geometry import polar_image_to_points
from radarcore.metrics import point_cloud_distances

#: CA-CFAR threshold of the point sets [dB]: the one validation chooses, the threshold whose
#: detections lie closest to lidar (median Chamfer) on validation trajectory 119, every 5th of its
#: 1,023 frames, among 1 … 8 dB (``odometry.best_cfar_threshold``; the test set is never used).
AGREEMENT_CFAR_DB = 1.0
AGREEMENT_KEYS = ("chamfer_m", "mhd_m", "image_corr", "range_corr")


def cfar_points(radar_image: np.ndarray, threshold_db: float = AGREEMENT_CFAR_DB) -> np.ndarray:
    """CA-CFAR detections of a radar image as published-metric points ``[n, 2]`` [m]."""
    return polar_image_to_points(detections_to_lidar_image(cfar_radar_image(radar_image, threshold_db)))


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    a, b = a - a.mean(), b - b.mean()
    denominator = np.sqrt((a @ a) * (b @ b))
    return float(a @ b / denominator) if denominator > 0 else float("nan")


def frame_agreement(real_radar: np.ndarray, sim_radar: np.ndarray,
                    threshold_db: float = AGREEMENT_CFAR_DB) -> dict[str, float]:
    """The ``AGREEMENT_KEYS`` of one pair of radar images (correlations NaN for a constant image)."""
    distances = point_cloud_distances(cfar_points(real_radar, threshold_db), cfar_points(sim_radar, threshold_db))
    return {"chamfer_m": distances.chamfer_m, "mhd_m": distances.mhd_m, "image_corr": _pearson(real_radar, sim_radar),
            "range_corr": _pearson(np.mean(real_radar, axis=1), np.mean(sim_radar, axis=1))}


@dataclass
class AgreementSummary:
    """Median and interquartile range of each key over frames (NaNs dropped), and the frame count."""

    median: dict[str, float]
    iqr: dict[str, tuple[float, float]]
    frames: int

    @classmethod
    def of(cls, rows: list[dict[str, float]]) -> AgreementSummary:
        median, iqr = {}, {}
        for key in AGREEMENT_KEYS:
            values = np.array([r[key] for r in rows], dtype=np.float64)
            values = values[np.isfinite(values)]
            median[key] = float(np.median(values)) if len(values) else float("nan")
            iqr[key] = tuple(float(v) for v in np.percentile(values, [25, 75])) if len(values) else (np.nan, np.nan)
        return cls(median, iqr, len(rows))

    def as_dict(self) -> dict:
        return {"frames": self.frames, "median": self.median, "iqr": {k: list(v) for k, v in self.iqr.items()}}
