"""Where each radar column's strongest return lies against the frame's own lidar (realism study,
2026-12-16).

For every frame (every ``--every``-th of each trajectory) and every radar column whose brightest
pixel is within 10 % of the frame's peak (the "strong" columns, which set what the 5 % cut keeps):
how far that pixel lies beyond the column's first lidar return (lidar max-pooled to the radar's
columns, as in ``lidar_relative_placement``). Beside it, per frame, the median range of the first
lidar return over the lit columns and the median range of the lit radar pixels. On the real
training walks the strong returns lie a broad 0-2 m beyond the lidar's first return (a quarter
within ±0.3 m): the radar's brightest surfaces are not what the lidar's ±0.3 m slice meets first.

    .venv/bin/python benchmarks/strong_returns.py ../shared/data/radarhd_dataset5/train data/sim \\
        --out runs/strong_returns.json [--figure runs/strong_returns.png --picks test/247/50,...]
"""

from __future__ import annotations

import argparse
import json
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


def summarise(path: Path, every: int) -> dict:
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


def figure(root: Path, picks: list[str], out: Path) -> None:
    """Radar frames with their first lidar returns (cyan) over them, ``split/traj/frame`` each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 4.2))
    for ax, pick in zip(np.atleast_1d(axes), picks, strict=True):
        split, traj, frame = pick.split("/")
        dataset = RadarHDDataset.open(root / split, trajectories=[traj])
        radar, lidar = dataset.radar(traj, int(frame)), dataset.lidar(traj, int(frame))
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("datasets", nargs="+", type=Path, help="RadarHD datasets (real split folders or generated)")
    parser.add_argument("--every", type=int, default=10, help="every n-th frame of each trajectory")
    parser.add_argument("--out", type=Path, required=True, help="JSON report")
    parser.add_argument("--figure", type=Path, help="also draw --picks of the first dataset's parent folder")
    parser.add_argument("--picks", default="", help="comma-separated split/traj/frame, e.g. test/247/50,train/130/600")
    args = parser.parse_args()
    report = {}
    for path in args.datasets:
        report[str(path)] = row = summarise(path, args.every)
        print(f"{path}: strong columns {row['strong_at_lidar_share']:.2f} within ±{AT_WALL_M} m of the lidar's "
              f"first return, median {row['strong_beyond_lidar_median_m']:+.2f} m beyond it; first wall "
              f"{row['first_wall_median_m']:.2f} m, lit radar {row['radar_lit_median_m']:.2f} m; in front / behind "
              f"{row['front_of_lidar_share']:.2f} / {row['behind_lidar_share']:.2f}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"every": args.every, "strong_share": STRONG_SHARE, "datasets": report}, indent=1))
    if args.figure:
        figure(args.datasets[0].parent, args.picks.split(","), args.figure)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
