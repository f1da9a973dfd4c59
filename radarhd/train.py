"""Training of RadarHD U-Nets: from scratch, from another run (``init``, the fine-tuning entry
point), or resumed; CPU, one CUDA GPU with mixed precision, or several through ``torchrun``.

Output folder: ``config.json`` (the resolved config and seed), ``loss.csv``, ``last.pt``
(every epoch, on budget exhaustion and on Ctrl-C or SIGTERM), ``best.pt`` (lowest validation
loss) and ``summary.json``. Checkpoints hold only tensors and plain Python values, so
``torch.load(path, weights_only=True)`` reads them; ``load_checkpoint`` also reads the original
code's ``<epoch>.pt_gen``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, field_validator

from radarcore.data import (
    DatasetError,
    HistorySamples,
    InMemorySamples,
    RadarHDDataset,
    parse_stretch,
    split_trajectories,
)
from radarhd.losses import BCE_WEIGHT, DICE_WEIGHT, radarhd_loss
from radarhd.models import RadarHDUNet, UNetConfig, build_model, cpu_supports_bf16, model_config, note_fp32_fallback
from radarhd.predict import choose_probability_cut
from radarhd.zoo import weights_file


class TrainConfig(BaseModel):
    """Everything that decides a training run; written to ``config.json`` beside the results."""

    model_config = ConfigDict(extra="forbid", protected_namespaces=())

    data: list[str] = Field(min_length=1, description="dataset roots (folders or tars)")
    trajectories: list[str] | None = Field(None, description="training trajectories or stretches of them, "
                                                             "TRAJ:START-STOP in frames (None: all but validation)")
    val_trajectories: list[str] | None = None
    val_count: int = Field(0, ge=0, description="trajectories held out for validation when val_trajectories is unset")
    val_every: int = Field(5, ge=1, description="validate on every n-th validation frame")
    model: str = "unet1"
    width: int | None = None
    head_width: int | None = None
    head_convs: int | None = None
    history: int | None = None
    epochs: int = Field(120, ge=1)
    max_samples: int | None = Field(None, ge=1, description="stop after this many training samples")
    max_minutes: float | None = Field(None, gt=0, description="stop after this much wall time [min]")
    batch_size: int = Field(6, ge=1)
    lr: float = Field(1e-4, gt=0)
    weight_decay: float = Field(5e-4, ge=0)
    bce_weight: float = BCE_WEIGHT
    dice_weight: float = DICE_WEIGHT
    every: int = Field(1, ge=1, description="use every n-th frame of each trajectory as a sample")
    seed: int = 0
    workers: int = Field(0, ge=0)
    device: str = "auto"
    amp: bool = Field(True, description="mixed precision: bf16 autocast on CPUs with AVX-512-BF16 / AMX, "
                                        "bf16 or fp16 on CUDA; fp32 elsewhere")
    channels_last: bool = Field(True, description="NHWC memory layout for the network (faster convolutions)")
    in_memory: bool = Field(True, description="decode the training samples once and hold them as uint8")
    schedule: Literal["auto", "onecycle", "constant"] = Field(
        "auto", description="learning rate: onecycle (warm up to lr over 30 %, cosine down to lr/1e4) over the "
                            "sample budget; constant; auto = onecycle when max_samples is set")
    init: str | None = Field(None, description="checkpoint to start from (weights only)")
    pretrain_data: list[str] | None = Field(None, description="stage 1 (e.g. synthetic) datasets, all their "
                                                              "trajectories; the run then fine-tunes on data")
    pretrain_samples: int | None = Field(None, ge=1, description="stage 1 budget in samples")
    pretrain_minutes: float | None = Field(None, gt=0, description="stage 1 budget in wall time [min]")
    pretrain_lr: float | None = Field(None, gt=0, description="stage 1 learning rate (default: lr)")
    out: str = "runs/train"

    @field_validator("device")
    @classmethod
    def _device(cls, v: str) -> str:
        if v not in ("auto", "cpu", "cuda") and not v.startswith("cuda:"):
            raise ValueError("device must be auto, cpu, cuda or cuda:N")
        return v

    def pretrain_stage(self) -> TrainConfig:
        """The stage 1 run of a two-stage config: pretrain data, budget and lr, into ``out/pretrain``."""
        if not self.pretrain_data:
            raise ValueError("no pretrain_data: this is a one-stage run")
        if self.init:
            raise ValueError("pretrain_data and init both given: pretrain from scratch, or fine-tune from init")
        if not (self.pretrain_samples or self.pretrain_minutes):
            raise ValueError("pretraining needs a budget: pretrain_samples and/or pretrain_minutes")
        return self.model_copy(update={
            "data": self.pretrain_data, "trajectories": None, "val_trajectories": None, "val_count": 0,
            "max_samples": self.pretrain_samples, "max_minutes": self.pretrain_minutes,
            "lr": self.pretrain_lr or self.lr, "pretrain_data": None, "pretrain_samples": None,
            "pretrain_minutes": None, "pretrain_lr": None, "out": str(Path(self.out) / "pretrain")})

    def unet(self) -> UNetConfig:
        return model_config(self.model, width=self.width, head_width=self.head_width,
                            head_convs=self.head_convs, history=self.history)


@dataclass
class Distributed:
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0


def _setup_distributed() -> Distributed:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Distributed()
    import torch.distributed as dist

    backend = "nccl" if torch.cuda.is_available() else "gloo"
    dist.init_process_group(backend)
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if torch.cuda.is_available():
        torch.cuda.set_device(local)
    return Distributed(rank=dist.get_rank(), world=dist.get_world_size(), local_rank=local)


def _device(config: TrainConfig, dist: Distributed) -> torch.device:
    if config.device == "auto":
        return torch.device(f"cuda:{dist.local_rank}" if torch.cuda.is_available() else "cpu")
    if config.device.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError("--device cuda asked for, but PyTorch sees no CUDA GPU")
    return torch.device(config.device)


def save_checkpoint(path: Path, model: RadarHDUNet, optimizer: torch.optim.Optimizer,
                    config: TrainConfig, state: dict) -> None:
    """Atomic save: model, optimiser, resolved configs and progress counters."""
    payload = {
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "optimizer": optimizer.state_dict(),
        "model_config": model.config.to_dict(),
        "train_config": config.model_dump(),
        **state,
    }
    tmp = path.with_name(path.name + ".part")
    torch.save(payload, tmp)
    tmp.replace(path)


#: the original's ``OutConv`` wrapper names the output layer ``outc.conv`` (conventions §9)
ORIGINAL_KEY_RENAMES = {"outc.conv.weight": "outc.weight", "outc.conv.bias": "outc.bias"}


def load_checkpoint(path: str | Path) -> dict:
    """A checkpoint of ``radarhd train`` (``last.pt`` / ``best.pt``) or of the original code
    (``<epoch>.pt_gen``, converted by ``from_original_checkpoint``) or a zoo folder of published
    weights (``weights/<name>``, see ``radarhd.zoo``), in this project's layout, with ``"path"``
    added for error messages."""
    path = weights_file(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a bad file
        raise ValueError(f"{path}: not a readable radarhd checkpoint ({exc})") from exc
    if isinstance(checkpoint, dict) and "model" not in checkpoint and "state_dict" in checkpoint:
        return from_original_checkpoint(checkpoint["state_dict"], path)
    if not isinstance(checkpoint, dict):
        raise ValueError(f"{path}: not a radarhd checkpoint (a {type(checkpoint).__name__}, not a dict); "
                         "give a last.pt / best.pt of radarhd train or an original <epoch>.pt_gen")
    missing = sorted({"model", "model_config"} - set(checkpoint))
    if missing:
        raise ValueError(f"{path}: not a radarhd checkpoint (no {', '.join(missing)}); give a last.pt / best.pt "
                         "of radarhd train or an original <epoch>.pt_gen")
    return checkpoint | {"path": str(path)}


def from_original_checkpoint(state_dict: dict, path: Path) -> dict:
    """The original's ``{'state_dict': ..., 'optimizer_state_dict': ...}`` (conventions §9) as a
    checkpoint of this project: UNet1 with the history and width its first convolution implies,
    the output layer's keys renamed, the epoch from the file name (``120.pt_gen`` → 120, else 0)."""
    weights = {ORIGINAL_KEY_RENAMES.get(k, k): v for k, v in state_dict.items()}
    first = weights.get("inc.double_conv.0.weight")
    if not isinstance(first, torch.Tensor) or first.dim() != 4:
        raise ValueError(f"{path}: a 'state_dict' without inc.double_conv.0.weight is not a RadarHD UNet1")
    try:
        config = UNetConfig(history=first.shape[1] - 1, width=first.shape[0])
    except ValueError as exc:
        raise ValueError(f"{path}: not a RadarHD UNet1 ({exc})") from exc
    stem = path.name.split(".", 1)[0]
    return {"model": weights, "model_config": config.to_dict(), "epoch": int(stem) if stem.isdigit() else 0,
            "path": str(path), "source_format": "original RadarHD <epoch>.pt_gen"}


def model_from_checkpoint(checkpoint: dict) -> RadarHDUNet:
    model = build_model(UNetConfig(**checkpoint["model_config"]))
    try:
        model.load_state_dict(checkpoint["model"])
    except RuntimeError as exc:
        detail = str(exc).splitlines()[1:2] or [str(exc)]
        raise ValueError(f"{checkpoint.get('path', 'checkpoint')}: its weights do not fit the model "
                         f"{checkpoint['model_config']} ({detail[0].strip()}); is it a RadarHD U-Net "
                         "checkpoint?") from exc
    return model


class TrainingInterrupted(KeyboardInterrupt):
    """SIGTERM during training: raised like Ctrl-C's ``KeyboardInterrupt`` so ``last.pt`` is saved."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """Turn SIGTERM (``kill``, schedulers, ``timeout``) into ``TrainingInterrupted`` while inside."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the save short
        raise TrainingInterrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _epoch_batches(n: int, batch_size: int, seed: int, epoch: int, dist: Distributed) -> list[np.ndarray]:
    """Shuffled batches of epoch ``epoch`` for this rank: deterministic, so a resumed run picks up
    exactly where it stopped."""
    order = np.random.default_rng([seed, epoch]).permutation(n)
    order = order[dist.rank::dist.world]
    return [order[i:i + batch_size] for i in range(0, len(order), batch_size)]


def choose_trajectories(dataset: RadarHDDataset, config: TrainConfig) -> tuple[list[str], list[str]]:
    """(train, validation) trajectories: the requested pool, less the held-out validation ones."""
    known = set(dataset.trajectories)
    stretched = [t for t in config.val_trajectories or () if parse_stretch(t)[1:] != (None, None)]
    if stretched:
        raise DatasetError(f"--val-trajs {', '.join(stretched)}: validation takes whole walks; give walk names")
    for option, trajs in (("--trajs", config.trajectories), ("--val-trajs", config.val_trajectories)):
        unknown = sorted({parse_stretch(t)[0] for t in trajs or ()} - known)
        if unknown:
            raise DatasetError(f"{option}: trajectories not in {', '.join(config.data)}: {', '.join(unknown)}")
    pool = config.trajectories or dataset.trajectories
    if config.val_trajectories:
        held = set(config.val_trajectories)
        both = [t for t in config.trajectories or () if parse_stretch(t)[0] in held]
        if both:
            raise DatasetError(f"--trajs and --val-trajs both name trajector{'ies' if len(both) > 1 else 'y'} "
                               f"{', '.join(both)}: a trajectory is either trained on or held out for validation, "
                               "not both; drop it from one of them")
        train_trajs = [t for t in pool if parse_stretch(t)[0] not in held]
        if not train_trajs:
            raise DatasetError(f"--val-trajs {','.join(config.val_trajectories)} holds out every trajectory of "
                               f"{', '.join(config.data)}; leave at least one for training (or give --trajs)")
        return train_trajs, [t for t in dataset.trajectories if t in held]
    return split_trajectories(pool, None, config.val_count, config.seed)


def finished_summary(out: str | Path) -> dict | None:
    """The ``summary.json`` of a finished run in ``out``, or None while it is unfinished."""
    path = Path(out) / "summary.json"
    return json.loads(path.read_text()) if path.exists() else None


def run_or_resume(config: TrainConfig, progress: bool = True) -> dict:
    """The summary of the run in ``config.out``: read when it has finished, else trained (resuming
    its ``last.pt`` when there is one). Reruns of a multi-run experiment go through here."""
    saved = Path(config.out) / "config.json"
    if saved.exists():
        before = json.loads(saved.read_text()).get("train", {})
        now = config.model_dump()
        differ = [f"{k}: {before[k]!r} there, {now[k]!r} now" for k in RUN_IDENTITY
                  if k in before and before[k] != now[k]]
        if differ:
            raise ValueError(f"{config.out} holds a run of other settings ({'; '.join(differ)}); remove the folder "
                             "to retrain it, or choose another out")
    done = finished_summary(config.out)
    if done is not None:
        return done
    return train(config, resume=(Path(config.out) / "last.pt").exists(), progress=progress)


#: the settings that make a run what it is: a rerun that asks for other values must not reuse it
RUN_IDENTITY = ("data", "trajectories", "val_trajectories", "model", "max_samples", "init", "seed", "lr",
                "batch_size", "pretrain_data", "pretrain_samples")


def train(config: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    """Run (or resume) a training run; returns the summary written to ``summary.json``.

    With ``pretrain_data`` the run has two stages (``train_two_stages``): pretraining into
    ``out/pretrain`` (skipped once its ``summary.json`` exists), then fine-tuning on ``data`` from
    its ``last.pt``."""
    last = Path(config.out) / "last.pt"
    if not resume and last.exists():
        raise FileExistsError(f"{config.out} already holds a run (last.pt); pass --resume to continue it "
                              "or choose another --out")
    if config.pretrain_data:
        return train_two_stages(config, resume, progress)
    return train_stage(config, resume, progress)


def train_two_stages(config: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    """Stage 1 (``config.pretrain_stage()``) into ``out/pretrain``, then stage 2 on ``data`` from
    stage 1's ``last.pt``; ``config.json`` of stage 2 records the two-stage config as given."""
    stage1 = config.pretrain_stage()
    pre_out = Path(stage1.out)
    if finished_summary(pre_out) is None and (pre_out / "last.pt").exists() and not resume:
        raise FileExistsError(f"{pre_out} holds an unfinished pretraining run; pass --resume")
    stages = {"pretrain": run_or_resume(stage1, progress) | {"data": stage1.data}}
    stage2 = config.model_copy(update={"init": str(pre_out / "last.pt"), "pretrain_data": None})
    return train_stage(stage2, resume and (Path(config.out) / "last.pt").exists(), progress,
                       requested=config, stages=stages)


def train_stage(config: TrainConfig, resume: bool = False, progress: bool = True,
                requested: TrainConfig | None = None, stages: dict | None = None) -> dict:
    """One training run: ``setup`` → ``fit`` (``validate`` and ``checkpoint`` every epoch) →
    ``summary.json``. ``requested`` is the config written to ``config.json`` (default: ``config``),
    ``stages`` the summaries of earlier stages."""
    last = Path(config.out) / "last.pt"
    if resume and not last.exists():
        raise FileNotFoundError(f"--resume: no {last} to resume from")
    run = setup(config, resume)
    if run.dist.main:
        write_run_config(run, requested or config, stages)
    stop_reason = fit(run, resume, progress)
    cuts = choose_cuts(run) if run.dist.main else {}
    summary = {
        "stop_reason": stop_reason,
        "epochs_completed": run.state.epoch,
        "samples_seen": run.state.samples_seen,
        "steps": run.state.step,
        "elapsed_min": run.clock.elapsed() / 60,
        "samples_per_s": (run.state.samples_seen - run.clock.samples_at_start) / max(run.clock.this_run(), 1e-9),
        "best_val_loss": None if math.isinf(run.state.best_val_loss) else run.state.best_val_loss,
        "device": str(run.device),
        "world_size": run.dist.world,
        "checkpoint": str(last),
        "probability_cut": cuts,
        "stages": stages,
    }
    if run.dist.main:
        (run.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if run.dist.world > 1:
        torch.distributed.destroy_process_group()
    return summary


def choose_cuts(run: TrainingRun) -> dict:
    """The probability cut of ``last.pt`` and ``best.pt``, chosen on the validation trajectories
    (``predict.choose_probability_cut``) and stored in the checkpoint, which ``predict`` then applies.
    Without validation trajectories no cut is chosen (predictions stay the raw sigmoid)."""
    if not run.val_samples:
        return {}
    chosen, by_step = {}, {}
    for name in ("last.pt", "best.pt"):
        path = run.out / name
        if not path.exists():
            continue
        payload = torch.load(path, map_location="cpu", weights_only=True)
        if payload["step"] not in by_step:  # best.pt saved at the last step holds last.pt's weights: choose once
            model = build_model(UNetConfig(**payload["model_config"]))
            model.load_state_dict(payload["model"])
            by_step[payload["step"]] = choose_probability_cut(model, run.val_samples.dataset, run.val_samples.index,
                                                              device=run.device)
        choice = by_step[payload["step"]]
        payload["probability_cut"], payload["probability_cut_choice"] = choice["probability_cut"], choice
        tmp = path.with_name(path.name + ".part")
        torch.save(payload, tmp)
        tmp.replace(path)
        chosen[name] = choice
    return chosen


@dataclass
class TrainState:
    """Progress counters, saved in every checkpoint (same keys) so a resumed run continues exactly."""

    epoch: int = 0
    batch_in_epoch: int = 0
    samples_seen: int = 0
    step: int = 0
    elapsed_s: float = 0.0  #: training wall time over all sessions [s]
    best_val_loss: float = math.inf


@dataclass
class Clock:
    """Wall time of a run over all its sessions, and of this session."""

    started: float  #: perf_counter() at the run's (virtual) start, earlier sessions included
    session_started: float
    samples_at_start: int  #: samples seen before this session

    @classmethod
    def resume(cls, state: TrainState) -> Clock:
        now = time.perf_counter()
        return cls(now - state.elapsed_s, now, state.samples_seen)

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def this_run(self) -> float:
        return time.perf_counter() - self.session_started


@dataclass
class TrainingRun:
    """What ``setup`` builds and the stages after it share."""

    config: TrainConfig
    out: Path
    dist: Distributed
    device: torch.device
    unet_config: UNetConfig
    train_trajectories: list[str]
    val_trajectories: list[str]
    train_samples: HistorySamples | InMemorySamples
    val_samples: HistorySamples | None
    model: RadarHDUNet
    net: torch.nn.Module  #: the model, or its DistributedDataParallel wrapper
    optimizer: torch.optim.Optimizer
    state: TrainState
    init_from: dict | None  #: the checkpoint the weights started from (``--init``), as config.json records it
    use_amp: bool
    amp_dtype: torch.dtype
    scaler: torch.amp.GradScaler
    clock: Clock | None = None


def setup(config: TrainConfig, resume: bool) -> TrainingRun:
    """Data, model, optimiser, and the state of ``last.pt`` (``resume``) or weights of ``init``."""
    out = Path(config.out)
    dist = _setup_distributed()
    device = _device(config, dist)
    torch.manual_seed(config.seed)

    unet_config = config.unet()
    dataset = RadarHDDataset.open(config.data)
    train_trajs, val_trajs = choose_trajectories(dataset, config)
    train_samples = HistorySamples(dataset, train_trajs, unet_config.history, config.every)
    val_samples = HistorySamples(dataset, val_trajs, unet_config.history, config.val_every) if val_trajs else None
    if len(train_samples) == 0:
        raise ValueError(f"no training samples: trajectories {train_trajs} have no frame >= {unet_config.history}")
    for traj in dict.fromkeys(parse_stretch(t)[0] for t in train_trajs + val_trajs):  # decode before workers fork
        dataset.radar_stack(traj)
    if config.in_memory:
        train_samples = InMemorySamples(train_samples)

    model = build_model(unet_config).to(device)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    state = TrainState()
    if resume:
        checkpoint = load_checkpoint(out / "last.pt")
        model.load_state_dict(checkpoint["model"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        for group in optimizer.param_groups:  # this run's options win, as config.json records them
            group["lr"], group["weight_decay"] = config.lr, config.weight_decay
        state = TrainState(**{f.name: checkpoint[f.name] for f in fields(TrainState)})
    saved = out / "config.json"
    init_from = json.loads(saved.read_text()).get("init_from") if resume and saved.exists() else None
    if config.init and not resume:
        checkpoint = load_checkpoint(config.init)
        source = checkpoint.get("source") or {}  # published weights keep their provenance there
        init_from = {"checkpoint": config.init,
                     "samples_seen": checkpoint.get("samples_seen", source.get("samples_seen")),
                     "train": checkpoint.get("train_config", source.get("train_config"))}
        if UNetConfig(**checkpoint["model_config"]) != unet_config:
            raise ValueError(f"--init {config.init}: its model {checkpoint['model_config']} differs "
                             f"from this run's {unet_config.to_dict()}")
        model.load_state_dict(checkpoint["model"])
    net: torch.nn.Module = model
    if dist.world > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[dist.local_rank] if device.type == "cuda" else None)

    use_amp = config.amp and (device.type == "cuda" or (device.type == "cpu" and cpu_supports_bf16()))
    if config.amp and device.type == "cpu" and not use_amp:
        note_fp32_fallback()
    amp_dtype = (torch.bfloat16 if device.type == "cpu" or (use_amp and torch.cuda.is_bf16_supported())
                 else torch.float16)
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp and amp_dtype == torch.float16)
    return TrainingRun(config, out, dist, device, unet_config, train_trajs, val_trajs, train_samples, val_samples,
                       model, net, optimizer, state, init_from, use_amp, amp_dtype, scaler)


def write_run_config(run: TrainingRun, requested: TrainConfig, stages: dict | None) -> None:
    """``config.json``: the config as requested, the model, the trajectories and the machine."""
    run.out.mkdir(parents=True, exist_ok=True)
    (run.out / "config.json").write_text(json.dumps(
        {"train": requested.model_dump(), "model": run.unet_config.to_dict(),
         "train_trajectories": run.train_trajectories, "val_trajectories": run.val_trajectories,
         "train_samples": len(run.train_samples), "init_from": run.init_from, "stages": stages,
         "world_size": run.dist.world, "device": str(run.device)}, indent=1, default=str) + "\n")


def fit(run: TrainingRun, resume: bool, progress: bool) -> str:
    """The training loop until the epochs or a budget (samples, wall time) run out; validates and
    checkpoints at every epoch's end and when a budget stops it, saves ``last.pt`` on Ctrl-C or
    SIGTERM and re-raises. Returns the stop reason: ``epochs``, ``max_samples`` or ``max_minutes``."""
    config, state, dist = run.config, run.state, run.dist
    log_path = run.out / "loss.csv"
    new_log = not log_path.exists() or not resume
    log_file = open(log_path, "w" if new_log else "a", newline="") if dist.main else None  # noqa: SIM115
    log = csv.writer(log_file) if log_file else None
    if log and new_log:
        log.writerow(["step", "epoch", "samples_seen", "train_loss", "val_loss", "elapsed_s"])
    board = _tensorboard(run.out) if dist.main else None

    budget_samples = config.max_samples or math.inf
    budget_s = config.max_minutes * 60 if config.max_minutes else math.inf
    total = min(budget_samples, config.epochs * len(run.train_samples))
    if config.max_minutes and not config.max_samples:
        total = None  # a wall-time budget: the sample count at the end is not known in advance
    run.clock = clock = Clock.resume(state)
    stop_reason = "epochs"
    schedule = config.schedule if config.schedule != "auto" else ("onecycle" if config.max_samples else "constant")
    total_steps = math.ceil(config.max_samples / (config.batch_size * dist.world)) if schedule == "onecycle" else None
    if schedule == "onecycle" and not config.max_samples:
        raise ValueError("schedule onecycle needs a sample budget (max_samples): it spans the whole run")

    bar = _progress_bar(progress and dist.main)
    task = bar.add_task("training", total=total, completed=state.samples_seen) if bar else None
    with _sigterm_interrupts():
        try:
            if bar:
                bar.start()
            while state.epoch < config.epochs and stop_reason == "epochs":
                batches = _epoch_batches(len(run.train_samples), config.batch_size, config.seed, state.epoch, dist)
                loader = _batches(run, batches[state.batch_in_epoch:])
                run.net.train()
                running, running_n = 0.0, 0
                for x, y in loader:
                    _set_learning_rate(run, total_steps)
                    loss = _step(run, x, y)
                    batch = len(x) * dist.world
                    state.samples_seen += batch
                    state.step += 1
                    state.batch_in_epoch += 1
                    running += loss * len(x)
                    running_n += len(x)
                    if bar:
                        bar.update(task, advance=batch, description=f"epoch {state.epoch + 1} loss {loss:.4f}")
                    if log and state.step % 10 == 0:
                        log.writerow([state.step, state.epoch, state.samples_seen,
                                      f"{running / running_n:.6f}", "", f"{clock.elapsed():.1f}"])
                        log_file.flush()
                        if board:
                            board.add_scalar("loss/train", running / running_n, state.samples_seen)
                            board.add_scalar("lr", run.optimizer.param_groups[0]["lr"], state.samples_seen)
                    if state.samples_seen >= budget_samples:
                        stop_reason = "max_samples"
                        break
                    if clock.elapsed() >= budget_s:
                        stop_reason = "max_minutes"
                        break
                if stop_reason == "epochs":
                    state.epoch += 1
                    state.batch_in_epoch = 0
                val_loss = validate(run)
                if board and val_loss is not None:
                    board.add_scalar("loss/validation", val_loss, state.samples_seen)
                    board.flush()
                if log:
                    log.writerow([state.step, state.epoch, state.samples_seen,
                                  f"{running / max(running_n, 1):.6f}",
                                  "" if val_loss is None else f"{val_loss:.6f}", f"{clock.elapsed():.1f}"])
                    log_file.flush()
                checkpoint(run, run.out / "last.pt")
                if val_loss is not None and val_loss < state.best_val_loss:
                    state.best_val_loss = val_loss
                    checkpoint(run, run.out / "best.pt")
        except KeyboardInterrupt:
            checkpoint(run, run.out / "last.pt")
            raise
        finally:
            if bar:
                bar.stop()
            if log_file:
                log_file.close()
            if board:
                board.close()
    return stop_reason


def _tensorboard(out: Path):
    """A TensorBoard writer into ``out/tensorboard`` beside ``loss.csv`` when the optional
    ``tensorboard`` package is installed (extra ``tensorboard``), else None."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=str(out / "tensorboard"))


def onecycle_lr(step: int, total_steps: int, peak_lr: float, warmup: float = 0.3, start_div: float = 25.0,
                final_div: float = 1e4) -> float:
    """One-cycle learning rate at ``step`` of ``total_steps``: cosine from peak/25 up to the peak over the first
    30 %, then cosine down to peak/1e4 (torch's ``OneCycleLR`` defaults), as a function of the step alone so a
    resumed run continues on the same curve."""
    up = max(1, round(warmup * total_steps))
    if step < up:
        low, high, t = peak_lr / start_div, peak_lr, step / up
    else:
        low, high, t = peak_lr / final_div, peak_lr, 1 - min(1.0, (step - up) / max(1, total_steps - up))
    return low + (high - low) * (1 - math.cos(math.pi * t)) / 2


def _set_learning_rate(run: TrainingRun, total_steps: int | None) -> None:
    if total_steps is None:
        return
    lr = onecycle_lr(run.state.step, total_steps, run.config.lr)
    for group in run.optimizer.param_groups:
        group["lr"] = lr


def _batches(run: TrainingRun, batches: list[np.ndarray]):
    """(x, y) tensors of the given index batches: straight from memory (uint8) or through a DataLoader."""
    if isinstance(run.train_samples, InMemorySamples):
        for batch in batches:
            x, y = run.train_samples.batch(batch)
            yield torch.from_numpy(x), torch.from_numpy(y)
        return
    yield from torch.utils.data.DataLoader(run.train_samples, batch_sampler=batches, num_workers=run.config.workers,
                                           multiprocessing_context="fork" if run.config.workers else None)


def _as_input(x: torch.Tensor, run: TrainingRun) -> torch.Tensor:
    """A batch on the device as the network takes it: float in [0, 1] (uint8 / 255), NHWC if asked."""
    x = x.to(run.device, non_blocking=True)
    if x.dtype == torch.uint8:
        x = x.float().div_(255.0)
    return x.contiguous(memory_format=torch.channels_last) if run.config.channels_last else x


def _step(run: TrainingRun, x: torch.Tensor, y: torch.Tensor) -> float:
    """One optimiser step on a batch; returns its loss."""
    x, y = _as_input(x, run), y.to(run.device, non_blocking=True)
    with torch.autocast(run.device.type, dtype=run.amp_dtype, enabled=run.use_amp):
        logits = run.net(x)
    loss = radarhd_loss(logits, y, run.config.bce_weight, run.config.dice_weight)
    run.optimizer.zero_grad(set_to_none=True)
    run.scaler.scale(loss).backward()
    run.scaler.step(run.optimizer)
    run.scaler.update()
    return float(loss.detach())


def validate(run: TrainingRun) -> float | None:
    """Mean validation loss (None without validation trajectories)."""
    if not run.val_samples:
        return None
    return evaluate_loss(run.model, run.val_samples, run.device, run.config, run.use_amp, run.amp_dtype)


def checkpoint(run: TrainingRun, path: Path) -> None:
    """Save the run to ``path`` (rank 0 only), with the wall time so far."""
    if run.dist.main:
        run.state.elapsed_s = run.clock.elapsed()
        save_checkpoint(path, run.model, run.optimizer, run.config, asdict(run.state))


@torch.no_grad()
def evaluate_loss(model: RadarHDUNet, samples: HistorySamples, device: torch.device, config: TrainConfig,
                  use_amp: bool, amp_dtype: torch.dtype) -> float:
    """Mean loss over ``samples`` (validation), model in eval mode."""
    model.eval()
    total, n = 0.0, 0
    loader = torch.utils.data.DataLoader(samples, batch_size=config.batch_size, shuffle=False)
    for x, y in loader:
        x, y = x.to(device), y.to(device)
        with torch.autocast(device.type, dtype=amp_dtype, enabled=use_amp):
            logits = model(x)
        total += float(radarhd_loss(logits, y, config.bce_weight, config.dice_weight)) * len(x)
        n += len(x)
    model.train()
    return total / max(n, 1)


def _progress_bar(enabled: bool):
    if not enabled:
        return None
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("samples"), TimeElapsedColumn(), TimeRemainingColumn())
