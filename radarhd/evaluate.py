"""Per-frame evaluation of predictions and CFAR against lidar with the published metric.

Every method — a folder or tar of predictions, or CFAR at one threshold — is scored on the same
frames by ``radarcore.metrics``. Work is spread over processes by trajectory chunks.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from radarcore.cfar import CfarWindow, cfar_radar_image, detections_to_lidar_image
from radarcore.data import DEFAULT_HISTORY, DatasetError, Predictions, RadarHDDataset, sample_frames
from radarcore.errors import warn
from radarcore.geometry import polar_image_to_points
from radarcore.metrics import FrameScore, label_image, point_cloud_distances
from radarhd.report import (
    cfar_comparison,
    examples_path,
    plot_cdfs,
    plot_examples,
    print_table,
    report_paths,
    summaries_json,
    summarise_rows,
    write_json,
    write_rows_csv,
)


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


def _evaluate_frames(frames: Sequence[tuple[str, int]]) -> list[FrameScore]:
    plan = _PLAN
    assert plan is not None
    rows = []
    thresholds = np.asarray(plan.cfar_thresholds_db, dtype=float)
    for traj, frame in frames:
        label_points = polar_image_to_points(label_image(plan.dataset.lidar(traj, frame)))
        for name, preds in plan.predictions.items():
            d = point_cloud_distances(label_points, polar_image_to_points(preds.image(traj, frame)))
            rows.append(FrameScore(traj, frame, name, d.chamfer_m, d.mhd_m, d.label_points, d.pred_points))
        if len(thresholds):
            detections = cfar_radar_image(plan.dataset.radar(traj, frame), thresholds, plan.cfar_window)
            for threshold, image in zip(thresholds, detections_to_lidar_image(detections), strict=True):
                d = point_cloud_distances(label_points, polar_image_to_points(image))
                rows.append(FrameScore(traj, frame, cfar_method_name(threshold), d.chamfer_m, d.mhd_m,
                                       d.label_points, d.pred_points))
    return rows


def evaluate(plan: EvalPlan, workers: int | None = None,
             progress: Callable[[int], None] | None = None) -> list[FrameScore]:
    """Score every method on every frame of ``plan``.

    Returns:
        one ``FrameScore`` per frame and method, in frame order.
    """
    global _PLAN
    if not plan.frames:
        raise ValueError("no frames to evaluate (check --start / --every and that predictions "
                         "cover the dataset's frames)")
    workers = workers or min(os.cpu_count() or 1, 8)
    chunk = 25
    chunks = [plan.frames[i:i + chunk] for i in range(0, len(plan.frames), chunk)]
    _PLAN = plan
    rows: list[FrameScore] = []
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


def open_predictions(specs: Sequence[str], epoch: int | None = None) -> dict[str, Predictions]:
    """``[NAME=]PATH`` specs → name → predictions (the name defaults to the folder or tar's name)."""
    predictions = {}
    for spec in specs:
        name, _, path = spec.rpartition("=")
        path_obj = Path(path)
        predictions[name or path_obj.name.removesuffix(".tar.gz")] = Predictions.open(path_obj, epoch)
    return predictions


def _progress(total: int, description: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn(description), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   transient=False)
    return bar, bar.add_task(description, total=total)


def _warn(message: str) -> None:

    warn("radarhd", message)


def run_evaluation(data: list[Path], preds: list[str], thresholds: Sequence[float], every: int, start: int,
                   out_json: Path | None, workers: int, window: CfarWindow | None = None,
                   trajs: list[str] | None = None, title: str = "RadarHD metric", plot: Path | None = None,
                   csv_path: Path | None = None, epoch: int | None = None,
                   warn: Callable[[str], None] = _warn) -> dict:
    """Score ``preds`` (``[NAME=]PATH``) and CFAR at ``thresholds`` [dB] on the frames ≥ ``start``
    (every ``every``-th) of ``data`` that every prediction set covers, print the table, write the
    summary JSON (the per-frame CSV and CDF plot beside it, see ``report.report_paths``) and return
    the JSON report. The body of ``radarhd eval``, ``radarhd cfar`` and the demos.

    Raises ``DatasetError`` for unreadable data and ``ValueError`` when nothing can be scored;
    frames a prediction set lacks are passed to ``warn`` and left out of every method's score."""
    dataset = RadarHDDataset.open(data, trajectories=trajs)
    predictions = open_predictions(preds, epoch)
    selected = select_frames(dataset, start=start, every=every)
    frames = select_frames(dataset, list(predictions.values()), start=start, every=every)
    coverage = prediction_coverage(selected, predictions)
    for cov in coverage:
        if not cov.complete:
            warn(f"predictions {cov.name!r} ({predictions[cov.name].root}) cover {cov.covered} of the "
                 f"{cov.selected} selected frames (frames >= {start}, every {every}); covered per trajectory "
                 f"where incomplete: {cov.gaps()}")
    if not frames:
        raise DatasetError("no frame is covered by the dataset and every prediction set "
                           f"(frames >= {start}, every {every}); check --data and --pred")
    if len(frames) < len(selected):
        warn(f"scoring only the {len(frames)} of {len(selected)} selected frames that every prediction set covers")
    plan = EvalPlan(dataset, frames, predictions, thresholds, window or CfarWindow())
    if not plan.method_names:
        raise ValueError("nothing to evaluate: give --pred and/or CFAR --thresholds")
    bar, task = _progress(len(frames), "evaluating frames")
    started = time.perf_counter()
    with bar:
        rows = evaluate(plan, workers=workers, progress=lambda n: bar.update(task, advance=n))
    summary = summarise_rows(rows)
    comparison = cfar_comparison(summary)
    print_table(summary, comparison, title=title)
    report = {
        "data": [str(p) for p in data],
        "predictions": {name: str(p.root) for name, p in predictions.items()},
        "prediction_epochs": {name: p.epoch for name, p in predictions.items()},
        "frames": {"start": start, "every": every, "count": len(frames), "selected": len(selected),
                   "trajectories": sorted({t for t, _ in frames})},
        "prediction_coverage": {c.name: {"covered": c.covered, "selected": c.selected} for c in coverage},
        "cfar_window": vars(plan.cfar_window) if thresholds else None,
        "methods": summaries_json(summary),
        "cfar_comparison": comparison,
        "elapsed_s": time.perf_counter() - started,
    }
    outputs = report_paths(out_json, csv_path, plot)
    if out_json:
        write_json(report, out_json)
        csv_path, plot = outputs[1], outputs[2]
    if csv_path:
        write_rows_csv(rows, csv_path)
    if plot:
        plot_cdfs(rows, plot)
        if predictions:  # what the numbers mean: a few frames side by side
            best = comparison.get("best_cfar_chamfer")
            examples = examples_path(plot)
            plot_examples(dataset, frames, predictions, examples,
                          float(best.removeprefix("cfar_").removesuffix("dB")) if best else None, plan.cfar_window)
            outputs.append(examples)
    if outputs:
        print("wrote " + ", ".join(map(str, outputs)))
    return report
