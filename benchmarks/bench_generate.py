"""Generation throughput end to end and per stage (tracing, synthesis, lidar, DSP, writing) for
the default preset on this machine.

    .venv/bin/python benchmarks/bench_generate.py [--frames 40] [--workers 2] [--write-bin]
        [--out runs/bench/generate.json]

Without ``--write-bin`` (``radarsim generate``'s default) only the azimuth TX's chirps are
synthesised, 8 of the 12 channels; with it all 12, for the DCA1000 capture.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, peak_rss_mib, write_result  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=40, help="frames per trajectory")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rays", type=int, default=100_000)
    parser.add_argument("--write-bin", action="store_true", help="also write the DCA1000 capture (all 12 channels)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "generate.json")
    args = parser.parse_args()

    from radarsim.dataset.config import GenerateConfig
    from radarsim.dataset.generate import generate

    folder = Path(tempfile.mkdtemp(prefix="radarsim_bench_"))
    try:
        summary = generate(GenerateConfig(out=str(folder), trajectories=args.workers, frames=args.frames,
                                          rays=args.rays, workers=args.workers, write_bin=args.write_bin),
                           progress=False)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(f"{summary['frames']} frame pairs in {summary['elapsed_s']:.1f} s: {summary['frame_pairs_per_s']:.2f} "
          f"pairs/s with {args.workers} processes{', with the capture' if args.write_bin else ''}; " + ", ".join(
              f"{k} {v * 100:.0f} %" for k, v in summary["stage_share"].items()))
    write_result({"benchmark": "generate", "environment": environment(), "preset": "office_default",
                  "rays": args.rays, "write_bin": args.write_bin, "summary": summary,
                  "peak_rss_mib_driver": peak_rss_mib()}, args.out)


if __name__ == "__main__":
    main()
