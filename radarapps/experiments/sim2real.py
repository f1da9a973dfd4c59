"""``radarhd sim2real``: what synthetic data buys, measured on real test data.

Arms, all the same model variant, with budgets in training samples:

- ``real <p>``: real training trajectories only, at real fraction p;
- ``synthetic <name>``: a synthetic dataset only, no real frame at all (zero-shot);
- ``sim2real <name> <p>``: pretrain on the synthetic dataset, fine-tune on the real fraction p. One
  pretraining per synthetic dataset and seed is shared by its fractions. By default it takes
  ``pretrain_share`` of the arm's budget (equal compute per arm); with ``pretrain_samples`` it is a
  stage of its own, also the synthetic-only arm, and fine-tuning gets the fraction's whole budget.

Budgets: ``budget_samples``, or per fraction ``budgets``. A real fraction p is whole training
walks in name order, then one contiguous stretch of the next, together p of the pool's labelled
samples (``fraction_stretches``); one held-out training trajectory validates every arm that sees
real data (its ``best.pt`` is evaluated; synthetic-only arms use ``last.pt``). Every arm is
evaluated on every ``every``-th real test frame with the common metric stack, beside the original
model's predictions and CFAR, into ``OUT/sim2real.json``, ``OUT/sim2real.md``,
``OUT/sim2real_cdf.png`` and the data-efficiency curve ``OUT/sim2real_curve.png``.

Each network is scored twice: its raw sigmoids (the published protocol) and with the probability
cut its run chose on the validation trajectory (``<arm> cut``; synthetic-only arms have no real
validation, so no cut). Every arm is trained once per seed; gains are per-frame paired differences
with a bootstrap interval over test trajectories, and the real-data saving factor
(``data_efficiency``) reads the fraction with pretraining that matches real-only at a reference.
Doubling runs check that budgets converge: the first seed's real-only arm of the largest fraction,
or (``convergence_arms = "every"``) every arm family, at ``convergence_factor`` × its last run,
whose medians should move less than the seed-to-seed spread.

In pieces: rerunning skips finished arms and predictions and resumes an interrupted run from its
``last.pt`` (a finished run of other settings is refused, not reused); ``session_minutes`` starts
no new arm after that long, and the report then covers the finished arms and lists the pending ones
(``complete: false``). With a ``ledger`` folder (commit it) every finished arm is recorded there
(``radarapps.experiments.ledger``): a rerun in a fresh checkout, or on another machine, reports the
recorded arms without retraining them, and fine-tunes new arms from the recorded pretraining.
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from radarapps.experiments.data_efficiency import describe, plot_curve, saving_factor
from radarapps.experiments.ledger import Ledger, test_identity
from radarapps.experiments.per_frame import frame_table, walk_resamples
from radarapps.experiments.sim2real_config import Sim2RealConfig
from radarcore.data import Predictions, RadarHDDataset, frames_in_stretch, parse_stretch
from radarhd.evaluate import EvalPlan, evaluate, select_frames
from radarhd.models import model_config
from radarhd.predict import predict_dataset, write_cut_predictions
from radarhd.report import cfar_comparison, plot_cdfs, summaries_json, summarise_rows, write_json, write_rows_csv
from radarhd.train import TrainConfig, finished_summary, load_checkpoint, model_from_checkpoint, run_or_resume

if TYPE_CHECKING:
    from radarhd.report import MethodSummary
    from radarhd.train import TrainConfig


def fraction_stretches(frames: dict[str, list[int]], fraction: float, history: int = 0) -> list[str]:
    """Real data of one fraction: whole walks in name order, then a contiguous stretch from the start
    of the next walk (``"126:0-300"``, see ``radarcore.data.parse_stretch``), together ``fraction``
    of the pool's labelled samples (a walk of n frames has n − ``history`` of them: its first frames
    only serve as history), to the sample, and at least one. Never an every-n-th subsample: a
    smaller fraction really is less real coverage."""
    names = sorted(frames, key=lambda t: (len(t), t))
    usable = {name: max(len(frames[name]) - history, 0) for name in names}
    left = max(1, round(fraction * sum(usable.values())))
    chosen = []
    for name in names:
        if not usable[name]:
            continue
        if left >= usable[name]:
            chosen.append(name)
            left -= usable[name]
        else:
            walk = frames[name]
            chosen.append(f"{name}:{walk[0]}-{walk[history + left - 1] + 1}")
            left = 0
        if not left:
            break
    return chosen


def stretch_share(frames: dict[str, list[int]], specs: list[str], history: int = 0) -> float:
    """The share of the pool's labelled samples (frames less ``history`` per walk) that walk /
    stretch specs give."""
    def samples(spec: str) -> int:
        return max(len(frames_in_stretch(frames[parse_stretch(spec)[0]], spec)) - history, 0)

    return sum(samples(s) for s in specs) / sum(max(len(f) - history, 0) for f in frames.values())


def _pct(fraction: float) -> str:
    return f"{fraction * 100:g}%"


@dataclass(frozen=True)
class Arm:
    """One arm of the experiment: its training runs, in order (a sim2real arm's first run is the
    pretraining it shares with its family), and which of the last run's checkpoints is scored."""

    name: str
    kind: Literal["real", "synthetic", "sim2real", "convergence"]
    fraction: float  #: real fraction asked for
    real_share: float  #: real training frames it sees, over the pool's
    real_trajectories: list[str]
    ckpt: str  #: ``best.pt`` (selected on real validation) or ``last.pt``
    runs: list[TrainConfig] = field(default_factory=list)
    synthetic: str | None = None  #: the synthetic dataset of a sim2real arm (None otherwise, as in the JSON)
    doubles: str | None = None  #: a convergence arm: the arm whose last run it repeats at a longer budget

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
    predictions: str  #: folder of its predictions on the real test frames (raw sigmoids)
    wall_s: float
    probability_cut: float | None = None  #: chosen on validation by its run (None: no real validation)
    predictions_cut: str | None = None  #: the predictions with that cut applied
    rows: list | None = None  #: its per-frame scores on the test frames, raw and cut (from the ledger)

    def ledger_entry(self) -> dict:
        """What the ledger keeps of it besides its arm and rows (``ArmResult(arm, **entry, rows=…)`` reads it back)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("arm", "rows")}

    def record(self, summary: dict[str, MethodSummary]) -> dict:
        """Its entry in ``sim2real.json``'s ``arms``."""
        scores = summary[self.arm.name]
        entry = {"name": self.arm.name, "kind": self.arm.kind, "synthetic": self.arm.synthetic,
                 "fraction": self.arm.fraction, "real_share": self.arm.real_share,
                 "real_trajectories": self.arm.real_trajectories, "checkpoint": self.checkpoint,
                 "samples": self.samples, "train_minutes": self.train_minutes, "samples_per_s": self.samples_per_s,
                 "chamfer_median_m": scores.chamfer_median_m, "mhd_median_m": scores.mhd_median_m,
                 "probability_cut": self.probability_cut}
        cut = summary.get(variant(self.arm.name, CUT))
        if cut is not None:
            entry.update(cut_chamfer_median_m=cut.chamfer_median_m, cut_mhd_median_m=cut.mhd_median_m)
        return entry


def plan_arms(config: Sim2RealConfig, seed: int | None = None) -> list[Arm]:
    """The arms of one seed (default: the first of ``config.seeds``) in run order."""
    real = RadarHDDataset.open(config.real_train)
    pool = {t: list(real.frames[t]) for t in real.trajectories if t not in config.val_trajectories}
    missing = sorted(set(config.val_trajectories) - set(real.trajectories))
    if missing:
        raise ValueError(f"validation trajectories {missing} are not in {config.real_train}")
    out = Path(config.out)
    seed = config.seeds[0] if seed is None else seed
    common = {"model": config.model, "lr": config.lr, "batch_size": config.batch_size, "seed": seed,
              "epochs": 10_000, "val_every": config.val_every}
    shared_pretraining = config.pretrain_samples is not None
    pre_samples = (config.pretrain_samples if shared_pretraining
                   else round(config.budget_samples * config.pretrain_share))

    def budget(fraction: float) -> int:
        return config.budgets.get(fraction, config.budget_samples)
    history = model_config(config.model).history
    subsets = {f: fraction_stretches(pool, f, history) for f in config.fractions}

    def real_arm(fraction: float, name: str, folder: str, runs_before: list[TrainConfig],
                 synthetic: str | None = None) -> Arm:
        """A run on real fraction ``fraction``, fine-tuning the last of ``runs_before`` if any, for the
        fraction's budget (less what those runs spent, unless the pretraining is shared)."""
        trajs = subsets[fraction]
        spent = 0 if shared_pretraining else sum(r.max_samples for r in runs_before)
        if budget(fraction) <= spent:
            raise ValueError(f"the {_pct(fraction)} budget of {budget(fraction)} samples leaves nothing to fine-tune "
                             f"after {spent} of pretraining; raise it or set pretrain_samples")
        run = {**common, "data": [config.real_train], "trajectories": trajs,
               "val_trajectories": config.val_trajectories,
               "max_samples": budget(fraction) - spent,
               "out": str(out / folder)}
        if runs_before:  # the ledger's published pretraining when there is a ledger, else its last.pt
            pretrained = Path(runs_before[-1].out)
            run["init"] = (str(Path(config.ledger) / pretrained.name) if config.ledger and shared_pretraining
                           else str(pretrained / "last.pt"))
        return Arm(name, "sim2real" if runs_before else "real", fraction, stretch_share(pool, trajs, history), trajs,
                   "best.pt", [*runs_before, TrainConfig(**run)], synthetic)

    real_arms = {f: real_arm(f, f"real {_pct(f)}", f"real_{_pct(f)}", []) for f in config.fractions}
    pretrained_arms: dict[float, list[Arm]] = {f: [] for f in config.fractions}
    arms = []
    # twins of these never pretrain: what fine-tuning, validation or the test set use
    held = set(config.val_trajectories).union(*({parse_stretch(s)[0] for s in v} for v in subsets.values()),
                                              trajectory_names(config.real_test))
    for name, path in config.synthetic.items():
        keep = twins_outside(path, held)
        only = {"trajectories": keep} if keep is not None else {}
        pretrain = TrainConfig(**common, data=[path], **only, max_samples=pre_samples,
                               out=str(out / f"pretrain_{name}"))
        alone = pretrain if shared_pretraining else TrainConfig(  # shared: the pretraining is the zero-shot arm
            **common, data=[path], **only, max_samples=config.budget_samples, out=str(out / f"synthetic_{name}"))
        arms.append(Arm(f"synthetic {name}", "synthetic", 0.0, 0.0, [], "last.pt", [alone]))
        for f in config.fractions:
            pretrained_arms[f].append(real_arm(f, f"sim2real {name} {_pct(f)}", f"sim2real_{name}_{_pct(f)}",
                                               [pretrain], name))
    # pretraining first, then fraction by fraction each real-only arm beside its sim2real arms, so that
    # a curve stopped part-way has paired arms
    return arms + [arm for f in config.fractions for arm in (real_arms[f], *pretrained_arms[f])]


@functools.lru_cache(maxsize=8)
def trajectory_names(path: str) -> frozenset[str]:
    """The trajectory names of a dataset (read once per process)."""
    return frozenset(RadarHDDataset.open(path).trajectories)


def twins_outside(path: str, held: set[str]) -> list[str] | None:
    """The trajectories of synthetic dataset ``path`` to train on: all (None), or, for a set of real-
    to-sim twins (``radarsim twin``: trajectories named after real ones), those that are not twins
    of a trajectory in a real fraction, the validation set or the test set, so pretraining never
    sees the geometry of the frames fine-tuning, validation or the final figure use. A dataset that
    is not there (a fresh checkout whose pretraining is in the ledger) counts as all (None): only a
    run that trains on it needs it, and that run names the missing folder."""
    if not Path(path).exists():
        return None
    names = sorted(trajectory_names(path), key=lambda t: (len(t), t))
    if not held & set(names):
        return None
    keep = [t for t in names if t not in held]
    if not keep:
        raise ValueError(f"{path}: every trajectory is a twin of a real-fraction, validation or test trajectory "
                         f"({', '.join(sorted(held))}); twin other trajectories for pretraining")
    return keep


SEED_SUFFIX = " seed "


CUT = " cut"  #: method-name variant: the arm's predictions with its validation-chosen probability cut


def variant(name: str, suffix: str) -> str:
    """``name`` with ``suffix`` before its seed: ``variant("real 5% seed 1", " cut")`` = "real 5% cut seed 1"."""
    base, sep, seed = name.partition(SEED_SUFFIX)
    return f"{base}{suffix}{sep}{seed}"


def plan_seeded_arms(config: Sim2RealConfig) -> list[Arm]:
    """``plan_arms`` once per seed; with several seeds each seed's runs go to ``OUT/seed<s>/`` and
    its arms are named ``<arm> seed <s>`` (one seed: the names and folders of ``plan_arms``). With
    ``convergence_factor`` the doubling runs come last, first seed only, in ``OUT/convergence``:
    ``<arm> x<factor> budget`` repeats an arm's last run (a sim2real arm's fine-tuning, from the same
    pretraining; a shared pretraining for the synthetic-only arm) at that multiple of its samples,
    for the real-only arm of the largest fraction or, with ``convergence_arms = "every"``, every arm."""
    from dataclasses import replace

    seeds = config.seed_list()
    if len(seeds) == 1:
        arms = plan_arms(config, seeds[0])
    else:
        arms = []
        for seed in seeds:
            seeded = config.model_copy(update={"out": str(Path(config.out) / f"seed{seed}"),
                                               "ledger": config.ledger and str(Path(config.ledger) / f"seed{seed}")})
            arms += [replace(arm, name=f"{arm.name}{SEED_SUFFIX}{seed}") for arm in plan_arms(seeded, seed)]
    if config.convergence_factor:
        factor = config.convergence_factor
        first = [a for a in arms if len(seeds) == 1 or a.name.endswith(f"{SEED_SUFFIX}{seeds[0]}")]
        if config.convergence_arms == "largest":
            first = [a for a in first if a.kind == "real" and a.fraction == max(config.fractions)]
        suffix = f"{SEED_SUFFIX}{seeds[0]}" if len(seeds) > 1 else ""
        for arm in first:
            last = arm.runs[-1]
            longer = last.model_copy(update={"max_samples": round(last.max_samples * factor),
                                             "out": str(Path(config.out) / "convergence" / Path(last.out).name)})
            arms.append(replace(arm, name=f"{family(arm.name)} x{factor:g} budget{suffix}", kind="convergence",
                                runs=[*arm.runs[:-1], longer], doubles=arm.name))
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

    keys, values = frame_table(rows, set(base) | set(arm))
    d = (np.mean([values[m] for m in base], axis=0) - np.mean([values[m] for m in arm], axis=0)).reshape(-1, 2)
    boot = np.array([d[index].mean(axis=0) for index in walk_resamples(keys, resamples, seed)]).reshape(-1, 2)
    out = {"paired_frames": len(keys), "paired_trajectories": len({t for t, _ in keys})}
    for j, metric in enumerate(("chamfer", "mhd")):
        low, high = np.percentile(boot[:, j], [2.5, 97.5])
        out[f"{metric}_paired_gain_m"] = float(d[:, j].mean()) if len(d) else float("nan")
        out[f"{metric}_paired_gain_ci_m"] = [float(low), float(high)]
        out[f"{metric}_resolved"] = bool(low > 0 or high < 0)
    return out


def arm_finished(arm: Arm) -> bool:
    """Every training run of ``arm`` has finished (its predictions may still be missing)."""
    return all(finished_summary(run.out) is not None for run in arm.runs)


def train_arm(arm: Arm, test: RadarHDDataset, test_frames: list[tuple[str, int]], progress: bool) -> ArmResult:
    """Train (or reuse) every run of ``arm`` and predict the test frames with its checkpoint: raw
    sigmoids into ``pred_test``, and with the run's validation-chosen probability cut (when it has
    one) into ``pred_test_cut``."""
    import torch

    started = time.perf_counter()
    summaries = [run_or_resume(run, progress) for run in arm.runs]
    ckpt = arm.out / arm.ckpt
    if not ckpt.exists():  # no validation happened (e.g. no real frame): fall back to last.pt
        ckpt = arm.out / "last.pt"
    samples = sum(s["samples_seen"] for s in summaries)
    minutes = sum(s["elapsed_min"] for s in summaries)
    pred_dir = arm.out / "pred_test"
    payload = load_checkpoint(ckpt)
    model = model_from_checkpoint(payload)
    with torch.inference_mode():
        predict_dataset(model, test, pred_dir, epoch=0, frames=test_frames, batch_size=8,
                        device="cuda" if torch.cuda.is_available() else "cpu")
    cut = payload.get("probability_cut") if arm.kind != "synthetic" else None
    cut_dir = None
    if cut is not None:
        cut_dir = write_cut_predictions(pred_dir, arm.out / "pred_test_cut", test_frames, cut,
                                        {"checkpoint": str(ckpt)})
    return ArmResult(arm, str(ckpt), samples, minutes, samples / max(60 * minutes, 1e-9), str(pred_dir),
                     time.perf_counter() - started, cut, str(cut_dir) if cut_dir else None)


def run_sim2real(config: Sim2RealConfig, progress: bool = True) -> dict:
    """Train every arm (or, with ``session_minutes``, as many as fit), predict the real test frames,
    evaluate all finished methods together and write the report."""
    session_start = time.monotonic()  # the cap counts from the command's start, planning and ledger included
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(config.model_dump_json(indent=1) + "\n")
    arms = plan_seeded_arms(config)
    test = RadarHDDataset.open(config.real_test)
    test_frames = select_frames(test, every=config.every)  # frames >= 40, as the published evaluation
    ledger = Ledger(config.ledger, out) if config.ledger else None
    scored_on = test_identity(config.real_test, test_frames)
    recorded = {}
    for arm in arms if ledger else []:
        record = ledger.find(arm, scored_on)
        if record is not None:
            ledger.restore(arm, record)
            recorded[arm.name] = ArmResult(arm, **record["result"], rows=ledger.rows(arm))
    print(f"{len(arms)} arms ({len(recorded)} in the ledger {config.ledger}), "
          f"{remaining_words(arms, list(recorded.values()))} to run" if ledger else
          f"{len(arms)} arms, {remaining_samples(arms)} training samples to run", flush=True)
    results, pending = [], []
    for arm in arms:
        if arm.name in recorded:
            results.append(recorded[arm.name])
            continue
        over = config.session_minutes and (time.monotonic() - session_start) / 60 >= config.session_minutes
        if over and not arm_finished(arm):
            pending.append(arm.name)
            continue
        result = train_arm(arm, test, test_frames, progress)
        if ledger:
            result = record_arm(ledger, result, test, test_frames, config, scored_on)
        results.append(result)
        print(f"{arm.name}: {result.samples} samples, {result.train_minutes:.1f} min; "
              f"{remaining_words(arms, results)}", flush=True)
    if pending:
        print(f"session cap of {config.session_minutes:g} min reached: {len(pending)} arm(s) pending "
              f"({', '.join(pending)}); rerun the same command to go on", flush=True)

    predictions, recorded_rows = {}, []
    for r in results:
        if r.rows is not None:
            recorded_rows += r.rows
            continue
        predictions[r.arm.name] = Predictions.open(r.predictions)
        if r.predictions_cut:
            predictions[variant(r.arm.name, CUT)] = Predictions.open(r.predictions_cut)
    if config.original:
        predictions = {"original (paper)": Predictions.open(config.original), **predictions}
    frames = select_frames(test, list(predictions.values()), every=config.every)
    rows = evaluate(EvalPlan(test, frames, predictions, config.cfar_thresholds_db), workers=config.workers)
    rows += frames_of(recorded_rows, frames, config.ledger)
    summary = summarise_rows(rows)
    comparison = cfar_comparison(summary)
    done = [r.arm for r in results]
    report = {"config": json.loads(config.model_dump_json()), "complete": not pending, "pending": pending,
              "frames": len(frames), "trajectories": sorted({t for t, _ in frames}),
              "arms": [r.record(summary) for r in results], "methods": summaries_json(summary),
              "cfar_comparison": comparison, "gains": sim2real_gains(done, summary, rows, config.bootstrap),
              "convergence": convergence(done, summary), "zero_shot": zero_shot(done, summary, comparison),
              "savings": savings(done, rows, config)}
    write_json(report, out / "sim2real.json")
    write_rows_csv(rows, out / "sim2real_frames.csv")
    best = [m for m in (comparison.get("best_cfar_chamfer"), comparison.get("best_cfar_mhd")) if m]
    first = str(config.seeds[0])
    methods = [*predictions, *dict.fromkeys(r.method for r in recorded_rows)]
    shown = [m for m in methods if SEED_SUFFIX not in m or m.endswith(SEED_SUFFIX + first)]
    plot_cdfs(rows, out / "sim2real_cdf.png", methods=shown + sorted(set(best)))
    lines = {"original (paper)": config.original and "original (paper)", "best CFAR": best[0] if best else None}
    lines = {k: (summary[m].chamfer_median_m, summary[m].mhd_median_m) for k, m in lines.items() if m in summary}
    plot_curve(report["arms"], lines, out / "sim2real_curve.png")
    (out / "sim2real.md").write_text(markdown_table(report))
    return report


def record_arm(ledger: Ledger, result: ArmResult, test: RadarHDDataset, test_frames: list[tuple[str, int]],
               config: Sim2RealConfig, scored_on: dict) -> ArmResult:
    """Score a trained arm's test predictions (raw, and cut when it has a cut) on ``test_frames``, the
    frames it predicted and ``scored_on`` names, and write it to the ledger, with the published weights
    of a shared pretraining; the result then carries its rows."""
    from dataclasses import replace

    arm = result.arm
    predictions = {arm.name: Predictions.open(result.predictions)}
    if result.predictions_cut:
        predictions[variant(arm.name, CUT)] = Predictions.open(result.predictions_cut)
    rows = evaluate(EvalPlan(test, test_frames, predictions, []), workers=config.workers)
    pretraining = arm.kind == "synthetic" and config.pretrain_samples is not None
    path = ledger.write(arm, result.ledger_entry(), rows, scored_on,
                        weights=Path(result.checkpoint) if pretraining else None)
    print(f"{arm.name}: recorded in {path}", flush=True)
    return replace(result, rows=ledger.rows(arm))  # as a rerun reads them (µm, the CSV's precision)


def frames_of(rows: list, frames: list[tuple[str, int]], ledger: str | None) -> list:
    """``rows`` (of the ledger) on ``frames``; raises when a method lacks one of them."""
    wanted = set(frames)
    kept = [r for r in rows if (r.traj, r.frame) in wanted]
    by_method = {r.method: 0 for r in rows}
    for r in kept:
        by_method[r.method] += 1
    short = {m: n for m, n in by_method.items() if n != len(wanted)}
    if short:
        raise ValueError(f"the ledger {ledger} scores {', '.join(f'{m} on {n}' for m, n in short.items())} of the "
                         f"{len(wanted)} test frames this report evaluates; were they scored on other test data or "
                         "with another `every`?")
    return kept


def remaining_samples(arms: list[Arm]) -> int:
    """Training samples still to run: every unfinished run once (a shared pretraining counts once)."""
    todo = {run.out: run.max_samples for arm in arms for run in arm.runs if finished_summary(run.out) is None}
    return sum(todo.values())


def remaining_words(arms: list[Arm], results: list[ArmResult]) -> str:
    """What is left, in samples and, at the rate the runs of this session trained at, in hours."""
    left = remaining_samples(arms)
    trained = [(r.samples, r.train_minutes) for r in results if r.train_minutes > 0]
    rate = sum(s for s, _ in trained) / (60 * sum(m for _, m in trained)) if trained else None
    hours = f", about {left / rate / 3600:.1f} h at {rate:.1f} samples/s" if rate and left else ""
    return f"{left} samples left{hours}"


def savings(arms: list[Arm], rows: list, config: Sim2RealConfig) -> list[dict]:
    """The saving factor (``data_efficiency.saving_factor``) of every sim2real family against real-
    only at each reference fraction, per metric, for raw and (where every arm has one) cut outputs."""
    real: dict[float, list[str]] = {}
    pretrained: dict[str, dict[float, list[str]]] = {}
    for arm in arms:
        if arm.kind == "real":
            real.setdefault(arm.fraction, []).append(arm.name)
        elif arm.kind == "sim2real":
            pretrained.setdefault(arm.synthetic, {}).setdefault(arm.fraction, []).append(arm.name)
    methods = {r.method for r in rows}
    out = []
    for name, curve in pretrained.items():
        for reference in config.saving_references:
            if reference not in real:
                continue
            for suffix, label in (("", "raw"), (CUT, "cut")):
                ref = [variant(m, suffix) for m in real[reference]]
                arms_at = {f: [variant(m, suffix) for m in names] for f, names in curve.items()}
                if not methods.issuperset(set(ref).union(*arms_at.values())):
                    continue
                for metric in ("chamfer", "mhd"):
                    entry = saving_factor(rows, {reference: ref}, arms_at, reference, metric, config.bootstrap)
                    out.append({"synthetic": name, "output": label, **entry})
    return out


def sim2real_gains(arms: list[Arm], summary: dict[str, MethodSummary], rows: list | None = None,
                   resamples: int = 2000) -> list[dict]:
    """Gain of each sim2real arm family over the real-only family at its fraction (positive =
    sim2real better), for the raw outputs and, where both have one, with the validation-chosen
    cut: the difference of medians (averaged over seeds) in metres and percent of the real-only
    median, and with ``rows`` the per-frame paired gain with its bootstrap interval."""
    import numpy as np

    families: dict[str, list[Arm]] = {}
    for arm in arms:
        families.setdefault(family(arm.name), []).append(arm)
    real = {group[0].fraction: name for name, group in families.items() if group[0].kind == "real"}
    out = []
    for name, group in families.items():
        if group[0].kind != "sim2real" or group[0].fraction not in real:
            continue
        base_group = families[real[group[0].fraction]]
        for suffix, label in (("", "raw"), (CUT, "cut")):
            base = [variant(a.name, suffix) for a in base_group]
            ours = [variant(a.name, suffix) for a in group]
            if not all(m in summary for m in base + ours):
                continue
            entry = {"arm": variant(name, suffix), "against": variant(real[group[0].fraction], suffix),
                     "output": label, "fraction": group[0].fraction, "real_share": group[0].real_share,
                     "seeds": len(group), "seeds_against": len(base_group)}
            for metric in ("chamfer", "mhd"):
                b = float(np.mean([getattr(summary[m], f"{metric}_median_m") for m in base]))
                o = float(np.mean([getattr(summary[m], f"{metric}_median_m") for m in ours]))
                entry[f"{metric}_gain_m"] = b - o
                entry[f"{metric}_gain_pct"] = 100 * (b - o) / b if b else None
            if rows is not None:
                entry.update(paired_gain(rows, base, ours, resamples))
            out.append(entry)
    return out


def convergence(arms: list[Arm], summary: dict[str, MethodSummary]) -> list[dict]:
    """Each doubling run against the same-seed arm at the normal budget, raw and cut outputs: the
    change of each median with the longer budget beside the seed-to-seed range of that arm's
    medians. ``converged``: the change is within that range on both metrics (with one seed there is
    no range and the verdict is None)."""
    import numpy as np

    out = []
    by_name = {a.name: a for a in arms}
    for arm in arms:
        if arm.kind != "convergence" or arm.doubles not in by_name:
            continue
        base = by_name[arm.doubles]
        same = [a for a in arms if a.kind == base.kind and family(a.name) == family(base.name)]
        for suffix, label in (("", "raw"), (CUT, "cut")):
            names = [variant(a.name, suffix) for a in same]
            longer, normal = variant(arm.name, suffix), variant(base.name, suffix)
            if longer not in summary or not all(n in summary for n in names):
                continue
            entry = {"arm": longer, "against": normal, "output": label, "seeds_in_spread": len(names),
                     "samples": arm.runs[-1].max_samples, "samples_against": base.runs[-1].max_samples}
            verdicts = []
            for metric in ("chamfer", "mhd"):
                values = [getattr(summary[n], f"{metric}_median_m") for n in names]
                change = getattr(summary[normal], f"{metric}_median_m") - getattr(summary[longer], f"{metric}_median_m")
                spread = float(np.ptp(values)) if len(values) > 1 else None
                entry[f"{metric}_change_m"] = change  # positive: the longer budget is better
                entry[f"{metric}_seed_range_m"] = spread
                verdicts.append(None if spread is None else abs(change) <= spread)
            entry["converged"] = None if None in verdicts else all(verdicts)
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


def _interval(gain: dict, metric: str) -> str:
    low, high = gain[f"{metric}_paired_gain_ci_m"]
    return (f"{gain[f'{metric}_paired_gain_m']:+.3f} ({low:+.3f} … {high:+.3f})"
            f"{' resolved' if gain[f'{metric}_resolved'] else ''}")


def verdict(gain: dict) -> str:
    """One sentence on a gain: resolved or not, per metric."""
    words = []
    for metric, label in (("chamfer", "Chamfer"), ("mhd", "MHD")):
        if f"{metric}_paired_gain_m" not in gain:
            return f"{gain['arm']}: no paired frames."
        low, high = gain[f"{metric}_paired_gain_ci_m"]
        if low > 0:
            words.append(f"a {label} gain of {gain[f'{metric}_paired_gain_m']:+.3f} m is resolved "
                         f"({low:+.3f} … {high:+.3f})")
        elif high < 0:
            words.append(f"a {label} loss of {gain[f'{metric}_paired_gain_m']:+.3f} m is resolved "
                         f"({low:+.3f} … {high:+.3f})")
        else:
            words.append(f"no {label} gain is resolved ({low:+.3f} … {high:+.3f} m spans 0)")
    seeds = f"{gain.get('seeds', 1)} vs {gain.get('seeds_against', gain.get('seeds', 1))} seeds"
    return (f"**{gain['fraction'] * 100:g} % real, {gain['output']} outputs** ({gain['arm']} against "
            f"{gain['against']}, {seeds}): {'; '.join(words)}.")


def budget_words(c: dict) -> str:
    """The budgets of a config (as JSON) in words."""
    budgets = {float(f): n for f, n in c.get("budgets", {}).items()}
    per = ", ".join(f"{n} at {f * 100:g} %" for f, n in sorted(budgets.items()))
    arms = f"{c['budget_samples']} training samples per arm" + (f" ({per})" if per else "")
    if c.get("pretrain_samples"):
        return f"{arms}; sim2real arms fine-tune that long after one shared pretraining of {c['pretrain_samples']}"
    return f"{arms} (sim2real: {c['pretrain_share'] * 100:g} % of it synthetic pretraining)"


def markdown_table(report: dict) -> str:
    c = report["config"]
    lines = [f"# Sim-to-real on real test data ({report['frames']} frames, every {c['every']}th, "
             f"{len(report['trajectories'])} trajectories)", "",
             f"Model `{c['model']}`, {budget_words(c)}, batch {c['batch_size']}, one-cycle to lr "
             f"{c['lr']:g}, seeds {', '.join(map(str, c['seeds']))}; validation and probability cut on real "
             f"training trajectories {', '.join(c['val_trajectories'])}. `… cut`: the arm's output with the cut "
             "its run chose on validation; otherwise raw sigmoids scored as published.", ""]
    if not report.get("complete", True):
        lines += [f"**Partial report**: {len(report['arms'])} arms finished, {len(report['pending'])} pending "
                  f"({', '.join(report['pending'])}); rerun the same command to go on.", ""]
    lines += ["| method | real share | samples | train min | Chamfer median [m] | MHD median [m] |",
              "|---|---:|---:|---:|---:|---:|"]
    arms = {a["name"]: a for a in report["arms"]}
    for name, s in report["methods"].items():
        arm = arms.get(name) or arms.get(name.replace(CUT, "", 1))
        share = f"{arm['real_share'] * 100:.1f} %" if arm else "–"
        samples = str(arm["samples"]) if arm else "–"
        minutes = f"{arm['train_minutes']:.1f}" if arm else "–"
        lines.append(f"| {name} | {share} | {samples} | {minutes} | {s['chamfer_median_m']:.3f} | "
                     f"{s['mhd_median_m']:.3f} |")
    if report["gains"]:
        lines += ["", "Gain of sim2real over real-only at the same real fraction (positive = better): difference of "
                  "medians (seeds averaged), and the mean per-frame paired difference (seeds averaged per frame) "
                  "with its 95 % bootstrap interval over test trajectories (resolved = the interval excludes 0):", "",
                  "| arm | vs | seeds | Chamfer gain [m] | Chamfer gain [%] | MHD gain [m] | MHD gain [%] | "
                  "Chamfer paired [m] (95 % CI) | MHD paired [m] (95 % CI) |",
                  "|---|---|---:|---:|---:|---:|---:|---|---|"]
        for g in report["gains"]:
            paired = [_interval(g, m) if f"{m}_paired_gain_m" in g else "–" for m in ("chamfer", "mhd")]
            lines.append(f"| {g['arm']} | {g['against']} | {g.get('seeds', 1)} | {g['chamfer_gain_m']:+.3f} | "
                         f"{g['chamfer_gain_pct']:+.1f} | {g['mhd_gain_m']:+.3f} | {g['mhd_gain_pct']:+.1f} | "
                         f"{paired[0]} | {paired[1]} |")
        lines += [""] + [f"- {verdict(g)}" for g in report["gains"]]
    if report.get("convergence"):
        lines += ["", "Convergence of the budgets: each doubling run against the same seed at the normal budget "
                  "(change > 0: the longer budget is better), beside the seed-to-seed range of that arm's "
                  "medians:", "",
                  "| run | vs | Chamfer change [m] | seed range [m] | MHD change [m] | seed range [m] | converged |",
                  "|---|---|---:|---:|---:|---:|---|"]
        for v in report["convergence"]:
            ranges = [f"{v[f'{m}_seed_range_m']:.3f}" if v[f"{m}_seed_range_m"] is not None else "–"
                      for m in ("chamfer", "mhd")]
            verdict_text = {True: "yes", False: "no", None: "– (one seed)"}[v["converged"]]
            lines.append(f"| {v['arm']} | {v['against']} | {v['chamfer_change_m']:+.3f} | {ranges[0]} | "
                         f"{v['mhd_change_m']:+.3f} | {ranges[1]} | {verdict_text} |")
    if report.get("savings"):
        lines += ["", "Real-data saving factor: the real fraction with pretraining that matches real-only at a "
                  "reference fraction (medians, seeds averaged per frame, interpolated in log fraction; 95 % "
                  "interval over test walks):", ""]
        lines += [f"- {s['synthetic']}, {s['output']} outputs: {describe(s)}" for s in report["savings"]]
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
