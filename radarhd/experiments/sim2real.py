"""``radarhd sim2real``: what synthetic data buys, measured on real test data.

Arms, all the same model variant and the same budget in training samples (so the same compute):

- ``real <p>``: real training trajectories only, at real fraction p;
- ``synthetic <name>``: a synthetic dataset only, no real frame at all (zero-shot);
- ``sim2real <name> <p>``: pretrain on the synthetic dataset for ``pretrain_share`` of the budget,
  fine-tune on the real fraction p for the rest (one pretraining per synthetic dataset, shared by
  its fractions; its samples are counted in every fine-tuned arm's budget).

A real fraction p takes whole training trajectories, in name order, whose frame count is closest
to p of the pool (at least one); one held-out training trajectory validates every arm that sees
real data (its ``best.pt`` is evaluated; synthetic-only arms use ``last.pt``). Every arm is
evaluated on every ``every``-th real test frame with the common metric stack, beside the original
model's predictions and CFAR, into ``OUT/sim2real.json``, ``OUT/sim2real.md`` and
``OUT/sim2real_cdf.png``. Rerunning skips finished arms and predictions.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from radarhd.data import RadarHDDataset


class Sim2RealConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", protected_namespaces=())

    real_train: str = "../shared/data/radarhd_dataset5/train"
    real_test: str = "../shared/data/radarhd_dataset5/test"
    synthetic: dict[str, str] = Field(description="name → synthetic dataset (one synthetic and one sim2real "
                                                  "arm family per entry)")
    fractions: list[float] = Field([0.05, 0.25, 1.0], min_length=1)
    val_trajectories: list[str] = ["119"]
    model: str = "cpu"
    lr: float = 1e-3
    batch_size: int = 6
    budget_samples: int = Field(2400, ge=1, description="training samples per arm, pretraining included")
    pretrain_share: float = Field(0.5, gt=0, lt=1)
    val_every: int = 20
    every: int = Field(10, ge=1, description="evaluate every n-th real test frame")
    original: str | None = "../shared/data/radarhd_original_pred"
    cfar_thresholds_db: list[float] = [1, 2, 3, 4, 5, 6, 7, 8]
    seed: int = 0
    workers: int = 2
    out: str = "runs/sim2real"


def fraction_trajectories(frames: dict[str, int], fraction: float) -> list[str]:
    """Whole trajectories, in name order, whose total frame count is closest to ``fraction`` of all."""
    names = sorted(frames)
    target = fraction * sum(frames.values())
    best, best_gap, total = names[:1], float("inf"), 0
    for k, name in enumerate(names):
        total += frames[name]
        gap = abs(total - target)
        if gap < best_gap:
            best, best_gap = names[: k + 1], gap
    return best


def _pct(fraction: float) -> str:
    return f"{fraction * 100:g}%"


def plan_arms(config: Sim2RealConfig) -> list[dict]:
    """The arms in run order, each ``{name, kind, fraction, real_share, real_trajectories, ckpt, runs}``
    where ``runs`` are the TrainConfig fields of its training runs, in order."""
    real = RadarHDDataset.open(config.real_train)
    pool = {t: len(real.frames[t]) for t in real.trajectories if t not in config.val_trajectories}
    missing = sorted(set(config.val_trajectories) - set(real.trajectories))
    if missing:
        raise ValueError(f"validation trajectories {missing} are not in {config.real_train}")
    out = Path(config.out)
    common = {"model": config.model, "lr": config.lr, "batch_size": config.batch_size, "seed": config.seed,
              "epochs": 10_000, "val_every": config.val_every}
    pre_samples = round(config.budget_samples * config.pretrain_share)
    subsets = {f: fraction_trajectories(pool, f) for f in config.fractions}

    def real_arm(fraction: float, name: str, folder: str, runs_before: list[dict]) -> dict:
        """A run on real fraction ``fraction``, fine-tuning the last of ``runs_before`` if any, that
        fills what those runs left of the budget."""
        trajs = subsets[fraction]
        run = {**common, "data": [config.real_train], "trajectories": trajs,
               "val_trajectories": config.val_trajectories,
               "max_samples": config.budget_samples - sum(r["max_samples"] for r in runs_before),
               "out": str(out / folder)}
        if runs_before:
            run["init"] = str(Path(runs_before[-1]["out"]) / "last.pt")
        return {"name": name, "kind": "sim2real" if runs_before else "real", "fraction": fraction,
                "real_share": sum(pool[t] for t in trajs) / sum(pool.values()), "real_trajectories": trajs,
                "ckpt": "best.pt", "runs": [*runs_before, run]}

    arms = [real_arm(f, f"real {_pct(f)}", f"real_{_pct(f)}", []) for f in config.fractions]
    for name, path in config.synthetic.items():
        arms.append({"name": f"synthetic {name}", "kind": "synthetic", "fraction": 0.0, "real_share": 0.0,
                     "real_trajectories": [], "ckpt": "last.pt", "runs": [{
                         **common, "data": [path], "max_samples": config.budget_samples,
                         "out": str(out / f"synthetic_{name}")}]})
        pretrain = {**common, "data": [path], "max_samples": pre_samples, "out": str(out / f"pretrain_{name}")}
        for f in config.fractions:
            arm = real_arm(f, f"sim2real {name} {_pct(f)}", f"sim2real_{name}_{_pct(f)}", [pretrain])
            arms.append({**arm, "synthetic": name})
    return arms


def _train_once(fields: dict, progress: bool) -> dict:
    """Train a run unless its summary exists (resuming an interrupted one)."""
    from radarhd.train import TrainConfig, train

    out = Path(fields["out"])
    if (out / "summary.json").exists():
        return json.loads((out / "summary.json").read_text())
    return train(TrainConfig(**fields), resume=(out / "last.pt").exists(), progress=progress)


def run_sim2real(config: Sim2RealConfig, progress: bool = True) -> dict:
    """Train every arm, predict the real test frames, evaluate all methods together, write the report."""
    import torch

    from radarhd.data import Predictions
    from radarhd.evaluate import EvalPlan, evaluate, select_frames
    from radarhd.predict import predict_dataset
    from radarhd.report import cfar_comparison, plot_cdfs, summarise_rows, write_json, write_rows_csv
    from radarhd.train import load_checkpoint, model_from_checkpoint

    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(config.model_dump_json(indent=1) + "\n")
    arms = plan_arms(config)
    test = RadarHDDataset.open(config.real_test)
    test_frames = select_frames(test, every=config.every)  # frames >= 40, as the published evaluation
    for arm in arms:
        started = time.perf_counter()
        summaries = [_train_once(fields, progress) for fields in arm["runs"]]
        final = Path(arm["runs"][-1]["out"])
        ckpt = final / arm["ckpt"]
        if not ckpt.exists():  # no validation happened (e.g. no real frame): fall back to last.pt
            ckpt = final / "last.pt"
        arm["checkpoint"] = str(ckpt)
        arm["samples"] = sum(s["samples_seen"] for s in summaries)
        arm["train_minutes"] = sum(s["elapsed_min"] for s in summaries)
        arm["samples_per_s"] = arm["samples"] / max(60 * arm["train_minutes"], 1e-9)
        pred_dir = final / "pred_test"
        model = model_from_checkpoint(load_checkpoint(ckpt))
        with torch.inference_mode():
            predict_dataset(model, test, pred_dir, epoch=0, frames=test_frames, batch_size=8)
        arm["predictions"] = str(pred_dir)
        arm["wall_s"] = time.perf_counter() - started
        print(f"{arm['name']}: {arm['samples']} samples, {arm['train_minutes']:.1f} min", flush=True)

    predictions = {arm["name"]: Predictions.open(arm["predictions"]) for arm in arms}
    if config.original:
        predictions = {"original (paper)": Predictions.open(config.original), **predictions}
    frames = select_frames(test, list(predictions.values()), every=config.every)
    rows = evaluate(EvalPlan(test, frames, predictions, config.cfar_thresholds_db), workers=config.workers)
    summary = summarise_rows(rows)
    comparison = cfar_comparison(summary)
    report = {"config": json.loads(config.model_dump_json()), "frames": len(frames),
              "trajectories": sorted({t for t, _ in frames}), "arms": [_arm_record(a, summary) for a in arms],
              "methods": summary, "cfar_comparison": comparison, "gains": sim2real_gains(arms, summary),
              "zero_shot": zero_shot(arms, summary, comparison)}
    write_json(report, out / "sim2real.json")
    write_rows_csv(rows, out / "sim2real_frames.csv")
    best = [m for m in (comparison.get("best_cfar_chamfer"), comparison.get("best_cfar_mhd")) if m]
    plot_cdfs(rows, out / "sim2real_cdf.png", methods=list(predictions) + sorted(set(best)))
    (out / "sim2real.md").write_text(markdown_table(report))
    return report


def _arm_record(arm: dict, summary: dict) -> dict:
    keep = ("name", "kind", "synthetic", "fraction", "real_share", "real_trajectories", "checkpoint", "samples",
            "train_minutes", "samples_per_s")
    return {**{k: arm.get(k) for k in keep},
            "chamfer_median_m": summary[arm["name"]]["chamfer_median_m"],
            "mhd_median_m": summary[arm["name"]]["mhd_median_m"]}


def sim2real_gains(arms: list[dict], summary: dict) -> list[dict]:
    """Gain of each sim2real arm over the real-only arm at its fraction: metres and percent of the
    real-only median (positive = sim2real better)."""
    real = {a["fraction"]: a["name"] for a in arms if a["kind"] == "real"}
    out = []
    for arm in arms:
        if arm["kind"] != "sim2real":
            continue
        base = summary[real[arm["fraction"]]]
        ours = summary[arm["name"]]
        entry = {"arm": arm["name"], "against": real[arm["fraction"]], "fraction": arm["fraction"],
                 "real_share": arm["real_share"]}
        for metric in ("chamfer", "mhd"):
            b, o = base[f"{metric}_median_m"], ours[f"{metric}_median_m"]
            entry[f"{metric}_gain_m"] = b - o
            entry[f"{metric}_gain_pct"] = 100 * (b - o) / b if b else None
        out.append(entry)
    return out


def zero_shot(arms: list[dict], summary: dict, comparison: dict) -> list[dict]:
    """Synthetic-only arms against the best CFAR threshold on real test data (ratio > 1: arm better)."""
    out = []
    for arm in arms:
        if arm["kind"] != "synthetic":
            continue
        entry = {"arm": arm["name"]}
        for metric, key in (("chamfer", "best_cfar_chamfer"), ("mhd", "best_cfar_mhd")):
            if key in comparison:
                cfar = summary[comparison[key]][f"{metric}_median_m"]
                entry[f"{metric}_median_m"] = summary[arm["name"]][f"{metric}_median_m"]
                entry[f"best_cfar_{metric}_median_m"] = cfar
                entry[f"best_cfar_{metric}"] = comparison[key]
                entry[f"{metric}_best_cfar_over_arm"] = cfar / entry[f"{metric}_median_m"]
        out.append(entry)
    return out


def markdown_table(report: dict) -> str:
    c = report["config"]
    lines = [f"# Sim-to-real on real test data ({report['frames']} frames, every {c['every']}th, "
             f"{len(report['trajectories'])} trajectories)", "",
             f"Model `{c['model']}`, {c['budget_samples']} training samples per arm (sim2real: "
             f"{c['pretrain_share'] * 100:g} % synthetic pretraining), batch {c['batch_size']}, lr {c['lr']:g}; "
             f"validation on real training trajectories {', '.join(c['val_trajectories'])}.", "",
             "| method | real share | samples | train min | Chamfer median [m] | MHD median [m] |",
             "|---|---:|---:|---:|---:|---:|"]
    arms = {a["name"]: a for a in report["arms"]}
    for name, s in report["methods"].items():
        arm = arms.get(name)
        share = f"{arm['real_share'] * 100:.1f} %" if arm else "–"
        samples = str(arm["samples"]) if arm else "–"
        minutes = f"{arm['train_minutes']:.1f}" if arm else "–"
        lines.append(f"| {name} | {share} | {samples} | {minutes} | {s['chamfer_median_m']:.3f} | "
                     f"{s['mhd_median_m']:.3f} |")
    if report["gains"]:
        lines += ["", "Gain of sim2real over real-only at the same real fraction (positive = better):", "",
                  "| arm | vs | Chamfer gain [m] | Chamfer gain [%] | MHD gain [m] | MHD gain [%] |",
                  "|---|---|---:|---:|---:|---:|"]
        for g in report["gains"]:
            lines.append(f"| {g['arm']} | {g['against']} | {g['chamfer_gain_m']:+.3f} | {g['chamfer_gain_pct']:+.1f} | "
                         f"{g['mhd_gain_m']:+.3f} | {g['mhd_gain_pct']:+.1f} |")
    if report["zero_shot"]:
        lines += ["", "Zero-shot (synthetic only) against the best CFAR (ratio > 1: the network is better):", "",
                  "| arm | Chamfer [m] | best CFAR Chamfer [m] | ratio | MHD [m] | best CFAR MHD [m] | ratio |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for z in report["zero_shot"]:
            lines.append(f"| {z['arm']} | {z['chamfer_median_m']:.3f} | {z['best_cfar_chamfer_median_m']:.3f} "
                         f"({z['best_cfar_chamfer']}) | {z['chamfer_best_cfar_over_arm']:.2f} | "
                         f"{z['mhd_median_m']:.3f} | {z['best_cfar_mhd_median_m']:.3f} ({z['best_cfar_mhd']}) | "
                         f"{z['mhd_best_cfar_over_arm']:.2f} |")
    return "\n".join(lines) + "\n"
