"""Dataset statistics shared by ``radarsim inspect`` and the tests: the radar/lidar orientation
check (conventions doc §2) and per-frame image statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarcore.data import RadarHDDataset
from radarcore.geometry import (
    LIDAR_AZIMUTH_BINS,
    LIDAR_AZIMUTH_GRID_DEG,
    RADAR_AZIMUTH_BINS,
    RADAR_AZIMUTH_GRID_DEG,
    RANGE_GRID_M,
)
from radarsim.radar.dsp import RADARHD_MAGNITUDE_FRACTION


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


HISTOGRAM_BINS = np.linspace(0, 256, 9)  # radar intensity histogram edges (8 bins over 1…255)

#: a range band is a run of rows with at least this share of the 64 columns lit (conventions §10)
BAND_ROW_SHARE = 0.25
#: per-frame structure statistics (``frame_structure``), in the order of the tables
STRUCTURE_KEYS = ("blobs", "blob_area_px", "blob_width_columns", "blob_range_extent_rows", "range_bands",
                  "background_fraction", "peak_to_floor")


def frame_structure(radar: np.ndarray) -> dict[str, float]:
    """Structure of one ``[256, 64]`` radar image: what separates compact returns at discrete ranges
    from a speckle carpet.

    ``blobs``: 4-connected components of non-zero pixels; ``blob_area_px``, ``blob_width_columns``
    (azimuth columns spanned) and ``blob_range_extent_rows`` (rows spanned): medians over the blobs;
    ``range_bands``: runs of consecutive rows with ≥ 25 % of the columns lit; ``background_fraction``:
    share of zero pixels; ``peak_to_floor``: 99th percentile over median of the non-zero levels (a
    frame of a few strong returns above a dim floor scores high, a flat carpet near 1). Zeros where
    the frame is empty (``peak_to_floor`` 1).
    """
    from scipy import ndimage

    lit = radar > 0
    labels, n = ndimage.label(lit)  # default structure: 4-connected
    out = dict.fromkeys(STRUCTURE_KEYS, 0.0)
    out["background_fraction"] = float(1 - lit.mean())
    out["peak_to_floor"] = 1.0
    rows = lit.mean(axis=1) >= BAND_ROW_SHARE
    out["range_bands"] = float(np.count_nonzero(rows[1:] & ~rows[:-1]) + int(rows[0]))
    if n == 0:
        return out
    boxes = ndimage.find_objects(labels)
    out["blobs"] = float(n)
    out["blob_area_px"] = float(np.median(np.bincount(labels.ravel())[1:]))
    out["blob_width_columns"] = float(np.median([b[1].stop - b[1].start for b in boxes]))
    out["blob_range_extent_rows"] = float(np.median([b[0].stop - b[0].start for b in boxes]))
    values = radar[lit].astype(np.float64)
    out["peak_to_floor"] = float(np.percentile(values, 99) / max(np.median(values), 1.0))
    return out


#: range bands [m] of ``band_levels_db``: finer near the radar, where the levels change fastest
LEVEL_BAND_EDGES_M = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.8)
#: ``band_levels_db`` of a band without a lit pixel: just below the 5 % cut (−26 dB)
UNLIT_LEVEL_DB = -30.0


def band_levels_db(radar: np.ndarray, edges_m: tuple[float, ...] = LEVEL_BAND_EDGES_M) -> np.ndarray:
    """The brightest pixel of each range band (``edges_m``) of a ``[256, 64]`` radar image, in dB
    of power below the frame's peak: a RadarHD image maps 10·log10|X| linearly from the weakest
    kept bin (taken at the 5 %-of-peak magnitude cut) to the peak, so level p is
    20·log10(0.05)·(1 − p/255) dB (0 at the peak, −26 at the cut); ``UNLIT_LEVEL_DB`` where
    nothing in the band is lit. How fast returns fall with range relative to the strongest one:
    what decides whether far returns clear the cut."""
    span_db = 20 * np.log10(RADARHD_MAGNITUDE_FRACTION)
    band = np.digitize(RANGE_GRID_M, edges_m) - 1
    out = np.full(len(edges_m) - 1, UNLIT_LEVEL_DB)
    for b in range(len(edges_m) - 1):
        rows = radar[band == b]
        peak = int(rows.max()) if rows.size else 0
        if peak > 0:
            out[b] = -span_db * (peak / 255 - 1)
    return out


#: the radar image's azimuth span (conventions §7: points kept within ±70°)
KEPT_AZIMUTH_DEG = 70.0


def nearest_lidar_return_m(lidar: np.ndarray, max_azimuth_deg: float = KEPT_AZIMUTH_DEG) -> float:
    """Range [m] of a ``[256, 512]`` lidar frame's nearest return within ±``max_azimuth_deg``
    (10.8 m, the image's edge, when there is none): how close the walk passes walls and furniture.
    A wall half a metre away sets a radar frame's peak and, through the 5 % cut, hides what lies
    behind it."""
    rows = np.flatnonzero((lidar[:, np.abs(LIDAR_AZIMUTH_GRID_DEG) <= max_azimuth_deg] > 0).any(axis=1))
    return float(RANGE_GRID_M[rows[0]]) if len(rows) else float(RANGE_GRID_M[-1])


#: rows (0.3 m at 10.8 m / 256 rows) a radar pixel must lie before or beyond the lidar's first return in its
#: column to count as in front of or behind it (``lidar_relative_placement``)
PLACEMENT_MARGIN_ROWS = 7
#: per-frame placement statistics, in the order of the tables
PLACEMENT_KEYS = ("front_of_lidar_share", "behind_lidar_share")


def lidar_relative_placement(radar: np.ndarray, lidar: np.ndarray,
                             margin_rows: int = PLACEMENT_MARGIN_ROWS) -> dict[str, float]:
    """Where a ``[256, 64]`` radar frame's lit pixels lie against the geometry of its own
    ``[256, 512]`` lidar frame: in each radar column the nearest lidar return (lidar max-pooled to
    the radar's columns) is the first wall; ``front_of_lidar_share`` is the share of lit radar pixels
    more than ``margin_rows`` before it (what the lidar's ±0.3 m slice does not see: floor,
    furniture below or above it, azimuth sidelobes of near returns), ``behind_lidar_share`` the
    share beyond it (through walls, multipath ghosts). Columns without a lidar return are left out;
    both 0 when no lit pixel is left. Real RadarHD frames put most of their pixels behind the first
    wall (docs: realism)."""
    lit, front, behind = lidar_relative_masks(radar, lidar, margin_rows)
    n = int(lit.sum())
    if n == 0:
        return dict.fromkeys(PLACEMENT_KEYS, 0.0)
    return {"front_of_lidar_share": float(front.sum() / n), "behind_lidar_share": float(behind.sum() / n)}


def lidar_relative_masks(radar: np.ndarray, lidar: np.ndarray,
                         margin_rows: int = PLACEMENT_MARGIN_ROWS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``[256, 64]`` masks of ``lidar_relative_placement``: the lit radar pixels in columns with a
    lidar return, and those of them in front of and behind the first wall."""
    walls = lidar_to_radar_columns(lidar) > 0
    seen = walls.any(axis=0)
    first = np.where(seen, walls.argmax(axis=0), radar.shape[0])
    lit = (radar > 0) & seen[None, :]
    rows = np.arange(radar.shape[0])[:, None]
    return lit, lit & (rows < first - margin_rows), lit & (rows > first + margin_rows)


#: per-frame statistics of the frame's brightest pixel (``strongest_return``), in the order of the tables
PEAK_KEYS = ("peak_range_m", "peak_abs_azimuth_deg", "peak_behind_lidar_m", "peak_lobe_columns")
#: the brightest pixel's lobe: the contiguous columns of its row at least this share of its value (the
#: image's 26 dB span, 10·log10 of the magnitude over 13 units: 0.75 ≈ 6.5 dB of power below the peak)
PEAK_LOBE_LEVEL = 0.75
#: a frame's brightest pixel nearer than this [m] counts as a near peak (``peak_within_1_5_m_share``)
PEAK_NEAR_M = 1.5


def strongest_return(radar: np.ndarray, lidar: np.ndarray) -> dict[str, float]:
    """Where a ``[256, 64]`` radar frame's brightest pixel lies: its range [m], its |azimuth| [deg]
    and how far [m] it lies beyond the first return of the frame's own ``[256, 512]`` lidar in its
    column (lidar max-pooled to the radar's columns; negative: in front of it; NaN when that column
    has no lidar return). The strongest return sets every other pixel's level (the 5 % cut), so
    which surface makes it decides what a frame shows: on the real training walks it lies near
    boresight (median |azimuth| 16°) and a third of a metre beyond the lidar's wall, rarely within
    1.5 m of the radar. NaN everywhere for an empty frame."""
    if not (radar > 0).any():
        return dict.fromkeys(PEAK_KEYS, float("nan"))
    row, column = np.unravel_index(int(np.argmax(radar)), radar.shape)
    walls = lidar_to_radar_columns(lidar)[:, column] > 0
    behind = float(RANGE_GRID_M[row] - RANGE_GRID_M[walls.argmax()]) if walls.any() else float("nan")
    lobe = radar[row] >= PEAK_LOBE_LEVEL * float(radar[row, column])
    left = column - np.argmin(lobe[column::-1]) if not lobe[: column + 1].all() else -1
    right = column + np.argmin(lobe[column:]) if not lobe[column:].all() else len(lobe)
    return {"peak_range_m": float(RANGE_GRID_M[row]),
            "peak_abs_azimuth_deg": float(abs(RADAR_AZIMUTH_GRID_DEG[column])), "peak_behind_lidar_m": behind,
            "peak_lobe_columns": float(right - left - 1)}


def frame_statistics(dataset: RadarHDDataset, every: int = 10) -> dict:
    """Per-frame statistics of radar and lidar images, every ``every``-th frame of each trajectory.

    Returns arrays: ``radar_nonzero [n]``, ``lidar_nonzero [n]``, ``radar_histogram [n, 8]``
    (share of non-zero pixels per intensity bin), ``radar_range_occupancy [256]``,
    ``radar_azimuth_occupancy [64]``, ``lidar_range_occupancy [256]``, ``lidar_azimuth_occupancy [512]``
    (share of frames with a non-zero pixel in each row / column, averaged), ``structure``:
    ``{key: [n]}`` of ``frame_structure`` for every ``STRUCTURE_KEYS`` entry, ``placement``:
    ``{key: [n]}`` of ``lidar_relative_placement`` for every ``PLACEMENT_KEYS`` entry, and
    ``peak``: ``{key: [n]}`` of ``strongest_return`` for every ``PEAK_KEYS`` entry,
    ``band_levels_db [n, bands]`` (``band_levels_db``: each range band's brightest pixel below the
    frame's peak), ``lidar_nearest_m [n]`` (``nearest_lidar_return_m``).
    """
    radar_nz, lidar_nz, hist, levels, nearest = [], [], [], [], []
    structure: dict[str, list[float]] = {key: [] for key in STRUCTURE_KEYS}
    placement: dict[str, list[float]] = {key: [] for key in PLACEMENT_KEYS}
    peak: dict[str, list[float]] = {key: [] for key in PEAK_KEYS}
    occ = {"radar_range": 0.0, "radar_azimuth": 0.0, "lidar_range": 0.0, "lidar_azimuth": 0.0}
    n = 0
    for traj, frames in dataset.frames.items():
        for frame in frames[::every]:
            radar, lidar = dataset.radar(traj, frame), dataset.lidar(traj, frame)
            values = radar[radar > 0]
            radar_nz.append(len(values))
            lidar_nz.append(int(np.count_nonzero(lidar)))
            counts, _ = np.histogram(values, HISTOGRAM_BINS)
            hist.append(counts / max(len(values), 1))
            for key, value in frame_structure(radar).items():
                structure[key].append(value)
            for key, value in lidar_relative_placement(radar, lidar).items():
                placement[key].append(value)
            for key, value in strongest_return(radar, lidar).items():
                peak[key].append(value)
            levels.append(band_levels_db(radar))
            nearest.append(nearest_lidar_return_m(lidar))
            occ["radar_range"] = occ["radar_range"] + (radar > 0).mean(axis=1)
            occ["radar_azimuth"] = occ["radar_azimuth"] + (radar > 0).mean(axis=0)
            occ["lidar_range"] = occ["lidar_range"] + (lidar > 0).mean(axis=1)
            occ["lidar_azimuth"] = occ["lidar_azimuth"] + (lidar > 0).mean(axis=0)
            n += 1
    if n == 0:
        raise ValueError("no frames to inspect")
    out = {"frames": n, "radar_nonzero": np.array(radar_nz), "lidar_nonzero": np.array(lidar_nz),
           "radar_histogram": np.array(hist), "structure": {k: np.array(v) for k, v in structure.items()},
           "placement": {k: np.array(v) for k, v in placement.items()},
           "peak": {k: np.array(v) for k, v in peak.items()}, "band_levels_db": np.array(levels),
           "lidar_nearest_m": np.array(nearest)}
    out.update({f"{k}_occupancy": v / n for k, v in occ.items()})
    return out


def summarise_statistics(stats: dict) -> dict:
    return {
        "frames": stats["frames"],
        "radar_nonzero_mean": float(stats["radar_nonzero"].mean()),
        "radar_nonzero_median": float(np.median(stats["radar_nonzero"])),
        "radar_nonzero_p10_p90": np.percentile(stats["radar_nonzero"], [10, 90]).tolist(),
        "lidar_nonzero_mean": float(stats["lidar_nonzero"].mean()),
        "lidar_nonzero_median": float(np.median(stats["lidar_nonzero"])),
        "radar_intensity_histogram": stats["radar_histogram"].mean(axis=0).round(4).tolist(),
        **{f"{key}_median": float(np.median(values)) for key, values in stats["structure"].items()},
        **{f"{key}_median": float(np.median(values)) for key, values in stats["placement"].items()},
        **{f"{key}_p25_p50_p75": (np.nanpercentile(values, [25, 50, 75]).round(3).tolist()
                                  if np.isfinite(values).any() else None) for key, values in stats["peak"].items()},
        "peak_within_1_5_m_share": float(np.mean(stats["peak"]["peak_range_m"] < PEAK_NEAR_M)),
        "lidar_nearest_m_p10_p50": np.percentile(stats["lidar_nearest_m"], [10, 50]).round(3).tolist(),
        "lidar_nearest_under_0_8_m_share": float(np.mean(stats["lidar_nearest_m"] < 0.8)),
        "level_bands_m": list(LEVEL_BAND_EDGES_M),
        "band_levels_db_median": np.median(stats["band_levels_db"], axis=0).round(2).tolist(),
        "radar_mean_range_m": float(_mean_position(stats["radar_range_occupancy"], RANGE_GRID_M)),
        "lidar_mean_range_m": float(_mean_position(stats["lidar_range_occupancy"], RANGE_GRID_M)),
        "radar_range_occupancy": stats["radar_range_occupancy"].round(5).tolist(),
        "radar_azimuth_occupancy": stats["radar_azimuth_occupancy"].round(5).tolist(),
        "lidar_range_occupancy": stats["lidar_range_occupancy"].round(5).tolist(),
        "lidar_azimuth_occupancy": stats["lidar_azimuth_occupancy"].round(5).tolist(),
    }


def _mean_position(weights: np.ndarray, grid: np.ndarray) -> float:
    return float((weights * grid).sum() / max(weights.sum(), 1e-12))


def _wasserstein_1d(p: np.ndarray, q: np.ndarray, grid: np.ndarray) -> float:
    """Earth mover's distance between two non-negative profiles on a common grid (normalised)."""
    p = p / max(p.sum(), 1e-12)
    q = q / max(q.sum(), 1e-12)
    return float(np.sum(np.abs(np.cumsum(p) - np.cumsum(q))[:-1] * np.diff(grid)))


def _sample_emd(a: np.ndarray, b: np.ndarray) -> float:
    """Earth mover's distance between two samples' empirical distributions."""
    from scipy.stats import wasserstein_distance

    return float(wasserstein_distance(a, b))


#: structure statistics compared on a log scale (counts and sizes: a factor 2 is a factor 2 anywhere)
LOG_STRUCTURE_KEYS = ("blobs", "blob_area_px", "blob_width_columns", "blob_range_extent_rows", "range_bands",
                      "peak_to_floor")


def compare_statistics(a: dict, b: dict) -> dict:
    """Distances between two datasets' statistics (``a`` − ``b``): ratios of means, EMDs of the
    per-frame distributions, ``<structure>_log10_emd`` for each of ``LOG_STRUCTURE_KEYS`` and their
    mean ``structure_log10_emd``, ``background_fraction_emd``, and ``<placement>_emd`` (shares,
    0–1) for each of ``PLACEMENT_KEYS`` with their mean ``placement_emd``."""
    rng_grid = RANGE_GRID_M
    placement = {f"{key}_emd": _sample_emd(a["placement"][key], b["placement"][key]) for key in PLACEMENT_KEYS}
    structure = {f"{key}_log10_emd": _sample_emd(np.log10(a["structure"][key] + 1.0),
                                                 np.log10(b["structure"][key] + 1.0))
                 for key in LOG_STRUCTURE_KEYS}
    return {
        **structure,
        "structure_log10_emd": float(np.mean(list(structure.values()))),
        "background_fraction_emd": _sample_emd(a["structure"]["background_fraction"],
                                               b["structure"]["background_fraction"]),
        **placement,
        "placement_emd": float(np.mean(list(placement.values()))),
        "radar_nonzero_mean_ratio": float(a["radar_nonzero"].mean() / max(b["radar_nonzero"].mean(), 1e-12)),
        # spread matters too: frames swamped by noise and frames with one dominant peak average out
        "radar_nonzero_log10_emd": _sample_emd(np.log10(a["radar_nonzero"] + 1.0), np.log10(b["radar_nonzero"] + 1.0)),
        "lidar_nonzero_mean_ratio": float(a["lidar_nonzero"].mean() / max(b["lidar_nonzero"].mean(), 1e-12)),
        "radar_histogram_total_variation": float(0.5 * np.abs(a["radar_histogram"].mean(0)
                                                              - b["radar_histogram"].mean(0)).sum()),
        "radar_range_emd_m": _wasserstein_1d(a["radar_range_occupancy"], b["radar_range_occupancy"], rng_grid),
        "lidar_range_emd_m": _wasserstein_1d(a["lidar_range_occupancy"], b["lidar_range_occupancy"], rng_grid),
        "radar_azimuth_emd_deg": _wasserstein_1d(a["radar_azimuth_occupancy"], b["radar_azimuth_occupancy"],
                                                 np.linspace(-90, 90, 64)),
        "lidar_azimuth_emd_deg": _wasserstein_1d(a["lidar_azimuth_occupancy"], b["lidar_azimuth_occupancy"],
                                                 np.linspace(-90, 90, 512)),
    }


def side_by_side(datasets: dict[str, RadarHDDataset], path, frames_per_dataset: int = 3) -> None:
    """A picture: for each dataset, a few frames' radar (upsampled to 512 columns) and lidar images."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = len(datasets)
    fig, axes = plt.subplots(rows, 2 * frames_per_dataset, figsize=(2.2 * 2 * frames_per_dataset, 2.6 * rows),
                             dpi=80, squeeze=False)
    for r, (name, ds) in enumerate(datasets.items()):
        keys = [(t, f) for t, frames in ds.frames.items() for f in frames]
        picks = [keys[int(i)] for i in np.linspace(0, len(keys) - 1, frames_per_dataset)]
        for c, (traj, frame) in enumerate(picks):
            for j, (image, kind) in enumerate(((np.repeat(ds.radar(traj, frame), 8, axis=1), "radar"),
                                               (ds.lidar(traj, frame), "lidar"))):
                ax = axes[r, 2 * c + j]
                ax.imshow(image, origin="lower", aspect="auto", cmap="magma", extent=[-90, 90, 0, 10.8])
                ax.set_title(f"{name} {traj}/{frame} {kind}", fontsize=7)
                ax.tick_params(labelsize=6)
    for ax in axes[:, 0]:
        ax.set_ylabel("range [m]", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
