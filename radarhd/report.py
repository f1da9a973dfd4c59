"""Evaluation reports: per-frame CSV, summary JSON, CDF plot (like the paper's Fig. 6), a picture
of example frames and a terminal table, from the rows of ``radarhd.evaluate.evaluate``."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from radarcore.cfar import CfarWindow, cfar_radar_image, detections_to_lidar_image
from radarcore.geometry import CART_X_GRID_M, CART_Y_GRID_M, MAX_RANGE_M, polar_image_to_points, polar_to_cartesian
from radarcore.metrics import FrameScore, label_image, point_cloud_distances, summarise

ROW_FIELDS = ("traj", "frame", "method", "chamfer_m", "mhd_m", "label_points", "pred_points")


@dataclass(frozen=True)
class MethodSummary:
    """One method's scores over its frames (``radarcore.metrics.summarise``); distances [m]. The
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


def read_rows_csv(path: Path) -> list[FrameScore]:
    """The rows ``write_rows_csv`` wrote."""
    with Path(path).open(newline="") as f:
        return [FrameScore(r["traj"], int(r["frame"]), r["method"], float(r["chamfer_m"]), float(r["mhd_m"]),
                           int(r["label_points"]), int(r["pred_points"])) for r in csv.DictReader(f)]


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


#: colours of the example frames picture (Okabe–Ito blue and vermillion: apart for colour-blind
#: readers too); every method's panel draws its scored points in the same colour
LABEL_RGB = (0, 114, 178)  #: the lidar label's points
PRED_RGB = (213, 94, 0)  #: a prediction's (or CFAR's) scored points, drawn over the label
EXAMPLES_DPI = 150
EXAMPLES_PANEL_IN = (5.6, 3.3)  #: one panel with its title and tick labels [in]
EXAMPLES_TOP_IN = 0.45  #: the legend strip above the panels [in]
EXAMPLES_MARGIN_M = 0.2  #: space between the outermost cells and a panel's frame [m]


def scored_cells(points: np.ndarray) -> np.ndarray:
    """The Cartesian cells ``[256 x, 512 y]`` (bool) of a point cloud of the published metric
    (``geometry.polar_image_to_points``): each point lies on a cell centre. The single point
    (0, 0) an empty image is scored as is no cell centre and marks nothing."""
    cells = np.zeros((len(CART_X_GRID_M), len(CART_Y_GRID_M)), dtype=bool)
    rows = np.searchsorted(CART_X_GRID_M, points[:, 0]).clip(0, len(CART_X_GRID_M) - 1)
    cols = np.searchsorted(CART_Y_GRID_M, points[:, 1]).clip(0, len(CART_Y_GRID_M) - 1)
    on_grid = (CART_X_GRID_M[rows] == points[:, 0]) & (CART_Y_GRID_M[cols] == points[:, 1])
    cells[rows[on_grid], cols[on_grid]] = True
    return cells


def _cell_edges() -> tuple[float, float, float, float]:
    """``(y min, y max, x min, x max)`` [m]: the outer edges of the Cartesian cells, whose centres
    are ``CART_Y_GRID_M`` / ``CART_X_GRID_M`` (the ``extent`` of an ``[x, y]`` image)."""
    half_x = (CART_X_GRID_M[1] - CART_X_GRID_M[0]) / 2
    half_y = (CART_Y_GRID_M[1] - CART_Y_GRID_M[0]) / 2
    return (CART_Y_GRID_M[0] - half_y, CART_Y_GRID_M[-1] + half_y, CART_X_GRID_M[0] - half_x,
            CART_X_GRID_M[-1] + half_x)


def examples_limits() -> tuple[tuple[float, float], tuple[float, float]]:
    """``((left, right), (bottom, top))`` [m], the axis limits of every example panel: lateral y on
    the horizontal axis with +y (left of the sensor) on the left, forward x up, as the paper's
    figures; the whole field of view with a margin, so that no cell lies under a spine."""
    y_min, y_max, x_min, x_max = _cell_edges()
    return (y_max + EXAMPLES_MARGIN_M, y_min - EXAMPLES_MARGIN_M), (x_min - EXAMPLES_MARGIN_M,
                                                                  x_max + EXAMPLES_MARGIN_M)


def _overlay(label: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """RGBA ``[256 x, 512 y, 4]`` uint8: the label's cells and, over them, the prediction's, at
    full opacity; transparent elsewhere."""
    rgba = np.zeros(label.shape + (4,), dtype=np.uint8)
    rgba[label] = LABEL_RGB + (255,)
    rgba[pred] = PRED_RGB + (255,)
    return rgba


def examples_figure(dataset, frames: Sequence[tuple[str, int]], predictions: dict,
                    cfar_threshold_db: float | None = None, cfar_window=None, count: int = 4):
    """The figure of ``plot_examples``: one row per picked frame, the radar input with the lidar
    label's points, then one panel per prediction set (and the CFAR threshold) showing exactly the
    point sets the published metric scores — the lidar label's points in blue and the method's
    points over them in vermillion, every point one Cartesian cell at full colour (a faint pixel
    that the metric keeps is as visible as a sure one; what it drops is not drawn) — titled with
    that frame's Chamfer and modified Hausdorff distance. Every panel has the same extent in metres."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    picked = [frames[int(k)] for k in np.linspace(0, len(frames) - 1, min(count, len(frames)))]
    methods = list(predictions) + ([f"CFAR {cfar_threshold_db:g} dB"] if cfar_threshold_db else [])
    n_cols = 1 + len(methods)
    width, height = EXAMPLES_PANEL_IN
    fig_h = height * len(picked) + EXAMPLES_TOP_IN
    fig, axes = plt.subplots(len(picked), n_cols, figsize=(width * n_cols, fig_h), dpi=EXAMPLES_DPI,
                             squeeze=False, sharex=True, sharey=True)
    extent = _cell_edges()
    (left, right), (bottom, top) = examples_limits()
    fov = np.linspace(-np.pi / 2, np.pi / 2, 181)
    for row, (traj, frame) in enumerate(picked):
        radar = dataset.radar(traj, frame)
        label_points = polar_image_to_points(label_image(dataset.lidar(traj, frame)))
        label = scored_cells(label_points)
        images = [predictions[name].image(traj, frame) for name in predictions]
        if cfar_threshold_db:
            images.append(detections_to_lidar_image(cfar_radar_image(radar, cfar_threshold_db,
                                                                     cfar_window or CfarWindow())))
        ax = axes[row, 0]
        ax.imshow(polar_to_cartesian(np.repeat(radar, 512 // radar.shape[1], axis=1)), origin="lower",
                  extent=extent, cmap="gray_r", vmin=0, vmax=255, aspect="equal", interpolation="nearest",
                  zorder=1)
        ax.imshow(_overlay(label, np.zeros_like(label)), origin="lower", extent=extent, aspect="equal",
                  interpolation="nearest", zorder=1.1)
        ax.set_title(f"trajectory {traj} frame {frame}: radar input (grey, black = 255)\n"
                     "and the lidar label's points", fontsize=9)
        for col, (name, image) in enumerate(zip(methods, images, strict=True), start=1):
            pred_points = polar_image_to_points(image)
            pred = scored_cells(pred_points)
            d = point_cloud_distances(label_points, pred_points)
            ax = axes[row, col]
            ax.imshow(_overlay(label, pred), origin="lower", extent=extent, aspect="equal",
                      interpolation="nearest", zorder=1)
            points = f"{d.pred_points} scored points" if pred.any() else "no point (scored as one at 0, 0)"
            ax.set_title(f"{name}: Chamfer {d.chamfer_m:.3f} m, MHD {d.mhd_m:.3f} m\n"
                         f"{points} (lidar {d.label_points})", fontsize=9)
        for ax in axes[row]:
            ax.plot(MAX_RANGE_M * np.sin(fov), MAX_RANGE_M * np.cos(fov), color="0.8", linewidth=0.8, zorder=0.5)
            ax.set_xlim(left, right)
            ax.set_ylim(bottom, top)
            ax.set_xticks(np.arange(10, -10.5, -2.5))
            ax.set_yticks(np.arange(0, 10.5, 2.5))
            ax.tick_params(labelsize=8, labelbottom=True, labelleft=True)
            ax.grid(color="0.9", linewidth=0.6)
            ax.set_axisbelow(True)
            ax.set_xlabel("y, left of the sensor [m]", fontsize=8)
            ax.set_ylabel("x, forward [m]", fontsize=8)
    fig.legend(handles=[Patch(color=np.array(LABEL_RGB) / 255, label="lidar label (its scored points)"),
                        Patch(color=np.array(PRED_RGB) / 255,
                              label="prediction: exactly the points the metric scores, after its cut")],
               loc="upper center", ncol=2, fontsize=10, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - EXAMPLES_TOP_IN / fig_h))
    return fig


def plot_examples(dataset, frames: Sequence[tuple[str, int]], predictions: dict, path: Path,
                  cfar_threshold_db: float | None = None, cfar_window=None, count: int = 4) -> None:
    """A few frames (spread evenly over ``frames``) in Cartesian metres, each method's scored
    points over the lidar's, so the numbers get a picture (see ``examples_figure``)."""
    import matplotlib.pyplot as plt

    fig = examples_figure(dataset, frames, predictions, cfar_threshold_db, cfar_window, count)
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
