"""One realism knob scanned on real-to-sim twins: for each value, the chosen frames of each real
trajectory are re-simulated at their poses (the other knobs at ``REALISM_DEFAULTS``) and each real
radar frame is compared with its twin (median CFAR Chamfer / MHD, image and range-profile
correlation, as ``radarsim twin`` reports them), and the range shift of the twin images that
aligns them best with the real ones (mean Pearson correlation over frames against a shift of
whole rows).

    .venv/bin/python benchmarks/twin_knob_scan.py ../shared/data/radarhd_dataset5/train \\
        --trajs 112,126 --knob radar.range_bias_m --values 0,0.1,0.2,0.3 --out runs/bias_scan

Use training trajectories only (a scan selects); the real test set is for final figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT  # noqa: E402

from radarcore.geometry import MAX_RANGE_M, RANGE_GRID_M  # noqa: E402

ROW_M = float(RANGE_GRID_M[1])  #: one radar image row [m]


def best_shift(real, twin, traj: str, frames: list[int], shifts: np.ndarray) -> np.ndarray:
    """Mean correlation of real radar frames with their twins shifted by ``shifts`` rows (further)."""
    from radarapps.analysis.statistics import _correlation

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
    from radarapps.analysis.statistics import BAND_ROW_SHARE, lidar_relative_masks

    _, front, _ = lidar_relative_masks(radar, lidar)
    streak = (radar > 0).mean(axis=1) >= BAND_ROW_SHARE
    return int(front.sum()), int(front[streak].sum())


#: range bands [m] of ``range_band_shares``
BAND_EDGES_M = (0.0, 2.0, 4.0, 6.0, MAX_RANGE_M)


def range_band_shares(radar: np.ndarray) -> np.ndarray:
    """Lit pixels of a radar frame per range band (``BAND_EDGES_M``) and their summed levels:
    ``[2, bands]`` (pixel counts, level sums)."""
    band = np.digitize(RANGE_GRID_M, BAND_EDGES_M[1:-1])
    lit = radar > 0
    return np.array([[lit[band == b].sum() for b in range(len(BAND_EDGES_M) - 1)],
                     [radar[band == b].astype(np.float64).sum() for b in range(len(BAND_EDGES_M) - 1)]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("real", type=Path, help="real RadarHD dataset (training trajectories)")
    parser.add_argument("--trajs", required=True, help="comma-separated real trajectories")
    parser.add_argument("--knob", required=True,
                        help="knob name as in `radarsim generate --set`, e.g. radar.range_bias_m")
    parser.add_argument("--values", required=True, help="comma-separated values of the knob (its unit)")
    parser.add_argument("--frames", type=int, default=24, help="frames per trajectory")
    parser.add_argument("--stride", type=int, default=25, help="every n-th real frame")
    parser.add_argument("--floor-material", default=None, help="radar material of the twins' floor (default: "
                        "the floor plan's, carpet)")
    parser.add_argument("--ceiling-material", default=None, help="radar material of the twins' ceiling (default: "
                        "ceiling_board)")
    parser.add_argument("--max-depth", type=int, default=3, help="interactions per path of the twins' tracer")
    parser.add_argument("--floorplan", action="append", default=[], metavar="KEY=VALUE",
                        help="a FloorplanSettings field for the twins' meshes, e.g. frame_post_m=0.06 (repeatable)")
    parser.add_argument("--set", action="append", default=[], metavar="KNOB=VALUE", dest="base",
                        help="another knob held at this value for every scanned value, on top of REALISM_DEFAULTS "
                        "(repeatable), e.g. office.diffuse_scale=0.25")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "twin_knob_scan")
    args = parser.parse_args()

    from typer import BadParameter

    from radarapps.analysis.statistics import (
        LEVEL_BAND_EDGES_M,
        PEAK_KEYS,
        PEAK_NEAR_M,
        band_levels_db,
        lidar_relative_placement,
        strongest_return,
    )
    from radarapps.experiments.twin import (
        AGREEMENT_CFAR_DB,
        TwinSettings,
        agreement_rows,
        simulate_twin,
        summarise_agreement,
        twin_frames,
        twin_geometry,
        write_twin_files,
    )
    from radarapps.sim_cli import parse_knobs
    from radarcore.data import RadarHDDataset
    from radarsim.dataset.knobs import REALISM_DEFAULTS, check_knobs

    try:
        base = {**REALISM_DEFAULTS, **(parse_knobs(args.base) or {})}
    except BadParameter as exc:  # names the item and the expected form
        parser.error(f"--set: {exc.message}")
    check_knobs({args.knob: None, **base})
    trajs = args.trajs.split(",")
    real = RadarHDDataset.open(args.real, trajs)
    settings = TwinSettings()
    surfaces = {key: value for key, value in (("floor_material", args.floor_material),
                                              ("ceiling_material", args.ceiling_material)) if value}
    for item in args.floorplan:
        key, _, value = item.partition("=")
        surfaces[key] = type(getattr(settings.floorplan, key))(value)
    if surfaces:
        settings = replace(settings, floorplan=replace(settings.floorplan, **surfaces))
    geometry = {}
    for traj in trajs:
        print(f"{traj}: poses, floor plan", flush=True)
        g = twin_geometry(real, traj, settings)
        geometry[traj] = (g, twin_frames(len(g.poses) - 1, 0, args.frames, args.stride))
    shifts = np.arange(-10, 16)
    results = {}
    for value in (float(v) for v in args.values.split(",")):
        folder = args.out / f"{args.knob}={value:g}"
        rows, alignment, placement = [], [], {"twin": [], "real": []}
        fronts = {"twin": np.zeros(2), "real": np.zeros(2)}
        bands = {"twin": np.zeros((2, len(BAND_EDGES_M) - 1)), "real": np.zeros((2, len(BAND_EDGES_M) - 1))}
        levels = {"twin": [], "real": []}
        peaks = {"twin": [], "real": []}
        for traj, (g, frames) in geometry.items():
            paths = write_twin_files(g, folder, frames, settings)
            simulate_twin(paths, traj, len(frames), folder / "dataset" / traj, overrides={**base,
                          args.knob: value}, realism_defaults=False, progress=False, max_depth=args.max_depth)
            twin = RadarHDDataset.open(folder / "dataset" / traj)
            rows += agreement_rows(real, twin, traj, frames, g.poses[frames, :3, 3], AGREEMENT_CFAR_DB)
            alignment.append(best_shift(real, twin, traj, frames, shifts))
            for j, frame in enumerate(frames):
                placement["twin"].append(lidar_relative_placement(twin.radar(traj, j), real.lidar(traj, frame)))
                placement["real"].append(lidar_relative_placement(real.radar(traj, frame), real.lidar(traj, frame)))
                fronts["twin"] += front_pixels(twin.radar(traj, j), real.lidar(traj, frame))
                fronts["real"] += front_pixels(real.radar(traj, frame), real.lidar(traj, frame))
                bands["twin"] += range_band_shares(twin.radar(traj, j))
                bands["real"] += range_band_shares(real.radar(traj, frame))
                levels["twin"].append(band_levels_db(twin.radar(traj, j)))
                levels["real"].append(band_levels_db(real.radar(traj, frame)))
                peaks["twin"].append(strongest_return(twin.radar(traj, j), real.lidar(traj, frame)))
                peaks["real"].append(strongest_return(real.radar(traj, frame), real.lidar(traj, frame)))
        summary = summarise_agreement(rows)
        curve = np.mean(alignment, axis=0)
        results[value] = {"twin": summary["twin"]["median"], "other_pose": summary["other_pose"]["median"],
                          "best_shift_m": float(shifts[np.argmax(curve)] * ROW_M),
                          "placement_vs_real_lidar": {who: {k: float(np.median([p[k] for p in values]))
                                                            for k in ("front_of_lidar_share", "behind_lidar_share")}
                                                      for who, values in placement.items()},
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
                          "strongest_return_median": {who: {k: float(np.nanmedian([p[k] for p in values]))
                                                            for k in PEAK_KEYS} for who, values in peaks.items()},
                          "strongest_return_within_1_5_m_share": {
                              who: float(np.mean([p["peak_range_m"] < PEAK_NEAR_M for p in values]))
                              for who, values in peaks.items()},
                          "correlation_by_shift": {f"{s * ROW_M:+.3f}": float(c)
                                                   for s, c in zip(shifts, curve, strict=True)}}
        twin_median = summary["twin"]["median"]
        near = results[value]["strongest_return_within_1_5_m_share"]
        print(f"{args.knob} = {value:g}: Chamfer {twin_median['chamfer_m']:.3f} m, MHD {twin_median['mhd_m']:.3f} m, "
              f"image corr {twin_median['image_corr']:.3f}, range corr {twin_median['range_corr']:.3f}; "
              f"real aligns best with the twin shifted {results[value]['best_shift_m']:+.3f} m; in front of / behind "
              "the real lidar's first wall: " + ", ".join(
                  f"{who} {p['front_of_lidar_share']:.2f} / {p['behind_lidar_share']:.2f}"
                  for who, p in results[value]["placement_vs_real_lidar"].items())
              + "; front pixels " + ", ".join(f"{who} {n} ({results[value]['front_in_streak_rows_share'][who]:.2f} in "
                                              "streak rows)" for who, n in results[value]["front_pixels"].items())
              + f"; lit share by range {'/'.join(f'{e:g}' for e in BAND_EDGES_M)} m: " + ", ".join(
                  f"{who} {' '.join(f'{x:.2f}' for x in v)}"
                  for who, v in results[value]["lit_share_by_range"].items())
              + f"; peak-relative level by range {'/'.join(f'{e:g}' for e in LEVEL_BAND_EDGES_M)} m, real − twin: "
              + " ".join(f"{x:+.1f}" for x in results[value]["peak_relative_level_real_minus_twin_db"]) + " dB"
              + "; brightest pixel (median range / abs. azimuth / beyond the real lidar's wall / lobe, share "
              "within 1.5 m): "
              + ", ".join(f"{who} {p['peak_range_m']:.2f} m / {p['peak_abs_azimuth_deg']:.0f}° / "
                          f"{p['peak_behind_lidar_m']:+.2f} m / {p['peak_lobe_columns']:.0f} columns, {near[who]:.2f}"
                          for who, p in results[value]["strongest_return_median"].items()),
              flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scan.json").write_text(json.dumps({"knob": args.knob, "base": base, "trajectories": trajs,
                                                    "frames": args.frames, "stride": args.stride, "results": results},
                                                   indent=1))
    print(f"wrote {args.out / 'scan.json'}")


if __name__ == "__main__":
    main()
