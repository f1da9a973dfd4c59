"""One realism knob scanned on real-to-sim twins (``radarsim twin-knob-scan``): for each value, the
chosen frames of each real trajectory are re-simulated at their poses (the other knobs at
``REALISM_DEFAULTS``, or what ``base`` holds) and each real radar frame is compared with its twin
(median CFAR Chamfer / MHD, image and range-profile correlation, as ``radarsim twin`` reports them),
and the range shift of the twin images that aligns them best with the real ones (mean Pearson
correlation over frames against a shift of whole rows). Beside them: where the lit pixels lie
against the real lidar's first wall, the lit share and level by range band, the peak-relative
level by range band and the brightest pixel, for the twins and the real frames.

Use training trajectories only (a scan selects); the real test set is for final figures.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from radarapps.analysis.agreement import AGREEMENT_CFAR_DB
from radarapps.analysis.statistics import (
    BAND_ROW_SHARE,
    LEVEL_BAND_EDGES_M,
    PEAK_KEYS,
    PEAK_NEAR_M,
    _correlation,
    band_levels_db,
    lidar_relative_masks,
    lidar_relative_placement,
    strongest_return,
)
from radarapps.experiments.twin import (
    TwinSettings,
    agreement_rows,
    simulate_twin,
    summarise_agreement,
    twin_frames,
    twin_geometry,
    write_twin_files,
)
from radarcore.data import RadarHDDataset
from radarcore.geometry import MAX_RANGE_M, RANGE_GRID_M
from radarsim.dataset.knobs import REALISM_DEFAULTS, check_knobs

ROW_M = float(RANGE_GRID_M[1])  #: one radar image row [m]
#: the shifts of the twin images tried against the real ones [rows; positive: further]
SHIFTS_ROWS = np.arange(-10, 16)
#: range bands [m] of ``range_band_shares``
BAND_EDGES_M = (0.0, 2.0, 4.0, 6.0, MAX_RANGE_M)


def best_shift(real: RadarHDDataset, twin: RadarHDDataset, traj: str, frames: Sequence[int],
               shifts: np.ndarray) -> np.ndarray:
    """Mean correlation of real radar frames with their twins shifted by ``shifts`` rows (further)."""
    total, n = np.zeros(len(shifts)), 0
    for j, frame in enumerate(frames):
        r, t = real.radar(traj, frame).astype(np.float64), twin.radar(traj, j).astype(np.float64)
        if r.sum() == 0 or t.sum() == 0:
            continue
        for k, s in enumerate(shifts):
            moved = np.zeros_like(t)
            if s >= 0:
                moved[s:] = t[: len(t) - s]
            else:
                moved[:s] = t[-s:]
            total[k] += _correlation(r, moved)
        n += 1
    return total / max(n, 1)


def front_pixels(radar: np.ndarray, lidar: np.ndarray) -> tuple[int, int]:
    """Lit pixels of a radar frame in front of its lidar's first wall (``lidar_relative_placement``'s
    rule), and how many of them lie in streak rows (``BAND_ROW_SHARE`` of the row's columns lit)."""
    _, front, _ = lidar_relative_masks(radar, lidar)
    streak = (radar > 0).mean(axis=1) >= BAND_ROW_SHARE
    return int(front.sum()), int(front[streak].sum())


def range_band_shares(radar: np.ndarray) -> np.ndarray:
    """Lit pixels of a radar frame per range band (``BAND_EDGES_M``) and their summed levels:
    ``[2, bands]`` (pixel counts, level sums)."""
    band = np.digitize(RANGE_GRID_M, BAND_EDGES_M[1:-1])
    lit = radar > 0
    return np.array([[lit[band == b].sum() for b in range(len(BAND_EDGES_M) - 1)],
                     [radar[band == b].astype(np.float64).sum() for b in range(len(BAND_EDGES_M) - 1)]])


def scan_settings(floor_material: str | None = None, ceiling_material: str | None = None,
                  floorplan: dict[str, str] | None = None, settings: TwinSettings | None = None) -> TwinSettings:
    """The twins' settings: ``settings`` (default ``TwinSettings()``) with the floor's and ceiling's
    radar materials and other ``FloorplanSettings`` fields (``floorplan``: name → value as text,
    converted to the field's type)."""
    settings = settings or TwinSettings()
    surfaces: dict[str, object] = {key: value for key, value in (("floor_material", floor_material),
                                                                 ("ceiling_material", ceiling_material)) if value}
    names = [f.name for f in fields(settings.floorplan)]
    for key, value in (floorplan or {}).items():
        if key not in names:
            raise ValueError(f"--floorplan {key}={value}: no such FloorplanSettings field; fields: {', '.join(names)}")
        kind = type(getattr(settings.floorplan, key))
        try:
            surfaces[key] = kind(value)
        except ValueError:
            raise ValueError(f"--floorplan {key}={value}: expected a {kind.__name__}") from None
    if surfaces:
        settings = replace(settings, floorplan=replace(settings.floorplan, **surfaces))
    return settings


def scan_knob(real_path: Path | str, trajectories: Sequence[str], knob: str, values: Sequence[float], out: Path, *,
              base: dict[str, float] | None = None, frames: int = 24, stride: int = 25,
              settings: TwinSettings | None = None, max_depth: int = 3,
              progress: Callable[[str], None] | None = None) -> dict:
    """Twins of ``trajectories`` (``frames`` real frames each, every ``stride``-th) re-simulated in
    ``OUT/<knob>=<value>/`` at each of ``values`` of ``knob``, on top of ``REALISM_DEFAULTS`` and
    ``base``; writes ``OUT/scan.json`` and returns it (``results``: value → the figures of the
    module doc). ``settings``: how the twins are made (default ``TwinSettings()``)."""
    settings = settings or TwinSettings()
    base = {**REALISM_DEFAULTS, **(base or {})}
    check_knobs({knob: None, **base})
    trajs = list(trajectories)
    real = RadarHDDataset.open(real_path, trajs)
    out = Path(out)
    geometry = {}
    for traj in trajs:
        if progress:
            progress(f"{traj}: poses, floor plan")
        g = twin_geometry(real, traj, settings)
        geometry[traj] = (g, twin_frames(len(g.poses) - 1, 0, frames, stride))
    shifts = SHIFTS_ROWS
    results = {}
    for value in (float(v) for v in values):
        folder = out / f"{knob}={value:g}"
        rows, alignment, placement = [], [], {"twin": [], "real": []}
        fronts = {"twin": np.zeros(2), "real": np.zeros(2)}
        bands = {"twin": np.zeros((2, len(BAND_EDGES_M) - 1)), "real": np.zeros((2, len(BAND_EDGES_M) - 1))}
        levels = {"twin": [], "real": []}
        peaks = {"twin": [], "real": []}
        for traj, (g, chosen) in geometry.items():
            paths = write_twin_files(g, folder, chosen, settings)
            simulate_twin(paths, traj, len(chosen), folder / "dataset" / traj, overrides={**base, knob: value},
                          realism_defaults=False, progress=False, max_depth=max_depth)
            twin = RadarHDDataset.open(folder / "dataset" / traj)
            rows += agreement_rows(real, twin, traj, chosen, g.poses[chosen, :3, 3], AGREEMENT_CFAR_DB)
            alignment.append(best_shift(real, twin, traj, chosen, shifts))
            for j, frame in enumerate(chosen):
                twin_radar, real_radar = twin.radar(traj, j), real.radar(traj, frame)
                real_lidar = real.lidar(traj, frame)
                placement["twin"].append(lidar_relative_placement(twin_radar, real_lidar))
                placement["real"].append(lidar_relative_placement(real_radar, real_lidar))
                fronts["twin"] += front_pixels(twin_radar, real_lidar)
                fronts["real"] += front_pixels(real_radar, real_lidar)
                bands["twin"] += range_band_shares(twin_radar)
                bands["real"] += range_band_shares(real_radar)
                levels["twin"].append(band_levels_db(twin_radar))
                levels["real"].append(band_levels_db(real_radar))
                peaks["twin"].append(strongest_return(twin_radar, real_lidar))
                peaks["real"].append(strongest_return(real_radar, real_lidar))
        summary = summarise_agreement(rows)
        curve = np.mean(alignment, axis=0)
        results[value] = {"twin": summary["twin"]["median"], "other_pose": summary["other_pose"]["median"],
                          "best_shift_m": float(shifts[np.argmax(curve)] * ROW_M),
                          "placement_vs_real_lidar": {who: {k: float(np.median([p[k] for p in per_frame]))
                                                            for k in ("front_of_lidar_share", "behind_lidar_share")}
                                                      for who, per_frame in placement.items()},
                          "front_pixels": {who: int(v[0]) for who, v in fronts.items()},
                          "front_in_streak_rows_share": {who: float(v[1] / max(v[0], 1)) for who, v in fronts.items()},
                          "range_bands_m": list(BAND_EDGES_M),
                          "lit_share_by_range": {who: (v[0] / max(v[0].sum(), 1)).round(3).tolist()
                                                 for who, v in bands.items()},
                          "mean_level_by_range": {who: (v[1] / np.maximum(v[0], 1)).round(1).tolist()
                                                  for who, v in bands.items()},
                          "level_bands_m": list(LEVEL_BAND_EDGES_M),
                          "peak_relative_level_db": {who: np.median(v, axis=0).round(1).tolist()
                                                     for who, v in levels.items()},
                          "peak_relative_level_real_minus_twin_db":
                              np.median(np.subtract(levels["real"], levels["twin"]), axis=0).round(1).tolist(),
                          "strongest_return_median": {who: {k: float(np.nanmedian([p[k] for p in per_frame]))
                                                            for k in PEAK_KEYS} for who, per_frame in peaks.items()},
                          "strongest_return_within_1_5_m_share": {
                              who: float(np.mean([p["peak_range_m"] < PEAK_NEAR_M for p in per_frame]))
                              for who, per_frame in peaks.items()},
                          "correlation_by_shift": {f"{s * ROW_M:+.3f}": float(c)
                                                   for s, c in zip(shifts, curve, strict=True)}}
        if progress:
            progress(value_line(knob, value, results[value]))
    report = {"knob": knob, "base": base, "trajectories": trajs, "frames": frames, "stride": stride,
              "results": results}
    out.mkdir(parents=True, exist_ok=True)
    (out / "scan.json").write_text(json.dumps(report, indent=1))
    return report


def value_line(knob: str, value: float, result: dict) -> str:
    """One line of a scanned value's figures."""
    twin_median = result["twin"]
    near = result["strongest_return_within_1_5_m_share"]
    return (f"{knob} = {value:g}: Chamfer {twin_median['chamfer_m']:.3f} m, MHD {twin_median['mhd_m']:.3f} m, "
            f"image corr {twin_median['image_corr']:.3f}, range corr {twin_median['range_corr']:.3f}; "
            f"real aligns best with the twin shifted {result['best_shift_m']:+.3f} m; in front of / behind "
            "the real lidar's first wall: " + ", ".join(
                f"{who} {p['front_of_lidar_share']:.2f} / {p['behind_lidar_share']:.2f}"
                for who, p in result["placement_vs_real_lidar"].items())
            + "; front pixels " + ", ".join(f"{who} {n} ({result['front_in_streak_rows_share'][who]:.2f} in "
                                            "streak rows)" for who, n in result["front_pixels"].items())
            + f"; lit share by range {'/'.join(f'{e:g}' for e in BAND_EDGES_M)} m: " + ", ".join(
                f"{who} {' '.join(f'{x:.2f}' for x in v)}"
                for who, v in result["lit_share_by_range"].items())
            + f"; peak-relative level by range {'/'.join(f'{e:g}' for e in LEVEL_BAND_EDGES_M)} m, real − twin: "
            + " ".join(f"{x:+.1f}" for x in result["peak_relative_level_real_minus_twin_db"]) + " dB"
            + "; brightest pixel (median range / abs. azimuth / beyond the real lidar's wall / lobe, share "
            "within 1.5 m): "
            + ", ".join(f"{who} {p['peak_range_m']:.2f} m / {p['peak_abs_azimuth_deg']:.0f}° / "
                        f"{p['peak_behind_lidar_m']:+.2f} m / {p['peak_lobe_columns']:.0f} columns, {near[who]:.2f}"
                        for who, p in result["strongest_return_median"].items()))
