"""Evaluation reports: per-frame CSV, summary JSON, CDF plot (like the paper's Fig. 6) and a
terminal table, from the rows of ``radarhd.evaluate.evaluate``."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from radarhd.metrics import summarise

if TYPE_CHECKING:
    from radarhd.evaluate import FrameScore

ROW_FIELDS = ("traj", "frame", "method", "chamfer_m", "mhd_m", "label_points", "pred_points")


@dataclass(frozen=True)
class MethodSummary:
    """One method's scores over its frames (``radarhd.metrics.summarise``); distances [m]. The
    fields are the keys of the ``methods`` entries of every JSON report (``summaries_json``)."""

    frames: int
    chamfer_median_m: float
    chamfer_mean_m: float
    chamfer_p90_m: float
    mhd_median_m: float
    mhd_mean_m: float
    mhd_p90_m: float
    pred_points_per_label_point: float  #: total predicted points over total label points


def summarise_rows(rows: Sequence[FrameScore]) -> dict[str, MethodSummary]:
    """Method → its summary, methods in first-seen order."""
    columns: dict[str, list[FrameScore]] = {}
    for row in rows:
        columns.setdefault(row.method, []).append(row)
    out = {}
    for method, method_rows in columns.items():
        values = np.array([(r.chamfer_m, r.mhd_m, r.label_points, r.pred_points) for r in method_rows], dtype=float)
        out[method] = MethodSummary(**summarise(values[:, 0], values[:, 1], values[:, 2], values[:, 3]))
    return out


def summaries_json(summary: dict[str, MethodSummary]) -> dict[str, dict]:
    """Method → summary as the JSON reports hold it."""
    return {method: asdict(s) for method, s in summary.items()}


def cfar_comparison(summary: dict[str, MethodSummary]) -> dict:
    """Best CFAR threshold per metric and its ratio to every non-CFAR method."""
    cfar = {m: s for m, s in summary.items() if m.startswith("cfar_")}
    if not cfar:
        return {}
    best_chamfer = min(cfar, key=lambda m: cfar[m].chamfer_median_m)
    best_mhd = min(cfar, key=lambda m: cfar[m].mhd_median_m)
    out = {"best_cfar_chamfer": best_chamfer, "best_cfar_mhd": best_mhd, "ratios": {}}
    for method, stats in summary.items():
        if method in cfar:
            continue
        out["ratios"][method] = {
            "chamfer_best_cfar_over_method": _ratio(cfar[best_chamfer].chamfer_median_m, stats.chamfer_median_m),
            "mhd_best_cfar_over_method": _ratio(cfar[best_mhd].mhd_median_m, stats.mhd_median_m),
        }
    return out


def report_paths(out_json: Path | None, csv_path: Path | None = None, plot: Path | None = None) -> list[Path]:
    """The summary JSON, per-frame CSV and CDF plot that are written (the last two beside the JSON,
    ``<name>_frames.csv`` and ``<name>_cdf.png``, unless given)."""
    if out_json:
        base = out_json.with_suffix("")
        csv_path = csv_path or base.with_name(base.name + "_frames.csv")
        plot = plot or base.with_name(base.name + "_cdf.png")
    return [p for p in (out_json, csv_path, plot) if p]


def examples_path(plot: Path) -> Path:
    """The example frames picture written beside a CDF plot: ``<name>_examples.png`` beside
    ``<name>_cdf.png``."""
    return plot.with_name(plot.name.removesuffix("_cdf.png") + "_examples.png" if plot.name.endswith("_cdf.png")
                          else plot.stem + "_examples.png")


def _ratio(numerator: float, denominator: float) -> float | None:
    """numerator / denominator; None (JSON null) when the method is perfect (denominator 0)."""
    return numerator / denominator if denominator > 0 else None


def write_rows_csv(rows: Sequence[FrameScore], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(ROW_FIELDS)
        for row in rows:
            writer.writerow([row.traj, row.frame, row.method, f"{row.chamfer_m:.6f}", f"{row.mhd_m:.6f}",
                             row.label_points, row.pred_points])


def write_json(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    try:
        tmp.write_text(json.dumps(report, indent=1) + "\n")
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def plot_cdfs(rows: Sequence[FrameScore], path: Path, methods: list[str] | None = None) -> None:
    """CDFs of per-frame Chamfer and modified Hausdorff distance per method (paper Fig. 6)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns: dict[str, list[FrameScore]] = {}
    for row in rows:
        columns.setdefault(row.method, []).append(row)
    methods = methods or list(columns)
    palette = plt.get_cmap("tab10" if len(methods) <= 10 else "tab20")
    colours = {m: palette(k % palette.N) for k, m in enumerate(methods)}
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6) if len(methods) <= 10 else (11, 4.6), dpi=90)
    for ax, field, title in ((axes[0], "chamfer_m", "Chamfer distance"),
                             (axes[1], "mhd_m", "Modified Hausdorff distance")):
        for method in methods:
            values = np.sort([getattr(r, field) for r in columns[method]])
            cdf = np.arange(1, len(values) + 1) / len(values)
            style = "--" if method.startswith("cfar_") else "-"
            ax.plot(values, cdf, style, label=method, linewidth=1.4, color=colours[method])
        ax.set_xlabel(f"{title} [m]")
        ax.set_ylabel("CDF over frames")
        ax.set_xlim(0, 2.0)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    if len(methods) <= 10:
        axes[1].legend(fontsize=7, loc="lower right")
    else:  # a long legend goes beside the plots
        axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def plot_examples(dataset, frames: Sequence[tuple[str, int]], predictions: dict, path: Path,
                  cfar_threshold_db: float | None = None, cfar_window=None, count: int = 4) -> None:
    """A few frames side by side in Cartesian (x forward, y left, as the paper's figures): the
    radar input, each prediction set, the best CFAR and the lidar, so the numbers get a picture.
    ``frames`` are spread evenly over the evaluated frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from radarhd.cfar import CfarWindow, cfar_radar_image, detections_to_lidar_image
    from radarhd.geometry import CART_X_GRID_M, CART_Y_GRID_M, polar_to_cartesian

    picked = [frames[int(k)] for k in np.linspace(0, len(frames) - 1, min(count, len(frames)))]
    columns = ["radar"] + list(predictions) + ([f"CFAR {cfar_threshold_db:g} dB"] if cfar_threshold_db else []) \
        + ["lidar"]
    fig, axes = plt.subplots(len(picked), len(columns), figsize=(2.3 * len(columns), 2.0 * len(picked)), dpi=90,
                             squeeze=False)
    extent = (CART_Y_GRID_M[-1], CART_Y_GRID_M[0], CART_X_GRID_M[0], CART_X_GRID_M[-1])  # +y (left) on the left
    for row, (traj, frame) in enumerate(picked):
        radar = dataset.radar(traj, frame)
        images = [np.repeat(radar, 512 // radar.shape[1], axis=1)]
        images += [predictions[name].image(traj, frame) for name in predictions]
        if cfar_threshold_db:
            images.append(detections_to_lidar_image(cfar_radar_image(radar, cfar_threshold_db,
                                                                     cfar_window or CfarWindow())))
        images.append(dataset.lidar(traj, frame))
        for col, (name, image) in enumerate(zip(columns, images, strict=True)):
            ax = axes[row, col]
            ax.imshow(polar_to_cartesian(image)[:, ::-1], origin="lower", extent=extent, cmap="magma",
                      vmin=0, vmax=255, aspect="equal", interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(name, fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{traj} / {frame}", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def print_table(summary: dict[str, MethodSummary], comparison: dict, title: str = "RadarHD metric") -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title + " (distances in m; MHD = modified Hausdorff)")
    for column in ("method", "frames", "Chamfer median", "Chamfer mean", "Chamfer p90",
                   "MHD median", "MHD mean", "MHD p90", "pts / lidar pt"):
        table.add_column(column, justify="right" if column != "method" else "left")
    for method, s in summary.items():
        table.add_row(method, str(s.frames), f"{s.chamfer_median_m:.3f}", f"{s.chamfer_mean_m:.3f}",
                      f"{s.chamfer_p90_m:.3f}", f"{s.mhd_median_m:.3f}", f"{s.mhd_mean_m:.3f}",
                      f"{s.mhd_p90_m:.3f}", f"{s.pred_points_per_label_point:.2f}")
    console = Console(width=max(Console().width, 132))
    console.print(table)
    for method, ratio in comparison.get("ratios", {}).items():
        if None in ratio.values():
            continue
        console.print(f"best CFAR / {method}: Chamfer {ratio['chamfer_best_cfar_over_method']:.2f}× "
                      f"({comparison['best_cfar_chamfer']}), modified Hausdorff "
                      f"{ratio['mhd_best_cfar_over_method']:.2f}× ({comparison['best_cfar_mhd']})")
