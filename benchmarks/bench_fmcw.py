"""I/Q synthesis speed: finufft (single precision, the default, and double) against the brute-force
sum over paths, side by side in one run, for 1k, 10k and 100k paths, first loop (3 chirps × 4 RX)
and the full 192-chirp frame.

    .venv/bin/python benchmarks/bench_fmcw.py [--out runs/bench/fmcw.json]

The brute-force full frame at 10k and 100k paths would take minutes; it is estimated from the
first-loop brute-force time × (chirps per frame / chirps per loop) and marked ``estimated``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, peak_rss_mib, time_repeated, write_result  # noqa: E402


def random_paths(n: int, seed: int = 0):
    from radarsim.propagation.paths import point_target_paths
    from radarsim.radar.config import RadarConfig

    rng = np.random.default_rng(seed)
    positions = rng.uniform([0.5, -8, -1.5], [12, 8, 1.5], (n, 3))
    paths = point_target_paths(positions, rng.uniform(0.01, 1, n), RadarConfig().wavelength_m,
                               rng.normal(0, 0.7, (n, 3)))
    paths.amplitude *= np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--paths", default="1000,10000,100000")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "fmcw.json")
    args = parser.parse_args()

    from radarsim.radar.synthesis import ReceiverOptions, Synthesizer

    synth = Synthesizer(options=ReceiverOptions(thermal_noise=False, quantize=False, leakage_db=None))
    double = Synthesizer(options=ReceiverOptions(thermal_noise=False, quantize=False, leakage_db=None,
                                                 nufft_precision="double"))
    loop_chirps = len(synth.config.tx_order)
    frame_chirps = synth.config.chirps_per_frame
    rows = []
    for n in (int(v) for v in args.paths.split(",")):
        paths = random_paths(n)
        row = {"paths": n}
        for chirps, label in (("first_loop", "first_loop"), ("all", "full_frame")):
            repeats = 3 if (label == "first_loop" or n <= 10_000) else 1
            row[f"nufft_{label}_s"] = time_repeated(lambda c=chirps, p=paths: synth.signal(p, c), repeats)["median_s"]
        row["direct_first_loop_s"] = time_repeated(lambda p=paths: synth.signal(p, "first_loop", method="direct"),
                                                   1, warmup=0)["median_s"]
        if n <= 1000:
            row["direct_full_frame_s"] = time_repeated(lambda p=paths: synth.signal(p, "all", method="direct"), 1,
                                                       warmup=0)["median_s"]
            row["direct_full_frame_estimated"] = False
        else:
            row["direct_full_frame_s"] = row["direct_first_loop_s"] * frame_chirps / loop_chirps
            row["direct_full_frame_estimated"] = True
        slow = synth.signal(paths, "first_loop", method="direct")
        row["max_relative_error"] = float(np.abs(synth.signal(paths, "first_loop") - slow).max() / np.abs(slow).max())
        row["nufft_double_first_loop_s"] = time_repeated(lambda p=paths: double.signal(p, "first_loop"), 3)["median_s"]
        row["max_relative_error_double"] = float(np.abs(double.signal(paths, "first_loop") - slow).max()
                                                 / np.abs(slow).max())
        row["speedup_first_loop"] = row["direct_first_loop_s"] / row["nufft_first_loop_s"]
        row["speedup_full_frame"] = row["direct_full_frame_s"] / row["nufft_full_frame_s"]
        rows.append(row)
        print(f"{n:>7d} paths  first loop {row['nufft_first_loop_s'] * 1e3:8.1f} ms (brute force "
              f"{row['direct_first_loop_s']:.2f} s, ×{row['speedup_first_loop']:.0f})  full frame "
              f"{row['nufft_full_frame_s']:.2f} s (brute force {row['direct_full_frame_s']:.1f} s"
              f"{' est.' if row['direct_full_frame_estimated'] else ''}, ×{row['speedup_full_frame']:.0f})  "
              f"error {row['max_relative_error']:.1e} (single precision; double: first loop "
              f"{row['nufft_double_first_loop_s'] * 1e3:.1f} ms, error {row['max_relative_error_double']:.1e})",
              flush=True)
    write_result({"benchmark": "fmcw_synthesis", "environment": environment(), "threads": synth.options.threads,
                  "peak_rss_mib": peak_rss_mib(), "results": rows}, args.out)


if __name__ == "__main__":
    main()
