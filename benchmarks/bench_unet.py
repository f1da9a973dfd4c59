"""Original UNet1 against the recommended CPU variant, side by side in one run: inference
frames/s, training samples/s (batch 6, Adam, the RadarHD loss) and peak memory.

Each model runs in its own subprocess so that its peak memory is its own.

    .venv/bin/python benchmarks/bench_unet.py [--models unet1,cpu] [--out runs/bench/unet.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, peak_rss_mib, time_repeated, write_result  # noqa: E402


def measure(preset: str, batch: int, infer_repeats: int, train_repeats: int, fast: bool = False) -> dict:
    """One model; ``fast``: bf16 autocast + channels_last (the CPU fast path of radarhd train), else fp32 NCHW."""
    import contextlib

    import torch

    from radarhd.losses import radarhd_loss
    from radarhd.models import PRESETS, build_model, conv_macs_per_frame, count_parameters

    torch.manual_seed(0)
    baseline = peak_rss_mib()
    model = build_model(PRESETS[preset])
    x1 = torch.rand(1, model.config.in_channels, 256, 64)
    xb = torch.rand(batch, model.config.in_channels, 256, 64)
    yb = (torch.rand(batch, 1, 256, 512) > 0.95).float()
    if fast:
        model = model.to(memory_format=torch.channels_last)
        x1, xb = (t.contiguous(memory_format=torch.channels_last) for t in (x1, xb))

    def autocast():
        return torch.autocast("cpu", dtype=torch.bfloat16) if fast else contextlib.nullcontext()

    model.eval()

    def infer():
        with torch.no_grad(), autocast():
            model(x1)

    inference = time_repeated(infer, infer_repeats)
    after_inference = peak_rss_mib()
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4, weight_decay=5e-4)

    def step():
        with autocast():
            logits = model(xb)
        loss = radarhd_loss(logits, yb)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    training = time_repeated(step, train_repeats)
    return {
        "preset": preset, "mode": "bf16 channels_last" if fast else "fp32 NCHW", "config": model.config.to_dict(),
        "parameters": count_parameters(model),
        "gflop_per_frame": 2 * conv_macs_per_frame(model) / 1e9, "threads": torch.get_num_threads(),
        "inference": {**inference, "frames_per_s": 1 / inference["median_s"]},
        "training": {**training, "batch": batch, "samples_per_s": batch / training["median_s"]},
        "peak_rss_mib": {"baseline": baseline, "inference": after_inference, "training": peak_rss_mib()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="unet1,cpu", help="comma-separated presets (first = reference)")
    parser.add_argument("--batch", type=int, default=6, help="training batch (RadarHD: 6)")
    parser.add_argument("--infer-repeats", type=int, default=5)
    parser.add_argument("--train-repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "unet.json")
    parser.add_argument("--modes", default="fp32,fast", help="fp32 (NCHW) and/or fast (bf16 autocast + "
                                                             "channels_last, CPUs with AVX-512-BF16 / AMX)")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--fast", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(measure(args.worker, args.batch, args.infer_repeats, args.train_repeats, args.fast)))
        return
    results = []
    for preset in args.models.split(","):
        for mode in args.modes.split(","):
            print(f"measuring {preset} {mode} ...", flush=True)
            proc = subprocess.run([sys.executable, __file__, "--worker", preset, "--batch", str(args.batch),
                                   "--infer-repeats", str(args.infer_repeats), "--train-repeats",
                                   str(args.train_repeats)] + (["--fast"] if mode == "fast" else []),
                                  capture_output=True, text=True, check=True)
            results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    reference = results[0]
    for r in results:
        r["speedup_vs_reference"] = {
            "inference": r["inference"]["frames_per_s"] / reference["inference"]["frames_per_s"],
            "training": r["training"]["samples_per_s"] / reference["training"]["samples_per_s"],
            "gflop": reference["gflop_per_frame"] / r["gflop_per_frame"],
        }
        print(f"{r['preset']:11s} {r['mode']:18s} {r['parameters']:>10,d} params {r['gflop_per_frame']:6.2f} GFLOP  "
              f"inference {r['inference']['frames_per_s']:6.2f} frames/s  training "
              f"{r['training']['samples_per_s']:6.3f} samples/s  peak RSS {r['peak_rss_mib']['training']:7.0f} MiB  "
              f"(×{r['speedup_vs_reference']['inference']:.1f} / ×{r['speedup_vs_reference']['training']:.1f})")
    write_result({"benchmark": "unet", "environment": environment(), "results": results}, args.out)


if __name__ == "__main__":
    main()
