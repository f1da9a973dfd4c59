"""CPU model family at equal wall time: accuracy against training throughput on the shipped data.

First the training throughput of every candidate (batch 6, bf16 autocast + channels_last, the fast
path of ``radarhd train``), measured side by side: rounds that alternate the candidates in one
process, median per candidate, so that a shared machine's swings (2x here within one day,
2026-12-15) hit all alike. Then each candidate trains, in its own process, for the number of samples it
runs in the wall time the reference candidate (the first) needs for ``--samples``: budget =
samples × its rate / the reference's rate, so the one-cycle schedule completes and a slow spell
of the machine does not cut one candidate short. Validation and probability cut on trajectory
119; every ``--every``-th real test frame scored raw and with the cut, with the common metric
stack. Resumable: finished runs and predictions are reused.

    .venv/bin/python benchmarks/model_family.py [--samples 3600] [--candidates cpu,cpu_shuffle,cpu_lite]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, time_repeated, write_result  # noqa: E402

OVERRIDES = ("width", "head_width", "head_convs", "history")


def parse_candidate(spec: str) -> tuple[str, dict[str, int]]:
    """``preset[:field=value,...]`` → (preset, overrides), e.g. ``cpu:head_width=8``."""
    preset, _, rest = spec.partition(":")
    overrides = {}
    for item in filter(None, rest.split("+")):
        name, sep, value = item.partition("=")
        if not sep or name not in OVERRIDES:
            raise SystemExit(f"candidate {spec!r}: expected preset[:field=value+...] with fields {OVERRIDES}")
        overrides[name] = int(value)
    return preset, overrides


def throughput(preset: str, overrides: dict, batch: int, repeats: int) -> float:
    """Training samples/s of one fast-path step (median of ``repeats``)."""
    import torch

    from radarhd.losses import radarhd_loss
    from radarhd.models import build_model, model_config

    torch.manual_seed(0)
    model = build_model(model_config(preset, **overrides)).to(memory_format=torch.channels_last)
    xb = torch.rand(batch, model.config.in_channels, 256, 64).contiguous(memory_format=torch.channels_last)
    yb = (torch.rand(batch, 1, 256, 512) > 0.99).float()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            logits = model(xb)
        loss = radarhd_loss(logits, yb)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return batch / time_repeated(step, repeats, warmup=2)["median_s"]


def measure_side_by_side(specs: list[str], rounds: int = 3, repeats: int = 3) -> dict[str, float]:
    """Training samples/s of each candidate: median over ``rounds`` that alternate the candidates."""
    import statistics

    rates: dict[str, list[float]] = {spec: [] for spec in specs}
    for _ in range(rounds):
        for spec in specs:
            preset, overrides = parse_candidate(spec)
            rates[spec].append(throughput(preset, overrides, 6, repeats))
            print(f"  {spec}: {rates[spec][-1]:.1f} samples/s", flush=True)
    return {spec: statistics.median(values) for spec, values in rates.items()}


def train_candidate(spec: str, budget: int, lr: float, every: int, out_root: Path) -> dict:
    """The run of one candidate on ``budget`` samples and its test predictions (raw and cut)."""
    import torch

    from radarcore.data import RadarHDDataset
    from radarcore.paths import DEFAULT_REAL_TEST, DEFAULT_REAL_TRAIN
    from radarhd.evaluate import select_frames
    from radarhd.models import build_model, conv_macs_per_frame, count_parameters, model_config
    from radarhd.predict import predict_dataset, write_cut_predictions
    from radarhd.train import TrainConfig, load_checkpoint, model_from_checkpoint, run_or_resume

    preset, overrides = parse_candidate(spec)
    out = out_root / candidate_name(spec)
    config = TrainConfig(data=[DEFAULT_REAL_TRAIN], val_trajectories=["119"], model=preset, **overrides,
                         lr=lr, max_samples=budget, epochs=10_000, out=str(out))
    summary = run_or_resume(config)
    payload = load_checkpoint(out / "best.pt")
    model = model_from_checkpoint(payload)
    test = RadarHDDataset.open(DEFAULT_REAL_TEST)
    frames = select_frames(test, every=every)
    with torch.inference_mode():
        predict_dataset(model, test, out / "pred_test", epoch=0, frames=frames, batch_size=8)
    cut = payload.get("probability_cut")
    write_cut_predictions(out / "pred_test", out / "pred_test_cut", frames, cut, {"checkpoint": str(out / "best.pt")})
    net = build_model(model_config(preset, **overrides))
    return {"candidate": spec, "name": candidate_name(spec), "config": net.config.to_dict(),
            "parameters": count_parameters(net), "gflop_per_frame": 2 * conv_macs_per_frame(net) / 1e9,
            "budget_samples": budget, "samples_seen": summary["samples_seen"],
            "train_minutes": summary["elapsed_min"], "train_samples_per_s": summary["samples_per_s"],
            "stop_reason": summary["stop_reason"], "probability_cut": cut}


def candidate_name(spec: str) -> str:
    return spec.replace(":", "_").replace("=", "").replace("+", "_")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--candidates", default="cpu,cpu_shuffle,cpu_lite",
                        help="comma-separated preset[:field=value+...] (fields: width, head_width, head_convs, "
                             "history)")
    parser.add_argument("--samples", type=int, default=3600, help="training samples of the reference candidate "
                                                                  "(the first); the others get the same wall time")
    parser.add_argument("--budget", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--lr", type=float, default=2e-3, help="one-cycle peak learning rate")
    parser.add_argument("--every", type=int, default=10, help="score every n-th real test frame")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "model_family")
    parser.add_argument("--json", type=Path, default=ROOT / "runs" / "bench" / "model_family.json")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:  # one candidate in its own process, so that none inherits another's state
        print("RESULT " + json.dumps(train_candidate(args.worker, args.budget, args.lr, args.every, args.out)))
        return

    import subprocess

    from radarcore.data import Predictions, RadarHDDataset
    from radarcore.paths import DEFAULT_REAL_TEST
    from radarhd.evaluate import EvalPlan, evaluate, select_frames
    from radarhd.report import summarise_rows

    specs = args.candidates.split(",")
    rates_path = args.out / "throughput.json"
    if rates_path.exists() and set(json.loads(rates_path.read_text())) == set(specs):
        rates = json.loads(rates_path.read_text())
    else:
        print("training throughput, side by side:", flush=True)
        rates = measure_side_by_side(specs)
        args.out.mkdir(parents=True, exist_ok=True)
        rates_path.write_text(json.dumps(rates) + "\n")
    entries, predictions = [], {}
    for spec in specs:
        budget = int(args.samples * rates[spec] / rates[specs[0]]) // 6 * 6
        print(f"{spec}: {rates[spec]:.1f} samples/s → {budget} samples", flush=True)
        proc = subprocess.run([sys.executable, __file__, "--worker", spec, "--budget", str(budget),
                               "--lr", str(args.lr), "--every", str(args.every), "--out", str(args.out)],
                              stdout=subprocess.PIPE, text=True, check=True)
        entry = json.loads(next(line for line in proc.stdout.splitlines()[::-1] if line.startswith("RESULT "))[7:])
        entry["step_samples_per_s"] = rates[spec]
        entries.append(entry)
        out = args.out / entry["name"]
        predictions[entry["name"]] = Predictions.open(out / "pred_test")
        predictions[entry["name"] + " cut"] = Predictions.open(out / "pred_test_cut")
    test = RadarHDDataset.open(DEFAULT_REAL_TEST)
    frames = select_frames(test, every=args.every)
    rows = evaluate(EvalPlan(test, frames, predictions, []), workers=2)
    scores = summarise_rows(rows)
    for e in entries:
        for suffix, key in (("", "raw"), (" cut", "cut")):
            s = scores[e["name"] + suffix]
            e[f"{key}_chamfer_median_m"], e[f"{key}_mhd_median_m"] = s.chamfer_median_m, s.mhd_median_m
    minutes = args.samples / rates[specs[0]] / 60
    lines = [f"| candidate | GFLOP/frame | step samples/s | samples in {minutes:.1f} min | raw Chamfer / MHD [m] | "
             "cut | Chamfer / MHD with cut [m] |", "|---|---:|---:|---:|---|---:|---|"]
    for e in entries:
        lines.append(f"| {e['candidate']} | {e['gflop_per_frame']:.2f} | {e['step_samples_per_s']:.1f} | "
                     f"{e['samples_seen']} | {e['raw_chamfer_median_m']:.3f} / {e['raw_mhd_median_m']:.3f} | "
                     f"{e['probability_cut']:.3g} | {e['cut_chamfer_median_m']:.3f} / {e['cut_mhd_median_m']:.3f} |")
    print("\n".join(lines))
    write_result({"benchmark": "model_family", "environment": environment(), "reference_samples": args.samples,
                  "equal_wall_time_min": minutes, "rates_side_by_side": rates,
                  "lr": args.lr, "test_frames": len(frames), "every": args.every, "results": entries,
                  "markdown": lines}, args.json)


if __name__ == "__main__":
    main()
