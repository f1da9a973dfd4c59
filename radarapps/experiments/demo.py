"""The end-to-end demo (the README's main job): generate a small synthetic dataset on the default
office preset, pretrain a CPU-sized network on it, fine-tune on real RadarHD pairs when they are
there, and evaluate on the real test set against CFAR and the original model, with one metric.

Without real data the evaluation uses a held-out synthetic trajectory instead.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from rich.console import Console

from radarcore.cfar import DEFAULT_THRESHOLDS_DB
from radarcore.data import DEFAULT_HISTORY, RadarHDDataset
from radarcore.paths import original_predictions, real_split
from radarhd.evaluate import run_evaluation
from radarhd.predict import predict_dataset
from radarhd.train import TrainConfig, load_checkpoint, model_from_checkpoint, run_or_resume
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate

#: radar rays per synthetic frame: 100k made generation half of the 11.1 min the demo took once
#: transmission and metal details were traced (2026-12-15; 0.82 pairs/s on 2 cores); synthesis and
#: tracing scale with rays
DEMO_RAYS = 60_000
#: the demo's recipe (measured in README "The end-to-end demo"): budgets in samples, wall time only a cap
PRETRAIN_SAMPLES = 1_200
FINETUNE_SAMPLES = 4_800
DEMO_LR = 2e-3  #: one-cycle peak learning rate
VALIDATION_TRAJECTORY = "119"  #: the held-out real training trajectory (checkpoint and probability cut)


def run_demo(out: Path, frames: int = 120, pretrain_samples: int = PRETRAIN_SAMPLES,
             finetune_samples: int = FINETUNE_SAMPLES, max_minutes: float = 4.0, rays: int = DEMO_RAYS,
             workers: int = 2, real_root: Path | None = None, every: int = 10) -> dict:
    """``max_minutes`` caps each training stage; the budgets are in samples so that the result does
    not depend on the machine's load."""
    console = Console()
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    train_real = Path(real_root) / "train" if real_root else real_split("train")
    test_real = Path(real_root) / "test" if real_root else real_split("test")
    have_real = train_real is not None and train_real.exists() and test_real is not None and test_real.exists()

    console.rule("1/4 generate synthetic pairs (default office preset)")
    t = time.perf_counter()
    n_traj = 2 if have_real else 3
    synthetic = out / "synthetic"
    gen = generate(GenerateConfig(out=str(synthetic), trajectories=n_traj, frames=frames, rays=rays, workers=workers))
    timings["generate_s"] = time.perf_counter() - t
    console.print(f"{gen['frames']} new frame pairs, {gen['frame_pairs_per_s']:.2f} pairs/s")

    console.rule(f"2/4 pretrain the 'cpu' U-Net on synthetic data ({pretrain_samples:,} samples)")
    t = time.perf_counter()
    synthetic_trajs = [str(900 + k) for k in range(n_traj)]
    pretrain_dir = out / "pretrain"
    run_or_resume(TrainConfig(data=[str(synthetic)], trajectories=synthetic_trajs[:2], model="cpu", lr=DEMO_LR,
                              max_samples=pretrain_samples, max_minutes=max_minutes, epochs=1000,
                              out=str(pretrain_dir)))
    timings["pretrain_s"] = time.perf_counter() - t
    checkpoint = pretrain_dir / "last.pt"

    if have_real:
        console.rule(f"3/4 fine-tune on real pairs ({finetune_samples:,} samples from every 2nd frame of the "
                     f"training trajectories, validation on {VALIDATION_TRAJECTORY})")
        t = time.perf_counter()
        finetune_dir = out / "finetune"
        run_or_resume(TrainConfig(data=[str(train_real)], val_trajectories=[VALIDATION_TRAJECTORY], model="cpu",
                                  lr=DEMO_LR, every=2, max_samples=finetune_samples, max_minutes=max_minutes,
                                  epochs=1000, init=str(checkpoint), out=str(finetune_dir)))
        timings["finetune_s"] = time.perf_counter() - t
        checkpoint = finetune_dir / "last.pt"
        eval_data, eval_trajs = test_real, None
    else:
        console.print("no real RadarHD data found (set RADARHD_SHARED): evaluating on a held-out synthetic trajectory")
        eval_data, eval_trajs = synthetic, [synthetic_trajs[2]]

    console.rule(f"4/4 predict and evaluate (published metric, CFAR {DEFAULT_THRESHOLDS_DB[0]:g}…"
                 f"{DEFAULT_THRESHOLDS_DB[-1]:g} dB)")
    t = time.perf_counter()
    ckpt = load_checkpoint(checkpoint)
    model = model_from_checkpoint(ckpt)
    dataset = RadarHDDataset.open(eval_data, trajectories=eval_trajs)
    pred_dir = out / "pred"
    shutil.rmtree(pred_dir, ignore_errors=True)  # the demo owns it: no prediction of an earlier run stays
    predict_dataset(model, dataset, pred_dir, epoch=int(ckpt["epoch"]), every=every,
                    probability_cut=ckpt.get("probability_cut"))
    preds = [f"synthetic_then_real={pred_dir}" if have_real else f"synthetic={pred_dir}"]
    original = original_predictions()
    if have_real and original is not None and original.exists():
        preds.append(f"original={original}")
    report = run_evaluation([eval_data], preds, list(DEFAULT_THRESHOLDS_DB), every, DEFAULT_HISTORY,
                            out / "eval.json", workers, trajs=eval_trajs,
                            title="End-to-end demo: synthetic pretraining → real fine-tuning vs CFAR")
    timings["evaluate_s"] = time.perf_counter() - t
    summary = {"real_data": have_real, "generation": gen, "timings": timings, "methods": report["methods"],
               "cfar_comparison": report["cfar_comparison"]}
    (out / "demo.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    console.print(f"total {sum(timings.values()) / 60:.1f} min; outputs in {out} (eval_cdf.png, demo.json)")
    return summary
