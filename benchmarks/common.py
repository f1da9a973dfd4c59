"""Helpers shared by the benchmarks: the environment record and repeated timing (the analysis
commands' own, ``radarapps.analysis.run_record``), peak memory, JSON output."""

from __future__ import annotations

import json
import resource
from pathlib import Path

from radarapps.analysis.run_record import environment, time_repeated  # noqa: F401 - the benchmarks' API

ROOT = Path(__file__).resolve().parent.parent


def peak_rss_mib() -> float:
    """Peak resident set size of this process [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def write_result(result: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {path}")
