"""What the analysis commands record beside every result: the environment it ran in (versions,
machine, git commit), repeated wall-time measurement, and JSON writing."""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: the checkout the package runs from (the git commit is read there; None outside a checkout)
ROOT = Path(__file__).resolve().parent.parent.parent
#: packages whose versions are recorded when importable
RECORDED_PACKAGES = ("torch", "mitsuba", "drjit", "finufft")


def cpu_model() -> dict:
    """This CPU's model name and the vector features the results depend on (``/proc/cpuinfo``)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {"cpu_model": platform.processor() or None}
    lines = text.splitlines()
    name = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), None)
    flags = set(next((line.split(":", 1)[1].split() for line in lines if line.startswith("flags")), []))
    features = [f for f in ("avx2", "avx512f", "avx512_bf16", "amx_bf16") if f in flags]
    return {"cpu_model": name, "cpu_features": features}


def environment() -> dict:
    """Versions, machine (CPU model and vector features) and git commit, recorded beside every result."""
    info = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            **cpu_model(), "numpy": np.__version__, "platform": platform.platform()}
    for module in RECORDED_PACKAGES:
        try:
            info[module] = __import__(module).__version__
        except ImportError:
            pass
    try:
        info["git_commit"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                            text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        info["git_commit"] = None
    return info


def time_repeated(fn: Callable[[], object], repeats: int, warmup: int = 1) -> dict:
    """Median and spread of ``fn``'s wall time [s] over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times), "repeats": repeats}


def write_result(result: dict, path: Path) -> Path:
    """``result`` as indented JSON at ``path`` (its folder made); returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1) + "\n")
    return path
