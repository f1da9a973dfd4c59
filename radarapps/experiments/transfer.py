"""Realism judged by transfer (``radarhd transfer``): synthetic-only networks, one arm per
synthetic dataset (a simulator change), several training seeds each, scored with the published
metric on real walks; each arm is compared with a base arm by per-frame paired differences, seeds
averaged per frame, with a bootstrap interval over walks (``radarapps.experiments.sim2real.paired_gain``).

The selection rule: a realism change is kept when the arm trained on it beats the base arm on the
real *training* walks (the validation data), the interval excluding 0 on at least one metric and
neither metric resolved worse. The real test walks are scored once, at the end, by the same table.

Input is one ``radarhd eval --json`` run's per-frame CSV, every network a ``--pred NAME=folder`` whose
name is ``<arm>@<seed>``: one evaluation scores every arm on the same frames.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from radarapps.experiments.per_frame import frame_table
from radarapps.experiments.sim2real import paired_gain
from radarcore.metrics import FrameScore
from radarhd.report import read_rows_csv

#: separates an arm's name from its training seed in a method name (``base@1``)
SEED_SEPARATOR = "@"


def read_rows(path: str | Path) -> list[FrameScore]:
    """The per-frame rows of a ``radarhd eval`` CSV (``<json stem>_frames.csv``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no per-frame CSV; run `radarhd eval ... --json X.json` (it writes "
                                "X_frames.csv beside it)")
    return read_rows_csv(path)


def arms_of(rows: list[FrameScore]) -> dict[str, list[str]]:
    """Arm → its methods (seeds), from method names ``<arm>@<seed>``; a method without a seed is an
    arm of its own (CFAR, the original model)."""
    arms: dict[str, list[str]] = {}
    for method in sorted({r.method for r in rows}):
        arms.setdefault(method.split(SEED_SEPARATOR)[0], []).append(method)
    return arms


def _medians(rows: list[FrameScore], methods: list[str]) -> tuple[float, float, int]:
    """Chamfer and MHD medians [m] of ``methods`` averaged per frame, on the frames all of them scored."""
    keys, values = frame_table(rows, set(methods))
    chamfer = [statistics.fmean(values[m][i, 0] for m in methods) for i in range(len(keys))]
    mhd = [statistics.fmean(values[m][i, 1] for m in methods) for i in range(len(keys))]
    return statistics.median(chamfer), statistics.median(mhd), len(keys)


def compare(rows: list[FrameScore], base: str, resamples: int = 2000, seed: int = 0) -> dict:
    """Every arm's per-seed medians, its seed average per frame, and its paired gain over ``base``
    (positive = better than base) with the 95 % bootstrap interval over walks."""
    arms = arms_of(rows)
    if base not in arms:
        raise ValueError(f"base arm {base!r} not among the evaluated methods: {', '.join(sorted(arms))}")
    report = {"base": base, "walks": len({r.traj for r in rows}), "arms": {}}
    for arm, methods in arms.items():
        chamfer, mhd, frames = _medians(rows, methods)
        entry = {"seeds": methods, "frames": frames, "chamfer_median_m": chamfer, "mhd_median_m": mhd,
                 "per_seed": {m: dict(zip(("chamfer_median_m", "mhd_median_m"), _medians(rows, [m])[:2], strict=True))
                              for m in methods}}
        if arm != base:
            entry["gain_over_base"] = paired_gain(rows, arms[base], methods, resamples, seed)
        report["arms"][arm] = entry
    return report


def verdict(gain: dict) -> str:
    """The selection rule on one paired gain: kept, dropped or level."""
    better = [gain[f"{m}_resolved"] and gain[f"{m}_paired_gain_m"] > 0 for m in ("chamfer", "mhd")]
    worse = [gain[f"{m}_resolved"] and gain[f"{m}_paired_gain_m"] < 0 for m in ("chamfer", "mhd")]
    if any(worse):
        return "dropped (resolved worse)"
    return "kept" if any(better) else "level (not resolved)"


def markdown(report: dict) -> str:
    """The comparison as a Markdown table: one row per arm."""
    lines = [f"| arm | seeds: Chamfer / MHD medians [m] | seeds averaged per frame [m] | gain over {report['base']}: "
             "Chamfer, MHD [m] (95 % interval over walks) | rule |", "| --- | --- | --- | --- | --- |"]
    for arm, e in report["arms"].items():
        seeds = ", ".join(f"{v['chamfer_median_m']:.3f} / {v['mhd_median_m']:.3f}" for v in e["per_seed"].values())
        gain, rule = "", ""
        if "gain_over_base" in e:
            g = e["gain_over_base"]
            gain = ", ".join(f"{g[f'{m}_paired_gain_m']:+.3f} ({g[f'{m}_paired_gain_ci_m'][0]:+.3f} … "
                             f"{g[f'{m}_paired_gain_ci_m'][1]:+.3f})" for m in ("chamfer", "mhd"))
            rule = verdict(g)
        lines.append(f"| {arm} | {seeds} | {e['chamfer_median_m']:.3f} / {e['mhd_median_m']:.3f} | {gain} | {rule} |")
    return "\n".join(lines) + "\n"
