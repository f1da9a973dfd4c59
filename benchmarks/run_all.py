"""Every benchmark in one command, one JSON: U-Net speed and memory (original vs the CPU variant),
I/Q synthesis against the brute-force sum, the tracer beside raw ``ray_intersect``, and
generation throughput per stage. Each benchmark runs in its own process, one after another, so
none competes with another for the cores.

    .venv/bin/python benchmarks/run_all.py [--quick] [--out runs/bench/all.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, write_result  # noqa: E402

HERE = Path(__file__).resolve().parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and sizes (a smoke run)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "all.json")
    args = parser.parse_args()
    folder = args.out.parent
    quick = args.quick
    plan = {
        "unet": ["bench_unet.py"] + (["--infer-repeats", "2", "--train-repeats", "1"] if quick else []),
        "fmcw": ["bench_fmcw.py"] + (["--paths", "1000,10000"] if quick else []),
        "tracer": ["bench_tracer.py"] + (["--repeats", "2"] if quick else []),
        "generate": ["bench_generate.py"] + (["--frames", "10"] if quick else []),
    }
    results = {}
    for name, command in plan.items():
        out = folder / f"{name}.json"
        print(f"== {name}", flush=True)
        started = time.perf_counter()
        subprocess.run([sys.executable, str(HERE / command[0]), *command[1:], "--out", str(out)], check=True)
        results[name] = {"wall_s": time.perf_counter() - started, **json.loads(out.read_text())}
    write_result({"benchmark": "all", "environment": environment(), "quick": quick, "results": results}, args.out)


if __name__ == "__main__":
    main()
