"""CPU model family at equal wall time (``radarhd model-family``): accuracy against training
throughput on the shipped data.

First the training throughput of every candidate (batch 6, bf16 autocast + channels_last, the fast
path of ``radarhd train``), measured side by side: rounds that alternate the candidates in one
process, median per candidate, so that a shared machine's swings (2x here within one day,
2026-12-15) hit all alike. Then each candidate trains, in its own process, for the number of samples
it runs in the wall time the reference candidate (the first) needs for ``samples``: budget =
samples × its rate / the reference's rate, so the one-cycle schedule completes and a slow spell of
the machine does not cut one candidate short. Validation and probability cut on trajectory 119;
every ``every``-th real test frame scored raw and with the cut, with the common metric stack.
Resumable: finished runs and predictions are reused.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import torch

from radarapps.analysis.run_record import environment, time_repeated
from radarcore.data import Predictions, RadarHDDataset
from radarcore.paths import DEFAULT_REAL_TEST, DEFAULT_REAL_TRAIN
from radarhd.evaluate import EvalPlan, evaluate, select_frames
from radarhd.losses import radarhd_loss
from radarhd.models import build_model, conv_macs_per_frame, count_parameters, model_config
from radarhd.predict import predict_dataset, write_cut_predictions
from radarhd.report import summarise_rows
from radarhd.train import TrainConfig, load_checkpoint, model_from_checkpoint, run_or_resume

#: the ``UNetConfig`` fields a candidate may override
OVERRIDES = ("width", "head_width", "head_convs", "history")
#: the training batch of the throughput measurement, and the multiple every budget is rounded down to
BATCH = 6
#: the validation trajectory (and the probability cut's)
VAL_TRAJECTORIES = ("119",)


def parse_candidate(spec: str) -> tuple[str, dict[str, int]]:
    """``preset[:field=value+...]`` → (preset, overrides), e.g. ``cpu:head_width=8``."""
    preset, _, rest = spec.partition(":")
    overrides = {}
    for item in filter(None, rest.split("+")):
        name, sep, value = item.partition("=")
        if not sep or name not in OVERRIDES or not value.lstrip("-").isdigit():
            raise ValueError(f"candidate {spec!r}: expected preset[:field=value+...] with whole-number fields "
                             f"{', '.join(OVERRIDES)}")
        overrides[name] = int(value)
    return preset, overrides


def candidate_name(spec: str) -> str:
    """The run folder's name of a candidate: ``cpu:head_width=8`` → ``cpu_head_width8``."""
    return spec.replace(":", "_").replace("=", "").replace("+", "_")


def throughput(preset: str, overrides: dict, batch: int, repeats: int) -> float:
    """Training samples/s of one fast-path step (median of ``repeats``)."""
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


def measure_side_by_side(specs: Sequence[str], rounds: int = 3, repeats: int = 3,
                         progress: Callable[[str], None] | None = None) -> dict[str, float]:
    """Training samples/s of each candidate: median over ``rounds`` that alternate the candidates."""
    rates: dict[str, list[float]] = {spec: [] for spec in specs}
    for _ in range(rounds):
        for spec in specs:
            preset, overrides = parse_candidate(spec)
            rates[spec].append(throughput(preset, overrides, BATCH, repeats))
            if progress:
                progress(f"  {spec}: {rates[spec][-1]:.1f} samples/s")
    return {spec: statistics.median(values) for spec, values in rates.items()}


def train_candidate(spec: str, budget: int, lr: float, every: int, out_root: Path,
                    real_train: str = DEFAULT_REAL_TRAIN, real_test: str = DEFAULT_REAL_TEST) -> dict:
    """The run of one candidate on ``budget`` samples and its test predictions (raw and cut)."""
    preset, overrides = parse_candidate(spec)
    out = Path(out_root) / candidate_name(spec)
    config = TrainConfig(data=[str(real_train)], val_trajectories=list(VAL_TRAJECTORIES), model=preset, **overrides,
                         lr=lr, max_samples=budget, epochs=10_000, out=str(out))
    summary = run_or_resume(config)
    payload = load_checkpoint(out / "best.pt")
    model = model_from_checkpoint(payload)
    test = RadarHDDataset.open(real_test)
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


def _train_in_own_process(*args) -> dict:
    """``train_candidate`` in a fresh process (spawned: it inherits no other candidate's state)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(train_candidate, *args).result()


def model_family(candidates: Sequence[str], out: Path, *, samples: int = 3600, lr: float = 2e-3, every: int = 10,
                 real_train: str = DEFAULT_REAL_TRAIN, real_test: str = DEFAULT_REAL_TEST, workers: int = 2,
                 progress: Callable[[str], None] | None = None) -> dict:
    """The experiment of the module doc in ``out`` (``OUT/throughput.json``, one run folder per
    candidate); returns the result: rates, each candidate's run and its raw and cut Chamfer / MHD
    medians [m], and the Markdown table (``markdown``)."""
    specs = list(candidates)
    if not specs:
        raise ValueError("--candidates: give at least one candidate")
    for spec in specs:
        parse_candidate(spec)
    out = Path(out)
    rates_path = out / "throughput.json"
    if rates_path.exists() and set(json.loads(rates_path.read_text())) == set(specs):
        rates = json.loads(rates_path.read_text())
    else:
        if progress:
            progress("training throughput, side by side:")
        rates = measure_side_by_side(specs, progress=progress)
        out.mkdir(parents=True, exist_ok=True)
        rates_path.write_text(json.dumps(rates) + "\n")
    entries, predictions = [], {}
    for spec in specs:
        budget = int(samples * rates[spec] / rates[specs[0]]) // BATCH * BATCH
        if progress:
            progress(f"{spec}: {rates[spec]:.1f} samples/s → {budget} samples")
        entry = _train_in_own_process(spec, budget, lr, every, out, str(real_train), str(real_test))
        entry["step_samples_per_s"] = rates[spec]
        entries.append(entry)
        folder = out / entry["name"]
        predictions[entry["name"]] = Predictions.open(folder / "pred_test")
        predictions[entry["name"] + " cut"] = Predictions.open(folder / "pred_test_cut")
    test = RadarHDDataset.open(real_test)
    frames = select_frames(test, every=every)
    rows = evaluate(EvalPlan(test, frames, predictions, []), workers=workers)
    scores = summarise_rows(rows)
    for e in entries:
        for suffix, key in (("", "raw"), (" cut", "cut")):
            s = scores[e["name"] + suffix]
            e[f"{key}_chamfer_median_m"], e[f"{key}_mhd_median_m"] = s.chamfer_median_m, s.mhd_median_m
    minutes = samples / rates[specs[0]] / 60
    lines = [f"| candidate | GFLOP/frame | step samples/s | samples in {minutes:.1f} min | raw Chamfer / MHD [m] | "
             "cut | Chamfer / MHD with cut [m] |", "|---|---:|---:|---:|---|---:|---|"]
    for e in entries:
        lines.append(f"| {e['candidate']} | {e['gflop_per_frame']:.2f} | {e['step_samples_per_s']:.1f} | "
                     f"{e['samples_seen']} | {e['raw_chamfer_median_m']:.3f} / {e['raw_mhd_median_m']:.3f} | "
                     f"{e['probability_cut']:.3g} | {e['cut_chamfer_median_m']:.3f} / {e['cut_mhd_median_m']:.3f} |")
    return {"benchmark": "model_family", "environment": environment(), "reference_samples": samples,
            "equal_wall_time_min": minutes, "rates_side_by_side": rates,
            "lr": lr, "test_frames": len(frames), "every": every, "results": entries,
            "markdown": lines}
