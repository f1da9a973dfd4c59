"""The realism table: named synthetic datasets against the real training set, beside the real test
set against the same training set (the real-vs-real floor), with the statistics, the realism
distance and the two-sample tests of ``radarsim inspect`` computed once and the same way for all.

    .venv/bin/python benchmarks/realism_table.py --dataset "old defaults=data/odo_sim" \\
        --dataset "physics=data/sim_physics" --classifier features --out runs/realism_table

Writes ``OUT.json`` and ``OUT.md`` (one row per dataset, the reference last). Ratios are synthetic
median / real-training median; "within" marks the realism targets (pixels 0.8–1.25×, blobs and
range bands ±20 %).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import environment  # noqa: E402

from radarapps.analysis.realism import realism_distance, two_sample_test
from radarapps.analysis.statistics import (
    LEVEL_BAND_EDGES_M,
    PLACEMENT_KEYS,
    compare_statistics,
    frame_statistics,
    summarise_statistics,
)
from radarcore.data import RadarHDDataset

COLUMNS = ("radar_nonzero", "blobs", "blob_area_px", "blob_width_columns", "range_bands")


def medians(stats: dict) -> dict[str, float]:
    out = {"radar_nonzero": float(np.median(stats["radar_nonzero"]))}
    out.update({k: float(np.median(stats["structure"][k])) for k in COLUMNS[1:]})
    out.update({k: float(np.median(stats["placement"][k])) for k in PLACEMENT_KEYS})
    summary = summarise_statistics(stats)
    out["band_levels_db"] = summary["band_levels_db_median"]
    out["lidar_nearest_m_p10"], out["lidar_nearest_m"] = summary["lidar_nearest_m_p10_p50"]
    # None: no frame with a lit pixel (or a wall)
    for key in ("peak_abs_azimuth_deg", "peak_behind_lidar_m", "peak_lobe_columns"):
        quartiles = summary[f"{key}_p25_p50_p75"]
        out[key] = float("nan") if quartiles is None else quartiles[1]
    out["peak_within_1_5_m_share"] = summary["peak_within_1_5_m_share"]
    return out


#: range bands (their lower edges [m], of ``LEVEL_BAND_EDGES_M``) whose peak-relative level the table shows
LEVEL_COLUMNS_M = (2.0, 4.0, 6.0, 8.0)


LEVEL_HEADER = " / ".join(f"{e:g}–{LEVEL_BAND_EDGES_M[LEVEL_BAND_EDGES_M.index(e) + 1]:g}"
                          for e in LEVEL_COLUMNS_M) + " m"


def level_cells(levels: list[float]) -> str:
    return " / ".join(f"{levels[LEVEL_BAND_EDGES_M.index(edge)]:.0f}" for edge in LEVEL_COLUMNS_M)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", action="append", required=True, metavar="NAME=PATH")
    parser.add_argument("--real", default="../shared/data/radarhd_dataset5/train")
    parser.add_argument("--reference", default="../shared/data/radarhd_dataset5/test")
    parser.add_argument("--real-every", type=int, default=2, help="every n-th real frame for the statistics")
    parser.add_argument("--classifier", action="append", choices=("features", "cnn"),
                        help="two-sample classifiers (repeatable; default features)")
    parser.add_argument("--no-two-sample", action="store_true", help="statistics and distances only (fast)")
    parser.add_argument("--out", type=Path, default=Path("runs/realism_table"))
    args = parser.parse_args()
    classifiers = [] if args.no_two_sample else args.classifier or ["features"]
    real = RadarHDDataset.open(args.real)
    real_stats = frame_statistics(real, args.real_every)
    real_medians = medians(real_stats)
    named = [tuple(d.split("=", 1)) for d in args.dataset] + [("real test (reference)", args.reference)]
    rows = []
    for name, path in named:
        started = time.perf_counter()
        dataset = RadarHDDataset.open(path)
        reference = name.endswith("(reference)")
        stats = frame_statistics(dataset, args.real_every if reference else 1)
        distances = compare_statistics(stats, real_stats)
        row = {"name": name, "path": path, "frames": stats["frames"], "trajectories": len(dataset.trajectories),
               "medians": medians(stats), "realism_distance": realism_distance(distances), "distances": distances,
               "two_sample": {c: {k: v for k, v in two_sample_test(real, dataset, classifier=c).items()
                                  if k != "per_trajectory"} for c in classifiers}}
        row["ratios"] = {k: row["medians"][k] / real_medians[k] for k in COLUMNS}
        rows.append(row)
        ts = " ".join(f"{c} {row['two_sample'][c]['accuracy'] * 100:.1f} %" for c in classifiers)
        print(f"{name:32s} distance {row['realism_distance']:.3f}  two-sample {ts}  "
              + " ".join(f"{k} {row['ratios'][k]:.2f}x" for k in COLUMNS)
              + f"  ({time.perf_counter() - started:.0f} s)", flush=True)
    report = {"benchmark": "realism_table", "environment": environment(), "real": args.real,
              "real_medians": real_medians, "rows": rows, "command": " ".join(sys.argv)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
    header = ["data", "frames", "non-zero px (× real)", "blobs (× real)", "blob area px", "blob width cols",
              "range bands (× real)", "range EMD [m]", "in front of / behind the lidar's first wall",
              f"brightest at {LEVEL_HEADER}, below the peak [dB]", "nearest lidar return p10 / median [m]",
              "peak: abs. azimuth [deg] / beyond the lidar's wall [m] / share within 1.5 m / lobe [columns]",
              "realism distance",
              *[f"two-sample {c} (95 % CI)" for c in classifiers]]
    lines = [f"Against `{args.real}` (medians per frame: non-zero {real_medians['radar_nonzero']:.0f}, blobs "
             f"{real_medians['blobs']:.0f}, area {real_medians['blob_area_px']:.1f} px, width "
             f"{real_medians['blob_width_columns']:.0f} columns, range bands {real_medians['range_bands']:.0f}; "
             f"lit pixels in front of / behind the lidar's first wall {real_medians['front_of_lidar_share']:.2f} / "
             f"{real_medians['behind_lidar_share']:.2f}; brightest pixel at {LEVEL_HEADER} below the peak "
             f"{level_cells(real_medians['band_levels_db'])} dB; nearest lidar return p10 / median "
             f"{real_medians['lidar_nearest_m_p10']:.2f} / {real_medians['lidar_nearest_m']:.2f} m; brightest "
             f"pixel at azimuth ±{real_medians['peak_abs_azimuth_deg']:.0f}°, "
             f"{real_medians['peak_behind_lidar_m']:+.2f} m beyond the lidar's wall in its column, within 1.5 m in "
             f"{real_medians['peak_within_1_5_m_share'] * 100:.0f} % of frames, its lobe "
             f"{real_medians.get('peak_lobe_columns', float('nan')):.0f} columns wide at 6.5 dB).",
             "", "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for r in rows:
        m, q = r["medians"], r["ratios"]
        cells = [r["name"], str(r["frames"]), f"{m['radar_nonzero']:.0f} ({q['radar_nonzero']:.2f})",
                 f"{m['blobs']:.0f} ({q['blobs']:.2f})", f"{m['blob_area_px']:.1f}", f"{m['blob_width_columns']:.0f}",
                 f"{m['range_bands']:.0f} ({q['range_bands']:.2f})",
                 f"{r['distances']['radar_range_emd_m']:.2f}",
                 f"{m['front_of_lidar_share']:.2f} / {m['behind_lidar_share']:.2f}", level_cells(m["band_levels_db"]),
                 f"{m['lidar_nearest_m_p10']:.2f} / {m['lidar_nearest_m']:.2f}",
                 f"{m['peak_abs_azimuth_deg']:.0f} / {m['peak_behind_lidar_m']:+.2f} / "
                 f"{m['peak_within_1_5_m_share']:.2f} / {m.get('peak_lobe_columns', float('nan')):.0f}",
                 f"{r['realism_distance']:.3f}"]
        cells += [f"{r['two_sample'][c]['accuracy'] * 100:.1f} % ({r['two_sample'][c]['interval'][0] * 100:.0f}–"
                  f"{r['two_sample'][c]['interval'][1] * 100:.0f})" for c in classifiers]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"Command: `{report['command']}`"]
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out.with_suffix('.json')}, {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
