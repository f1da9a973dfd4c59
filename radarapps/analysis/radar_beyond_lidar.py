"""How far beyond the lidar's geometry a dataset's radar energy lies (``radarsim
radar-beyond-lidar``): per dataset, the quantiles of the first lidar wall per radar column
(|azimuth| < 70°), of the lidar's and the radar's range occupancy (share of lit pixels per row, all
frames), and the mean per-frame Pearson correlation between the radar's range profile and the
lidar's stretched by a factor s (a lidar feature at range r moved to s·r; both profiles smoothed
by 3 rows).

On the shipped data (measured 2026-12-16): real walks' radar profiles match the lidar's best
stretched by ~1.2 (their radar occupancy median 4.4 m against the lidar's 2.75 m), twins of
training walks by ~1.1, procedural offices by 1.0.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from radarapps.analysis.run_record import environment
from radarapps.analysis.statistics import KEPT_AZIMUTH_DEG, lidar_to_radar_columns
from radarcore.data import RadarHDDataset
from radarcore.geometry import RADAR_AZIMUTH_GRID_DEG, RANGE_GRID_M

STRETCHES = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.6, 2.0)
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
KEPT_COLUMNS = np.abs(RADAR_AZIMUTH_GRID_DEG) <= KEPT_AZIMUTH_DEG  #: radar columns within ±70°


def occupancy_quantiles(occupancy: np.ndarray) -> list[float]:
    """The ranges [m] below which ``QUANTILES`` of a range occupancy profile lie."""
    cumulative = np.cumsum(occupancy) / occupancy.sum()
    return [round(float(RANGE_GRID_M[np.searchsorted(cumulative, q)]), 2) for q in QUANTILES]


def measure(path: Path | str, every: int) -> dict:
    """One dataset, every ``every``-th frame of each trajectory (module doc): quantiles [m] and the
    correlation of the range profiles per stretch, with the best stretch."""
    ds = RadarHDDataset.open(path)
    rows = np.arange(256.0)
    first_walls, correlation, n = [], np.zeros(len(STRETCHES)), 0
    lidar_occ, radar_occ = np.zeros(256), np.zeros(256)
    for traj, frames in ds.frames.items():
        for frame in frames[::every]:
            radar, lidar = ds.radar(traj, frame) > 0, ds.lidar(traj, frame) > 0
            walls = lidar_to_radar_columns(lidar)[:, KEPT_COLUMNS]
            seen = walls.any(axis=0)
            first_walls += RANGE_GRID_M[walls.argmax(axis=0)[seen]].tolist()
            lidar_occ += lidar.mean(axis=1)
            radar_occ += radar.mean(axis=1)
            radar_profile = gaussian_filter1d(radar.mean(axis=1), 3)
            lidar_profile = gaussian_filter1d(lidar.mean(axis=1), 3)
            if radar_profile.std() > 0 and lidar_profile.std() > 0:
                correlation += [np.corrcoef(radar_profile, np.interp(rows / s, rows, lidar_profile))[0, 1]
                                for s in STRETCHES]
                n += 1
    by_stretch = {f"{s:g}": round(float(c / max(n, 1)), 3) for s, c in zip(STRETCHES, correlation, strict=True)}
    return {"frames": n,
            "first_wall_m_quantiles": np.percentile(first_walls, [100 * q for q in QUANTILES]).round(2).tolist(),
            "lidar_occupancy_m_quantiles": occupancy_quantiles(lidar_occ),
            "radar_occupancy_m_quantiles": occupancy_quantiles(radar_occ),
            "correlation_by_stretch": by_stretch, "best_stretch": float(max(by_stretch, key=by_stretch.get))}


def radar_beyond_lidar(datasets: Sequence[Path | str], every: int = 10,
                       progress: Callable[[str], None] | None = None) -> dict:
    """The report: ``measure`` of each dataset, keyed by its path."""
    report = {}
    for path in datasets:
        report[str(path)] = r = measure(path, every)
        if progress:
            progress(f"{path}: first lidar wall p10/25/50/75/90 {r['first_wall_m_quantiles']} m; lidar occupancy "
                     f"{r['lidar_occupancy_m_quantiles']} m; radar occupancy {r['radar_occupancy_m_quantiles']} m; "
                     f"radar range profile best matches the lidar's stretched by {r['best_stretch']:g} "
                     f"({r['correlation_by_stretch']})")
    return {"benchmark": "radar_beyond_lidar", "environment": environment(), **report}
