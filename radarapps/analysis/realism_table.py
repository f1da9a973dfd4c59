"""The realism table (``radarsim realism-table``): named synthetic datasets against the real
training set, beside the real test set against the same training set (the real-vs-real floor),
with the statistics, the realism distance and the two-sample tests of ``radarsim inspect``
computed once and the same way for all.

One row per dataset, the reference last. Ratios are synthetic median / real-training median;
the realism targets are pixels 0.8–1.25×, blobs and range bands ±20 %.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from radarapps.analysis.realism import CLASSIFIERS, realism_distance, two_sample_test
from radarapps.analysis.run_record import environment
from radarapps.analysis.statistics import (
    LEVEL_BAND_EDGES_M,
    PLACEMENT_KEYS,
    compare_statistics,
    frame_statistics,
    summarise_statistics,
)
from radarcore.data import RadarHDDataset

COLUMNS = ("radar_nonzero", "blobs", "blob_area_px", "blob_width_columns", "range_bands")
#: the name of the last row: the real test set against the real training set
REFERENCE_NAME = "real test (reference)"


def medians(stats: dict) -> dict[str, float]:
    """The table's per-frame medians of ``frame_statistics`` (NaN where no frame has a lit pixel or a wall)."""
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


def parse_named(specs: Sequence[str]) -> list[tuple[str, str]]:
    """``["NAME=PATH", …]`` → ``[(name, path), …]`` (the name is everything before the first ``=``)."""
    named = []
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--dataset {spec!r}: expected NAME=PATH, e.g. \"defaults=data/sim\"")
        named.append((name, path))
    return named


def realism_table(datasets: Sequence[tuple[str, str]], real: str, reference: str, *, real_every: int = 2,
                  classifiers: Sequence[str] = ("features",), command: str = "",
                  progress: Callable[[str], None] | None = None) -> dict:
    """The report of the realism table: the real training set's medians, then one row per
    ``(name, path)`` of ``datasets`` and the ``reference`` (real test set) last, each with its
    medians, their ratios to the real ones, the distances of ``compare_statistics``, the realism
    distance and a two-sample test per classifier of ``classifiers`` (none: statistics only).
    Real frames: every ``real_every``-th (the reference's too); synthetic: every frame."""
    unknown = [c for c in classifiers if c not in CLASSIFIERS]
    if unknown:
        raise ValueError(f"classifier {unknown[0]!r}: choose from {', '.join(CLASSIFIERS)}")
    real_dataset = RadarHDDataset.open(real)
    real_stats = frame_statistics(real_dataset, real_every)
    real_medians = medians(real_stats)
    rows = []
    for name, path in [*datasets, (REFERENCE_NAME, reference)]:
        started = time.perf_counter()
        dataset = RadarHDDataset.open(path)
        is_reference = name.endswith("(reference)")
        stats = frame_statistics(dataset, real_every if is_reference else 1)
        distances = compare_statistics(stats, real_stats)
        row = {"name": name, "path": path, "frames": stats["frames"], "trajectories": len(dataset.trajectories),
               "medians": medians(stats), "realism_distance": realism_distance(distances), "distances": distances,
               "two_sample": {c: {k: v for k, v in two_sample_test(real_dataset, dataset, classifier=c).items()
                                  if k != "per_trajectory"} for c in classifiers}}
        row["ratios"] = {k: row["medians"][k] / real_medians[k] if real_medians[k] else float("nan")
                         for k in COLUMNS}
        rows.append(row)
        if progress:
            ts = " ".join(f"{c} {row['two_sample'][c]['accuracy'] * 100:.1f} %" for c in classifiers)
            progress(f"{name:32s} distance {row['realism_distance']:.3f}  two-sample {ts}  "
                     + " ".join(f"{k} {row['ratios'][k]:.2f}x" for k in COLUMNS)
                     + f"  ({time.perf_counter() - started:.0f} s)")
    return {"benchmark": "realism_table", "environment": environment(), "real": real,
            "real_medians": real_medians, "rows": rows, "command": command}


def realism_table_markdown(report: dict) -> str:
    """The Markdown of a ``realism_table`` report: a line on the real medians, the table, the command."""
    real_medians, rows = report["real_medians"], report["rows"]
    classifiers = list(rows[0]["two_sample"]) if rows else []
    header = ["data", "frames", "non-zero px (× real)", "blobs (× real)", "blob area px", "blob width cols",
              "range bands (× real)", "range EMD [m]", "in front of / behind the lidar's first wall",
              f"brightest at {LEVEL_HEADER}, below the peak [dB]", "nearest lidar return p10 / median [m]",
              "peak: abs. azimuth [deg] / beyond the lidar's wall [m] / share within 1.5 m / lobe [columns]",
              "realism distance",
              *[f"two-sample {c} (95 % CI)" for c in classifiers]]
    lines = [f"Against `{report['real']}` (medians per frame: non-zero {real_medians['radar_nonzero']:.0f}, blobs "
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
    return "\n".join(lines) + "\n"


def table_paths(out: Path) -> tuple[Path, Path]:
    """The JSON and Markdown files of ``--out OUT``: ``OUT.json`` and ``OUT.md``."""
    out = Path(out)
    return out.with_suffix(".json"), out.with_suffix(".md")


def write_realism_table(report: dict, out: Path) -> tuple[Path, Path]:
    """``OUT.json`` (the report) and ``OUT.md`` (``realism_table_markdown``); returns both paths."""
    json_path, md_path = table_paths(out)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(report, indent=1) + "\n")
    md_path.write_text(realism_table_markdown(report))
    return json_path, md_path
