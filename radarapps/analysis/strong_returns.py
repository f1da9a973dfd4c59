"""Where each radar column's strongest return lies against the frame's own lidar
(``radarsim strong-returns``; realism study, 2026-12-16).

For every frame (every ``every``-th of each trajectory) and every radar column whose brightest
pixel is within 10 % of the frame's peak (the "strong" columns, which set what the 5 % cut keeps):
how far that pixel lies beyond the column's first lidar return (lidar max-pooled to the radar's
columns, as in ``lidar_relative_placement``). Beside it, per frame, the median range of the first
lidar return over the lit columns and the median range of the lit radar pixels. On the real
training walks the strong returns lie a broad 0-2 m beyond the lidar's first return (a quarter
within ±0.3 m): the radar's brightest surfaces are not what the lidar's ±0.3 m slice meets first.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from radarapps.analysis.statistics import RANGE_GRID_M, lidar_relative_placement, lidar_to_radar_columns
from radarcore.data import RadarHDDataset

#: a column is strong when its brightest pixel is at least this share of the frame's peak
STRONG_SHARE = 0.9
#: "at the lidar's first return": within this range of it [m]
AT_WALL_M = 0.3


def frame_rows(radar: np.ndarray, lidar: np.ndarray) -> tuple[list[float], float, float]:
    """The strong columns' (brightest radar row − first lidar row) [m], the median first-wall range
    over the lit columns and the median range of the lit pixels (NaN when none)."""
    walls = lidar_to_radar_columns(lidar) > 0
    seen = walls.any(axis=0)
    first = walls.argmax(axis=0)
    lit = radar > 0
    if not lit.any():
        return [], float("nan"), float("nan")
    columns = np.flatnonzero((radar.max(axis=0) >= STRONG_SHARE * radar.max()) & seen)
    depth = [float(RANGE_GRID_M[radar[:, c].argmax()] - RANGE_GRID_M[first[c]]) for c in columns]
    lit_columns = lit.any(axis=0) & seen
    wall = float(np.median(RANGE_GRID_M[first[lit_columns]])) if lit_columns.any() else float("nan")
    return depth, wall, float(np.median(RANGE_GRID_M[np.nonzero(lit)[0]]))


def summarise(path: Path | str, every: int) -> dict:
    """One dataset's strong returns against its lidar, every ``every``-th frame of each trajectory:
    their median depth beyond the first lidar return [m] and its histogram (0.25 m bins), the share
    within ``AT_WALL_M`` of it, the median first wall and lit-pixel ranges [m], and the median
    shares of lit pixels in front of and behind the first wall."""
    dataset = RadarHDDataset.open(path)
    depth, wall, lit, front, behind = [], [], [], [], []
    for traj in dataset.trajectories:
        for frame in dataset.frames[traj][::every]:
            radar, lidar = dataset.radar(traj, frame), dataset.lidar(traj, frame)
            d, w, r = frame_rows(radar, lidar)
            depth += d
            wall.append(w)
            lit.append(r)
            placement = lidar_relative_placement(radar, lidar)
            front.append(placement["front_of_lidar_share"])
            behind.append(placement["behind_lidar_share"])
    depth = np.array(depth)
    histogram, edges = np.histogram(depth, bins=np.arange(-1.0, 3.01, 0.25))
    return {"frames": len(wall), "strong_columns": len(depth),
            "strong_beyond_lidar_median_m": float(np.median(depth)),
            "strong_at_lidar_share": float(np.mean(np.abs(depth) < AT_WALL_M)),
            "strong_beyond_lidar_histogram": {"edges_m": edges.tolist(), "share": (histogram / len(depth)).tolist()},
            "first_wall_median_m": float(np.nanmedian(wall)), "radar_lit_median_m": float(np.nanmedian(lit)),
            "front_of_lidar_share": float(np.median(front)), "behind_lidar_share": float(np.median(behind))}


def summary_line(path: Path | str, row: dict) -> str:
    return (f"{path}: strong columns {row['strong_at_lidar_share']:.2f} within ±{AT_WALL_M} m of the lidar's "
            f"first return, median {row['strong_beyond_lidar_median_m']:+.2f} m beyond it; first wall "
            f"{row['first_wall_median_m']:.2f} m, lit radar {row['radar_lit_median_m']:.2f} m; in front / behind "
            f"{row['front_of_lidar_share']:.2f} / {row['behind_lidar_share']:.2f}")


def parse_picks(text: str) -> list[tuple[str, str, int]]:
    """``"test/247/50,train/130/600"`` → ``[("test", "247", 50), ("train", "130", 600)]``."""
    picks = []
    for pick in filter(None, (p.strip() for p in text.split(","))):
        split, traj, frame = (pick.split("/") + ["", "", ""])[:3]
        if not split or not traj or not frame.isdigit() or pick.count("/") != 2:
            raise ValueError(f"--picks {pick!r}: expected split/traj/frame, e.g. test/247/50")
        picks.append((split, traj, int(frame)))
    return picks


def figure(root: Path, picks: Sequence[tuple[str, str, int]], out: Path) -> None:
    """Radar frames with their first lidar returns (cyan) over them, ``(split, traj, frame)`` each,
    the splits under ``root``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 4.2))
    for ax, (split, traj, frame) in zip(np.atleast_1d(axes), picks, strict=True):
        dataset = RadarHDDataset.open(Path(root) / split, trajectories=[traj])
        radar, lidar = dataset.radar(traj, frame), dataset.lidar(traj, frame)
        ax.imshow(radar, origin="lower", aspect="auto", cmap="magma", extent=[0, 64, 0, RANGE_GRID_M[-1]])
        rows, columns = np.nonzero(lidar_to_radar_columns(lidar) > 0)
        ax.scatter(columns + 0.5, RANGE_GRID_M[rows], s=2, c="cyan")
        ax.set_title(f"{split} {traj}/{frame}", fontsize=9)
        ax.set_ylim(0, 8)
        ax.set_xlabel("azimuth column")
    np.atleast_1d(axes)[0].set_ylabel("range [m]")
    fig.tight_layout()
    fig.savefig(out, dpi=60)
    plt.close(fig)


def strong_returns(datasets: Sequence[Path | str], every: int = 10,
                   progress: Callable[[str], None] | None = None) -> dict:
    """The report: ``every``, ``strong_share`` and ``summarise`` of each dataset (keyed by its path;
    ``progress`` gets each dataset's ``summary_line``)."""
    report = {}
    for path in datasets:
        report[str(path)] = row = summarise(path, every)
        if progress:
            progress(summary_line(path, row))
    return {"every": every, "strong_share": STRONG_SHARE, "datasets": report}


def write_report(report: dict, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    return out
