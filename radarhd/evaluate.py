"""Per-frame evaluation of predictions and CFAR against lidar with the published metric.

Every method — a folder or tar of predictions, or CFAR at one threshold — is scored on the same
frames by ``radarhd.metrics``. Work is spread over processes by trajectory chunks.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from radarhd.cfar import CfarWindow, cfar_radar_image, detections_to_lidar_image
from radarhd.data import DEFAULT_HISTORY, Predictions, RadarHDDataset, sample_frames
from radarhd.geometry import polar_image_to_points
from radarhd.metrics import label_image, point_cloud_distances


@dataclass
class EvalPlan:
    """What to evaluate: the frames and the methods."""

    dataset: RadarHDDataset
    frames: list[tuple[str, int]]
    predictions: dict[str, Predictions] = field(default_factory=dict)  #: name → predictions
    cfar_thresholds_db: Sequence[float] = ()
    cfar_window: CfarWindow = CfarWindow()

    @property
    def method_names(self) -> list[str]:
        return list(self.predictions) + [cfar_method_name(t) for t in self.cfar_thresholds_db]


def cfar_method_name(threshold_db: float) -> str:
    return f"cfar_{threshold_db:g}dB"


def select_frames(dataset: RadarHDDataset, predictions: Sequence[Predictions] = (),
                  start: int = DEFAULT_HISTORY, every: int = 1,
                  trajectories: Sequence[str] | None = None) -> list[tuple[str, int]]:
    """Frames ≥ ``start``, every ``every``-th from ``start``, present in every prediction set."""
    frames = sample_frames(dataset, trajectories, history=start, every=every)
    for preds in predictions:
        frames = [key for key in frames if key in preds]
    return frames


@dataclass(frozen=True)
class Coverage:
    """How many of the selected frames one prediction set holds."""

    name: str
    by_trajectory: dict[str, tuple[int, int]]  #: trajectory → (frames covered, frames selected)

    @property
    def covered(self) -> int:
        return sum(c for c, _ in self.by_trajectory.values())

    @property
    def selected(self) -> int:
        return sum(n for _, n in self.by_trajectory.values())

    @property
    def complete(self) -> bool:
        return self.covered == self.selected

    def gaps(self, limit: int = 8) -> str:
        """``"7: 4 of 5, 12: 0 of 3"``, the trajectories not fully covered (at most ``limit``)."""
        short = [f"{t}: {c} of {n}" for t, (c, n) in self.by_trajectory.items() if c < n]
        more = f" and {len(short) - limit} more trajectories" if len(short) > limit else ""
        return ", ".join(short[:limit]) + more


def prediction_coverage(frames: Sequence[tuple[str, int]], predictions: dict[str, Predictions]) -> list[Coverage]:
    """Coverage of ``frames`` (the selection before intersecting with the predictions) by each set."""
    out = []
    for name, preds in predictions.items():
        by_traj: dict[str, list[int]] = {}
        for traj, frame in frames:
            counts = by_traj.setdefault(traj, [0, 0])
            counts[0] += (traj, frame) in preds
            counts[1] += 1
        out.append(Coverage(name, {t: (c, n) for t, (c, n) in by_traj.items()}))
    return out


# One evaluation plan per process; set before the pool forks so workers share it for free.
_PLAN: EvalPlan | None = None


def _evaluate_frames(frames: Sequence[tuple[str, int]]) -> list[tuple]:
    plan = _PLAN
    assert plan is not None
    rows = []
    thresholds = np.asarray(plan.cfar_thresholds_db, dtype=float)
    for traj, frame in frames:
        label_points = polar_image_to_points(label_image(plan.dataset.lidar(traj, frame)))
        for name, preds in plan.predictions.items():
            d = point_cloud_distances(label_points, polar_image_to_points(preds.image(traj, frame)))
            rows.append((traj, frame, name, d.chamfer_m, d.mhd_m, d.label_points, d.pred_points))
        if len(thresholds):
            detections = cfar_radar_image(plan.dataset.radar(traj, frame), thresholds, plan.cfar_window)
            for threshold, image in zip(thresholds, detections_to_lidar_image(detections), strict=True):
                d = point_cloud_distances(label_points, polar_image_to_points(image))
                rows.append((traj, frame, cfar_method_name(threshold), d.chamfer_m, d.mhd_m,
                             d.label_points, d.pred_points))
    return rows


def evaluate(plan: EvalPlan, workers: int | None = None,
             progress: Callable[[int], None] | None = None) -> list[tuple]:
    """Score every method on every frame of ``plan``.

    Returns:
        rows ``(traj, frame, method, chamfer_m, mhd_m, label_points, pred_points)`` in frame
        order.
    """
    global _PLAN
    if not plan.frames:
        raise ValueError("no frames to evaluate (check --start / --every and that predictions "
                         "cover the dataset's frames)")
    workers = workers or min(os.cpu_count() or 1, 8)
    chunk = 25
    chunks = [plan.frames[i:i + chunk] for i in range(0, len(plan.frames), chunk)]
    _PLAN = plan
    rows: list[tuple] = []
    try:
        if workers <= 1:
            for frames in chunks:
                rows.extend(_evaluate_frames(frames))
                if progress:
                    progress(len(frames))
        else:
            with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
                try:
                    for frames, result in zip(chunks, pool.map(_evaluate_frames, chunks), strict=True):
                        rows.extend(result)
                        if progress:
                            progress(len(frames))
                except BaseException:  # a bad file (or Ctrl-C) stops the remaining chunks at once
                    pool.shutdown(cancel_futures=True)
                    raise
    finally:
        _PLAN = None
    return rows
