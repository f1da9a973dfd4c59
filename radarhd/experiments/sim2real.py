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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, ConfigDict, Field

from radarhd.cfar import DEFAULT_THRESHOLDS_DB
from radarhd.data import RadarHDDataset
from radarhd.paths import DEFAULT_ORIGINAL_PREDICTIONS, DEFAULT_REAL_TEST, DEFAULT_REAL_TRAIN

if TYPE_CHECKING:
    from radarhd.report import MethodSummary
    from radarhd.train import TrainConfig


class Sim2RealConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", protected_namespaces=())

    real_train: str = DEFAULT_REAL_TRAIN
    real_test: str = DEFAULT_REAL_TEST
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
    original: str | None = DEFAULT_ORIGINAL_PREDICTIONS
    cfar_thresholds_db: list[float] = list(DEFAULT_THRESHOLDS_DB)
    seed: int = 0
    seeds: list[int] | None = Field(None, min_length=1, description="train every arm once per seed (None: [seed]); "
                                                                    "gains average the seeds")
    bootstrap: int = Field(2000, ge=100, description="bootstrap resamples of the test trajectories")
    workers: int = 2
    out: str = "runs/sim2real"

    def seed_list(self) -> list[int]:
        return self.seeds or [self.seed]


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


@dataclass(frozen=True)
class Arm:
    """One arm of the experiment: its training runs, in order (a sim2real arm's first run is the
    pretraining it shares with its family), and which of the last run's checkpoints is scored."""

    name: str
    kind: Literal["real", "synthetic", "sim2real"]
    fraction: float  #: real fraction asked for
    real_share: float  #: real training frames it sees, over the pool's
    real_trajectories: list[str]
    ckpt: str  #: ``best.pt`` (selected on real validation) or ``last.pt``
    runs: list[TrainConfig] = field(default_factory=list)
    synthetic: str | None = None  #: the synthetic dataset of a sim2real arm (None otherwise, as in the JSON)

    @property
    def out(self) -> Path:
        """The folder of its last run: checkpoints and test predictions."""
        return Path(self.runs[-1].out)


@dataclass(frozen=True)
class ArmResult:
    """A trained arm: the checkpoint scored, its training cost and its test predictions."""

    arm: Arm
    checkpoint: str
    samples: int  #: training samples over all its runs, pretraining included
    train_minutes: float
    samples_per_s: float
    predictions: str  #: folder of its predictions on the real test frames
    wall_s: float

    def record(self, summary: dict[str, MethodSummary]) -> dict:
        """Its entry in ``sim2real.json``'s ``arms``."""
        scores = summary[self.arm.name]
        return {"name": self.arm.name, "kind": self.arm.kind, "synthetic": self.arm.synthetic,
                "fraction": self.arm.fraction, "real_share": self.arm.real_share,
                "real_trajectories": self.arm.real_trajectories, "checkpoint": self.checkpoint,
                "samples": self.samples, "train_minutes": self.train_minutes, "samples_per_s": self.samples_per_s,
                "chamfer_median_m": scores.chamfer_median_m, "mhd_median_m": scores.mhd_median_m}


def plan_arms(config: Sim2RealConfig) -> list[Arm]:
    """The arms in run order."""
    from radarhd.train import TrainConfig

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

    def real_arm(fraction: float, name: str, folder: str, runs_before: list[TrainConfig],
                 synthetic: str | None = None) -> Arm:
        """A run on real fraction ``fraction``, fine-tuning the last of ``runs_before`` if any, that
        fills what those runs left of the budget."""
        trajs = subsets[fraction]
        run = {**common, "data": [config.real_train], "trajectories": trajs,
               "val_trajectories": config.val_trajectories,
               "max_samples": config.budget_samples - sum(r.max_samples for r in runs_before),
               "out": str(out / folder)}
        if runs_before:
            run["init"] = str(Path(runs_before[-1].out) / "last.pt")
        return Arm(name, "sim2real" if runs_before else "real", fraction,
                   sum(pool[t] for t in trajs) / sum(pool.values()), trajs, "best.pt",
                   [*runs_before, TrainConfig(**run)], synthetic)

    arms = [real_arm(f, f"real {_pct(f)}", f"real_{_pct(f)}", []) for f in config.fractions]
    for name, path in config.synthetic.items():
        arms.append(Arm(f"synthetic {name}", "synthetic", 0.0, 0.0, [], "last.pt", [TrainConfig(
            **common, data=[path], max_samples=config.budget_samples, out=str(out / f"synthetic_{name}"))]))
        pretrain = TrainConfig(**common, data=[path], max_samples=pre_samples, out=str(out / f"pretrain_{name}"))
        for f in config.fractions:
            arms.append(real_arm(f, f"sim2real {name} {_pct(f)}", f"sim2real_{name}_{_pct(f)}", [pretrain], name))
    return arms


SEED_SUFFIX = " seed "


def plan_seeded_arms(config: Sim2RealConfig) -> list[Arm]:
    """``plan_arms`` once per seed; with several seeds each seed's runs go to ``OUT/seed<s>/`` and
    its arms are named ``<arm> seed <s>`` (one seed: the names and folders of ``plan_arms``)."""
    from dataclasses import replace

    seeds = config.seed_list()
    if len(seeds) == 1:
        return plan_arms(config.model_copy(update={"seed": seeds[0]}))
    arms = []
    for seed in seeds:
        seeded = config.model_copy(update={"seed": seed, "out": str(Path(config.out) / f"seed{seed}")})
        arms += [replace(arm, name=f"{arm.name}{SEED_SUFFIX}{seed}") for arm in plan_arms(seeded)]
    return arms


def family(name: str) -> str:
    """An arm's name without its seed."""
    return name.split(SEED_SUFFIX)[0]


def paired_gain(rows: list, base: list[str], arm: list[str], resamples: int, seed: int = 0) -> dict:
    """Per-frame paired differences base − arm (seeds averaged per frame) on the frames both scored,
    for Chamfer and MHD: their mean [m] and a 95 % bootstrap interval over test trajectories (whole
    trajectories resampled with replacement, frames within a trajectory being correlated). A gain
    is resolved when the interval excludes 0."""
    import numpy as np

    table: dict[tuple[str, int], dict[str, tuple[float, float]]] = {}
    for r in rows:
        if r.method in base or r.method in arm:
            table.setdefault((r.traj, r.frame), {})[r.method] = (r.chamfer_m, r.mhd_m)
    keys = [k for k, v in sorted(table.items()) if all(m in v for m in base + arm)]
    d = np.array([np.mean([table[k][m] for m in base], axis=0) - np.mean([table[k][m] for m in arm], axis=0)
                  for k in keys]).reshape(-1, 2)
    trajs = sorted({t for t, _ in keys})
    members = [np.array([i for i, (t, _) in enumerate(keys) if t == traj]) for traj in trajs]
    rng = np.random.default_rng(seed)
    boot = np.empty((resamples, 2))
    for b in range(resamples):
        idx = np.concatenate([members[j] for j in rng.integers(len(trajs), size=len(trajs))])
        boot[b] = d[idx].mean(axis=0)
    out = {"paired_frames": len(keys), "paired_trajectories": len(trajs)}
    for j, metric in enumerate(("chamfer", "mhd")):
        low, high = np.percentile(boot[:, j], [2.5, 97.5])
        out[f"{metric}_paired_gain_m"] = float(d[:, j].mean()) if len(d) else float("nan")
        out[f"{metric}_paired_gain_ci_m"] = [float(low), float(high)]
        out[f"{metric}_resolved"] = bool(low > 0 or high < 0)
    return out


def train_arm(arm: Arm, test: RadarHDDataset, test_frames: list[tuple[str, int]], progress: bool) -> ArmResult:
    """Train (or reuse) every run of ``arm`` and predict the test frames with its checkpoint."""
    import torch

    from radarhd.predict import predict_dataset
    from radarhd.train import load_checkpoint, model_from_checkpoint, run_or_resume

    started = time.perf_counter()
    summaries = [run_or_resume(run, progress) for run in arm.runs]
    ckpt = arm.out / arm.ckpt
    if not ckpt.exists():  # no validation happened (e.g. no real frame): fall back to last.pt
        ckpt = arm.out / "last.pt"
    samples = sum(s["samples_seen"] for s in summaries)
    minutes = sum(s["elapsed_min"] for s in summaries)
    pred_dir = arm.out / "pred_test"
    model = model_from_checkpoint(load_checkpoint(ckpt))
    with torch.inference_mode():
        predict_dataset(model, test, pred_dir, epoch=0, frames=test_frames, batch_size=8)
    return ArmResult(arm, str(ckpt), samples, minutes, samples / max(60 * minutes, 1e-9), str(pred_dir),
                     time.perf_counter() - started)


def run_sim2real(config: Sim2RealConfig, progress: bool = True) -> dict:
    """Train every arm, predict the real test frames, evaluate all methods together, write the report."""
    from radarhd.data import Predictions
    from radarhd.evaluate import EvalPlan, evaluate, select_frames
    from radarhd.report import cfar_comparison, plot_cdfs, summaries_json, summarise_rows, write_json, write_rows_csv

    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(config.model_dump_json(indent=1) + "\n")
    arms = plan_seeded_arms(config)
    test = RadarHDDataset.open(config.real_test)
    test_frames = select_frames(test, every=config.every)  # frames >= 40, as the published evaluation
    results = []
    for arm in arms:
        result = train_arm(arm, test, test_frames, progress)
        results.append(result)
        print(f"{arm.name}: {result.samples} samples, {result.train_minutes:.1f} min", flush=True)

    predictions = {r.arm.name: Predictions.open(r.predictions) for r in results}
    if config.original:
        predictions = {"original (paper)": Predictions.open(config.original), **predictions}
    frames = select_frames(test, list(predictions.values()), every=config.every)
    rows = evaluate(EvalPlan(test, frames, predictions, config.cfar_thresholds_db), workers=config.workers)
    summary = summarise_rows(rows)
    comparison = cfar_comparison(summary)
    report = {"config": json.loads(config.model_dump_json()), "frames": len(frames),
              "trajectories": sorted({t for t, _ in frames}), "arms": [r.record(summary) for r in results],
              "methods": summaries_json(summary), "cfar_comparison": comparison,
              "gains": sim2real_gains(arms, summary, rows, config.bootstrap),
              "zero_shot": zero_shot(arms, summary, comparison)}
    write_json(report, out / "sim2real.json")
    write_rows_csv(rows, out / "sim2real_frames.csv")
    best = [m for m in (comparison.get("best_cfar_chamfer"), comparison.get("best_cfar_mhd")) if m]
    plot_cdfs(rows, out / "sim2real_cdf.png", methods=list(predictions) + sorted(set(best)))
    (out / "sim2real.md").write_text(markdown_table(report))
    return report


def sim2real_gains(arms: list[Arm], summary: dict[str, MethodSummary], rows: list | None = None,
                   resamples: int = 2000) -> list[dict]:
    """Gain of each sim2real arm family over the real-only family at its fraction (positive =
    sim2real better): the difference of medians (averaged over seeds) in metres and percent of the
    real-only median, and with ``rows`` the per-frame paired gain with its bootstrap interval."""
    import numpy as np

    families: dict[str, list[Arm]] = {}
    for arm in arms:
        families.setdefault(family(arm.name), []).append(arm)
    real = {group[0].fraction: name for name, group in families.items() if group[0].kind == "real"}
    out = []
    for name, group in families.items():
        if group[0].kind != "sim2real":
            continue
        base_group = families[real[group[0].fraction]]
        entry = {"arm": name, "against": real[group[0].fraction], "fraction": group[0].fraction,
                 "real_share": group[0].real_share, "seeds": len(group)}
        for metric in ("chamfer", "mhd"):
            b = float(np.mean([getattr(summary[a.name], f"{metric}_median_m") for a in base_group]))
            o = float(np.mean([getattr(summary[a.name], f"{metric}_median_m") for a in group]))
            entry[f"{metric}_gain_m"] = b - o
            entry[f"{metric}_gain_pct"] = 100 * (b - o) / b if b else None
        if rows is not None:
            entry.update(paired_gain(rows, [a.name for a in base_group], [a.name for a in group], resamples))
        out.append(entry)
    return out


def zero_shot(arms: list[Arm], summary: dict[str, MethodSummary], comparison: dict) -> list[dict]:
    """Synthetic-only arms against the best CFAR threshold on real test data (ratio > 1: arm better)."""
    out = []
    for arm in arms:
        if arm.kind != "synthetic":
            continue
        entry = {"arm": arm.name}
        for metric, key in (("chamfer", "best_cfar_chamfer"), ("mhd", "best_cfar_mhd")):
            if key in comparison:
                cfar = getattr(summary[comparison[key]], f"{metric}_median_m")
                entry[f"{metric}_median_m"] = getattr(summary[arm.name], f"{metric}_median_m")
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
        lines += ["", "Gain of sim2real over real-only at the same real fraction (positive = better): difference of "
                  "medians, and the mean per-frame paired difference with its 95 % bootstrap interval over test "
                  "trajectories (resolved = the interval excludes 0):", "",
                  "| arm | vs | seeds | Chamfer gain [m] | Chamfer gain [%] | MHD gain [m] | MHD gain [%] | "
                  "Chamfer paired [m] (95 % CI) | MHD paired [m] (95 % CI) |",
                  "|---|---|---:|---:|---:|---:|---:|---|---|"]
        for g in report["gains"]:
            paired = [f"{g[f'{m}_paired_gain_m']:+.3f} ({g[f'{m}_paired_gain_ci_m'][0]:+.3f} … "
                      f"{g[f'{m}_paired_gain_ci_m'][1]:+.3f}){' resolved' if g[f'{m}_resolved'] else ''}"
                      if f"{m}_paired_gain_m" in g else "–" for m in ("chamfer", "mhd")]
            lines.append(f"| {g['arm']} | {g['against']} | {g.get('seeds', 1)} | {g['chamfer_gain_m']:+.3f} | "
                         f"{g['chamfer_gain_pct']:+.1f} | {g['mhd_gain_m']:+.3f} | {g['mhd_gain_pct']:+.1f} | "
                         f"{paired[0]} | {paired[1]} |")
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
