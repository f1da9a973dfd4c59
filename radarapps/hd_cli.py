"""``radarhd``: train, predict, evaluate and CFAR on RadarHD data (real or synthetic).

Distances are in metres, CFAR thresholds in dB, budgets in samples or minutes.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Annotated

import typer

from radarapps.cli_support import CommandApp
from radarcore.cfar import DEFAULT_THRESHOLDS_DB
from radarcore.data import DEFAULT_HISTORY
from radarcore.errors import CommandError, check_output_dir, check_output_file
from radarcore.paths import DEFAULT_REAL_TEST, DEFAULT_REAL_TRAIN

PROGRAM = "radarhd"
app = CommandApp(program=PROGRAM, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                 help=__doc__)

_EVAL = "Frames"
_CFAR = "CFAR"
_OUT = "Outputs"


def _load_model(ckpt: Path | None):
    """The model of a checkpoint (None without one)."""
    if ckpt is None:
        return None
    from radarhd.train import load_checkpoint, model_from_checkpoint

    return model_from_checkpoint(load_checkpoint(ckpt))


def _parse_list(text: str | None) -> list[str] | None:
    if text is None or text.strip() == "":
        return None
    return [t.strip() for t in text.split(",") if t.strip()]


def _parse_thresholds(text: str) -> list[float]:
    """``1..8`` (step 1), ``1,3,5`` or ``none``."""
    text = text.strip()
    if text.lower() in ("", "none"):
        return []
    try:
        if ".." in text:
            lo, hi = (float(v) for v in text.split(".."))
        else:
            return [float(v) for v in text.split(",")]
    except ValueError:
        raise CommandError(f"--thresholds {text!r}: expected 'LO..HI', a comma-separated list of dB or 'none'") \
            from None
    if hi < lo:
        raise CommandError(f"--thresholds {text!r}: an empty range ({lo:g} dB > {hi:g} dB); write it low to high, "
                           f"e.g. '{hi:g}..{lo:g}', or 'none' for no CFAR")
    return [float(v) for v in range(int(lo), int(hi) + 1)]


def _thresholds_text(thresholds) -> str:
    """``1..8`` for a run of whole dB, else a list: how ``--thresholds`` writes ``thresholds``."""
    values = [float(t) for t in thresholds]
    if values and values == [float(v) for v in range(int(values[0]), int(values[0]) + len(values))]:
        return f"{values[0]:g}..{values[-1]:g}"
    return ",".join(f"{v:g}" for v in values)


def _check_report_paths(out_json: Path | None, option: str = "--json", examples: bool = False) -> None:
    """Every file a report at ``out_json`` writes (the JSON, CSV and CDF plot, and with
    ``examples`` the example frames picture) can be written: checked before any scoring."""
    from radarhd.report import examples_path, report_paths

    if out_json is None:
        return
    check_output_file(out_json, option)
    written = report_paths(out_json)
    for path in written[1:] + ([examples_path(written[-1])] if examples else []):
        check_output_file(path, option, beside=out_json)


def _given(context: typer.Context, *names: str) -> list[str]:
    """Which of these parameters of the running command the user gave (not left at their default)."""
    return [n for n in names if context.get_parameter_source(n).name not in ("DEFAULT", "DEFAULT_MAP")]


def _read_config_file(path: Path, model: type) -> dict:
    """The fields of a TOML config file for the pydantic ``model``; an unknown key is an error that
    names it and the file."""
    import tomllib

    try:
        fields = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CommandError(f"--config {path}: not valid TOML ({exc})") from None
    unknown = [key for key in fields if key not in model.model_fields]
    if unknown:
        raise CommandError(f"--config {path}: unknown key{'s' if len(unknown) > 1 else ''} "
                           f"{', '.join(map(repr, unknown))}; {model.__name__} has {', '.join(model.model_fields)}")
    return fields


def _resolve_config(model: type, config_file: Path | None, options: dict, what: str, base: dict | None = None):
    """``model`` from ``base`` (e.g. the fields of the run being resumed), overridden by the config
    file's fields, overridden by the ``options`` given on the command line; a validation error
    names the field (and the file)."""
    from pydantic import ValidationError

    fields = {**(base or {}), **(_read_config_file(config_file, model) if config_file else {}), **options}
    try:
        return model(**fields)
    except ValidationError as exc:
        where = f" (--config {config_file} and the command line)" if config_file else ""
        raise CommandError(f"invalid {what}{where}: {exc}") from None


ConfigOpt = Annotated[Path | None, typer.Option(
    "--config", help="TOML file of the config's fields (keys as in the config.json it writes); options given "
                     "on the command line override it", exists=True, dir_okay=False)]
DataOpt = Annotated[list[Path], typer.Option("--data", help="dataset root: folder (radar/, lidar/) or "
                                                            "tar(s); repeat to combine", exists=True)]
EveryOpt = Annotated[int, typer.Option(min=1, help="evaluate every n-th frame from --start", rich_help_panel=_EVAL)]
StartOpt = Annotated[int, typer.Option(min=0, help=f"first frame index (the model needs {DEFAULT_HISTORY} earlier "
                                                   "frames)", rich_help_panel=_EVAL)]
TrajOpt = Annotated[str | None, typer.Option("--trajs", help="comma-separated trajectories (default: all)",
                                             rich_help_panel=_EVAL)]
WorkersOpt = Annotated[int, typer.Option(min=1, help="processes")]
JsonOpt = Annotated[Path | None, typer.Option("--json", help="summary JSON; the per-frame CSV and CDF "
                                                           "plot go beside it", rich_help_panel=_OUT)]
_DEFAULT_THRESHOLDS = _thresholds_text(DEFAULT_THRESHOLDS_DB)  #: "1..8", as --thresholds writes it


@app.command("eval")
def eval_command(
    data: DataOpt,
    pred: Annotated[list[str], typer.Option(help="[NAME=]folder or tar of <epoch>_<traj>_<frame>_pred.png; "
                                                 "repeatable")] = [],  # noqa: B006
    thresholds: Annotated[str, typer.Option(help="CFAR thresholds [dB] to add as baselines: 'LO..HI', list "
                                                 "or 'none'", rich_help_panel=_CFAR)] = "none",
    every: EveryOpt = 1,
    start: StartOpt = DEFAULT_HISTORY,
    trajs: TrajOpt = None,
    out_json: JsonOpt = None,
    epoch: Annotated[int | None, typer.Option(min=0, help="score the predictions of this epoch (needed when a "
                                                          "--pred folder holds several)")] = None,
    workers: WorkersOpt = 2,
) -> None:
    """Score predictions (and optionally CFAR) with the published metric: polar → Cartesian,
    threshold, Chamfer and modified Hausdorff distance [m]; medians over frames. Frames that a
    prediction set lacks are reported and left out of every method's score."""
    from radarhd.evaluate import run_evaluation

    values = _parse_thresholds(thresholds)
    _check_report_paths(out_json, examples=bool(pred))
    run_evaluation(data, pred, values, every, start, out_json, workers, trajs=_parse_list(trajs), epoch=epoch)


@app.command("cfar")
def cfar_command(
    data: DataOpt,
    thresholds: Annotated[str, typer.Option(help="thresholds [dB] above the training-cell mean: "
                                                 "'LO..HI' (step 1), list", rich_help_panel=_CFAR)]
    = _DEFAULT_THRESHOLDS,
    guard_range: Annotated[int, typer.Option(min=0, help="guard cells each side in range",
                                             rich_help_panel=_CFAR)] = 2,
    guard_azimuth: Annotated[int, typer.Option(min=0, help="guard cells each side in azimuth",
                                               rich_help_panel=_CFAR)] = 1,
    train_range: Annotated[int, typer.Option(min=0, help="training cells beyond the guard, each side, "
                                                         "in range", rich_help_panel=_CFAR)] = 4,
    train_azimuth: Annotated[int, typer.Option(min=0, help="training cells beyond the guard, each side, "
                                                           "in azimuth", rich_help_panel=_CFAR)] = 2,
    every: EveryOpt = 10,
    start: StartOpt = DEFAULT_HISTORY,
    trajs: TrajOpt = None,
    out_json: JsonOpt = None,
    write_images: Annotated[Path | None, typer.Option(help="also write CFAR images (256 × 512, 0/255) "
                                                           "here, named <threshold>_<traj>_<frame>_pred.png",
                                                      rich_help_panel=_OUT)] = None,
    workers: WorkersOpt = 2,
) -> None:
    """2-D cell-averaging CFAR on the radar images, evaluated with the same metric as a network."""
    from radarcore.cfar import CfarWindow
    from radarhd.evaluate import run_evaluation

    window = CfarWindow(guard_range, guard_azimuth, train_range, train_azimuth)
    values = _parse_thresholds(thresholds)
    if not values:
        raise CommandError("--thresholds: give at least one threshold")
    _check_report_paths(out_json)
    if write_images:
        check_output_dir(write_images, "--write-images")
    run_evaluation(data, [], values, every, start, out_json, workers, window=window,
                   trajs=_parse_list(trajs), title="CFAR (cell averaging)")
    if write_images:
        _write_cfar_images(data, _parse_list(trajs), start, every, values, window, write_images)


def _write_cfar_images(data: list[Path], trajs: list[str] | None, start: int, every: int, thresholds: list[float],
                       window, out: Path) -> None:
    from radarcore.cfar import cfar_radar_image, detections_to_lidar_image
    from radarcore.data import RadarHDDataset, prediction_filename, write_png
    from radarhd.evaluate import _progress, select_frames

    dataset = RadarHDDataset.open(data, trajectories=trajs)
    frames = select_frames(dataset, start=start, every=every)
    bar, task = _progress(len(frames), "writing CFAR images")
    with bar:
        for traj, frame in frames:
            images = detections_to_lidar_image(cfar_radar_image(dataset.radar(traj, frame), thresholds, window))
            for threshold, image in zip(thresholds, images, strict=True):
                write_png(out / f"{threshold:g}dB" / prediction_filename(int(threshold), traj, frame), image)
            bar.update(task, advance=1)


#: ``radarhd train`` options → TrainConfig fields (the rest keep their names)
_TRAIN_FIELDS = {"trajs": "trajectories", "val_trajs": "val_trajectories"}


def _resumed_run_fields(config_file: Path | None, options: dict) -> dict:
    """The TrainConfig fields of the run that ``--resume`` continues, as its ``OUT/config.json``
    records them (the options given, on the command line or in --config, then override them). A
    run without that file can only be resumed with its --data (and other options) given again."""
    from radarhd.train import TrainConfig

    given = {**(_read_config_file(config_file, TrainConfig) if config_file else {}), **options}
    out = Path(given.get("out") or TrainConfig.model_fields["out"].default)
    check_output_dir(out, "--out")
    saved = out / "config.json"
    try:
        recorded = json.loads(saved.read_text())["train"]
        if not isinstance(recorded, dict):
            raise TypeError(recorded)
    except FileNotFoundError:
        if "data" in given:
            return {}
        raise CommandError(f"--resume needs the run's --data: {saved}, which records it, does not exist; check "
                           "--out, or give --data and the run's other options again") from None
    except (OSError, ValueError, KeyError, TypeError):
        if "data" in given:
            return {}
        raise CommandError(f"--resume needs the run's --data: {saved} is not the config.json of a radarhd train "
                           "run; give --data and the run's other options again") from None
    typer.echo(f"resuming {out}: options not given are those recorded in {saved}", err=True)
    return {key: value for key, value in recorded.items() if key in TrainConfig.model_fields} | {"out": str(out)}


@app.command("train")
def train_command(
    context: typer.Context,
    config_file: ConfigOpt = None,
    data: Annotated[list[Path] | None, typer.Option("--data", help="dataset root: folder (radar/, lidar/) or "
                                                                   "tar(s); repeat to combine", exists=True,
                                                    rich_help_panel="Data")] = None,
    out: Annotated[Path | None, typer.Option(help="run folder: config.json, loss.csv, last.pt, best.pt")] = None,
    model: Annotated[str | None, typer.Option(help="preset: unet1 (published, 54.5 GFLOP/frame), half, cpu "
                                                   "(2.5 GFLOP), tiny", rich_help_panel="Model")] = None,
    width: Annotated[int | None, typer.Option(help="override: first-block channels", rich_help_panel="Model")] = None,
    head_width: Annotated[int | None, typer.Option(help="override: width-upsampling channels",
                                                   rich_help_panel="Model")] = None,
    head_convs: Annotated[int | None, typer.Option(help="override: convs per width-upsampling block (1, 2)",
                                                   rich_help_panel="Model")] = None,
    history: Annotated[int | None, typer.Option(help="override: earlier radar frames per sample "
                                                     f"(unet1: {DEFAULT_HISTORY})", rich_help_panel="Model")] = None,
    trajs: Annotated[str | None, typer.Option("--trajs", help="training trajectories, comma-separated; "
                                              "TRAJ:START-STOP trains on frames START <= f < STOP of one (samples "
                                              "wholly inside it, history included), e.g. 112,126:0-300 (default: all)",
                                              rich_help_panel="Data")] = None,
    val_trajs: Annotated[str | None, typer.Option("--val-trajs", help="held-out validation trajectories",
                                                  rich_help_panel="Data")] = None,
    val_count: Annotated[int | None, typer.Option(min=0, help="hold out this many random trajectories when "
                                                              "--val-trajs is unset", rich_help_panel="Data")] = None,
    every: Annotated[int | None, typer.Option(min=1, help="use every n-th frame as a sample",
                                              rich_help_panel="Data")] = None,
    val_every: Annotated[int | None, typer.Option(min=1, help="validate on every n-th validation frame",
                                                  rich_help_panel="Data")] = None,
    epochs: Annotated[int | None, typer.Option(min=1, rich_help_panel="Budget")] = None,
    max_samples: Annotated[int | None, typer.Option(min=1, help="stop after this many samples",
                                                    rich_help_panel="Budget")] = None,
    max_minutes: Annotated[float | None, typer.Option(min=0.01, help="stop after this wall time [min]",
                                                      rich_help_panel="Budget")] = None,
    batch_size: Annotated[int | None, typer.Option(min=1, rich_help_panel="Optimiser")] = None,
    lr: Annotated[float | None, typer.Option(help="Adam learning rate", rich_help_panel="Optimiser")] = None,
    weight_decay: Annotated[float | None, typer.Option(rich_help_panel="Optimiser")] = None,
    seed: Annotated[int | None, typer.Option()] = None,
    workers: Annotated[int | None, typer.Option(min=0, help="DataLoader worker processes")] = None,
    device: Annotated[str | None, typer.Option(help="auto, cpu, cuda, cuda:N")] = None,
    amp: Annotated[bool | None, typer.Option("--amp/--no-amp", help="mixed precision on CUDA")] = None,
    init: Annotated[Path | None, typer.Option(help="start from this checkpoint's weights (fine-tuning; a "
                                                   "checkpoint or published weights/<name>)", exists=True)] = None,
    pretrain_data: Annotated[list[Path] | None, typer.Option(
        help="two stages in one run: pretrain on these datasets (e.g. synthetic, all trajectories) into "
             "OUT/pretrain, then fine-tune on --data (repeatable)", exists=True,
        rich_help_panel="Pretraining")] = None,
    pretrain_samples: Annotated[int | None, typer.Option(min=1, help="stage 1 budget [samples]",
                                                         rich_help_panel="Pretraining")] = None,
    pretrain_minutes: Annotated[float | None, typer.Option(min=0.01, help="stage 1 budget [min]",
                                                           rich_help_panel="Pretraining")] = None,
    pretrain_lr: Annotated[float | None, typer.Option(help="stage 1 learning rate (default: --lr)",
                                                      rich_help_panel="Pretraining")] = None,
    resume: Annotated[bool, typer.Option(help="continue the run in --out from last.pt, with the options its "
                                              "config.json records (--data included); options given override "
                                              "them")] = False,
) -> None:
    """Train a RadarHD U-Net: 0.9·BCE + 0.1·Dice, Adam. Synthetic and real data go through the same
    reader; sim-to-real is --pretrain-data SYN … --data REAL, or two runs joined by --init.
    Options left out take their value from --config, else TrainConfig's default (radarhd/train.py);
    OUT/config.json records the resolved config.
    Multi-GPU: ``torchrun --nproc_per_node N -m radarapps.hd_cli train ...``."""
    from radarhd.train import TrainConfig, train

    values = dict(data=[str(p) for p in data or ()], out=str(out), model=model, width=width, head_width=head_width,
                  head_convs=head_convs, history=history, trajs=_parse_list(trajs), val_trajs=_parse_list(val_trajs),
                  val_count=val_count, every=every, val_every=val_every, epochs=epochs, max_samples=max_samples,
                  max_minutes=max_minutes, batch_size=batch_size, lr=lr, weight_decay=weight_decay, seed=seed,
                  workers=workers, device=device, amp=amp, init=str(init),
                  pretrain_data=[str(p) for p in pretrain_data or ()], pretrain_samples=pretrain_samples,
                  pretrain_minutes=pretrain_minutes, pretrain_lr=pretrain_lr)
    options = {_TRAIN_FIELDS.get(name, name): values[name] for name in _given(context, *values)}
    recorded = _resumed_run_fields(config_file, options) if resume else None
    config = _resolve_config(TrainConfig, config_file, options, "training options", base=recorded)
    check_output_dir(Path(config.out), "--out")
    config.unet()
    try:
        summary = train(config, resume=resume)
    except RuntimeError as exc:  # torch's CUDA / DDP failures, --device cuda without a GPU: one line, as always
        raise CommandError(str(exc)) from exc
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (radarhd.train.TrainingInterrupted)
        signum = getattr(exc, "signum", signal.SIGINT)
        typer.secho(f"interrupted ({signal.Signals(signum).name}): progress saved in {Path(config.out) / 'last.pt'}; "
                    "continue with --resume", err=True)
        raise typer.Exit(128 + signum) from None
    if int(os.environ.get("RANK", "0")) == 0:  # one summary under torchrun
        typer.echo(json.dumps(summary, indent=1))


@app.command("predict")
def predict_command(
    ckpt: Annotated[Path, typer.Option(help="checkpoint (last.pt / best.pt, an original <epoch>.pt_gen) or "
                                            "published weights (weights/<name>)", exists=True)],
    data: DataOpt,
    out: Annotated[Path, typer.Option(help="folder for <epoch>_<traj>_<frame>_pred.png")],
    every: Annotated[int, typer.Option(min=1, help=f"predict every n-th frame from frame {DEFAULT_HISTORY}")] = 1,
    trajs: TrajOpt = None,
    batch_size: Annotated[int, typer.Option(min=1)] = 8,
    device: Annotated[str, typer.Option(help="cpu, cuda, auto")] = "auto",
    overwrite: Annotated[bool, typer.Option(help="replace the folder's predictions: rewrite existing PNGs and "
                                                 "delete those this run does not write (default: resume a run "
                                                 "of the same checkpoint, refuse another's)")] = False,
    raw: Annotated[bool, typer.Option(help="write the raw sigmoid × 255 as the original, ignoring the "
                                           "probability cut the run chose on its validation trajectories")] = False,
    fp32: Annotated[bool, typer.Option(help="fp32 throughout (default on CPUs with native bf16: bf16 autocast + "
                                            "channels_last, ~3x faster, outputs within a few of 255 levels)")]
    = False,
) -> None:
    """Write predictions as PNG in the original naming (sigmoid × 255, 256 × 512), pixels at or
    below the checkpoint's probability cut (chosen on validation by radarhd train) cleared unless
    --raw. Takes a checkpoint of radarhd train, the original's <epoch>.pt_gen or published weights
    (weights/<name>, radarhd publish); OUT/predict.json
    records which, the cut and the precision."""
    import torch

    from radarcore.data import RadarHDDataset, prediction_filename, sample_frames
    from radarhd.evaluate import _progress
    from radarhd.predict import PredictionSource, predict_dataset, prepare_output, use_fast_inference
    from radarhd.train import load_checkpoint, model_from_checkpoint
    from radarhd.zoo import weights_file

    check_output_dir(out, "--out")
    checkpoint = load_checkpoint(ckpt)
    model = model_from_checkpoint(checkpoint)
    dataset = RadarHDDataset.open(data, trajectories=_parse_list(trajs))
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    epoch = int(checkpoint["epoch"])
    keys = sample_frames(dataset, _parse_list(trajs), model.config.history, every)
    cut = None if raw else checkpoint.get("probability_cut")
    fast = use_fast_inference(device, False if fp32 else None)
    source = PredictionSource.of(weights_file(ckpt), epoch, data=[str(p) for p in data], every=every,
                                 trajectories=trajs,
                                 probability_cut=cut, precision="bf16 autocast" if fast else "fp32")
    prepared = prepare_output(out, source, [out / prediction_filename(epoch, t, f) for t, f in keys], overwrite)
    if prepared.removed:
        typer.echo(f"--overwrite: removed {len(prepared.removed)} earlier predictions from {out} "
                   "that this run does not rewrite")
    if prepared.kept:
        typer.echo(f"resuming: {prepared.kept} predictions of this checkpoint already in {out} are kept")
    bar, task = _progress(len(keys), "predicting")
    with bar:
        paths = predict_dataset(model, dataset, out, epoch=epoch, frames=keys, batch_size=batch_size,
                                device=device, overwrite=overwrite, progress=lambda n: bar.update(task, advance=n),
                                probability_cut=cut, fast=fast)
    typer.echo(f"{len(paths)} predictions in {out}" + (f" (probability cut {cut:.3g})" if cut else " (raw sigmoid)"))


@app.command("publish")
def publish_command(
    ckpt: Annotated[Path, typer.Argument(help="checkpoint of radarhd train (best.pt / last.pt)", exists=True,
                                         dir_okay=False)],
    name: Annotated[str, typer.Option(help="zoo name: the folder weights/<name>")],
    data: Annotated[list[Path], typer.Option("--data", help="real test dataset the card's figures are scored on "
                                             f"(default: {DEFAULT_REAL_TEST})")] = None,
    every: Annotated[int, typer.Option(min=1, help="score every n-th test frame from the network's history "
                                                   f"({DEFAULT_HISTORY} frames for the presets)")] = 10,
    check: Annotated[str | None, typer.Option(help="two check frames TRAJ/FRAME,TRAJ/FRAME (default: the middle "
                                                   "scored frame of the first and of the last test walk)")] = None,
    description: Annotated[str, typer.Option(help="one paragraph: what the network is for and how it was made")] = "",
    command: Annotated[str, typer.Option(help="the command that trained it, for the card")] = "",
    root: Annotated[Path, typer.Option(help="zoo folder")] = Path("weights"),
    tolerance: Annotated[float, typer.Option(min=0, help="how near [m] a rerun must reproduce each check frame's "
                                                         "Chamfer / MHD")] = 0.01,
    workers: Annotated[int, typer.Option(min=1, help="scoring processes")] = 2,
) -> None:
    """Publish a trained network as zoo weights: ROOT/NAME/model.pt (fp16, a few MB) and its model card
    (card.json, card.md): training data and recipe, the command, test medians of the published weights
    (raw and with the validation-chosen cut), machine, date, and two check frames that tests/test_zoo.py
    recomputes. Then: radarhd predict --ckpt ROOT/NAME."""
    import datetime
    import tempfile

    from radarapps.analysis.run_record import environment
    from radarcore.data import Predictions, RadarHDDataset
    from radarhd.evaluate import EvalPlan, _progress, evaluate, select_frames
    from radarhd.models import count_parameters
    from radarhd.predict import predict_dataset, write_cut_predictions
    from radarhd.report import summarise_rows
    from radarhd.train import load_checkpoint, model_from_checkpoint
    from radarhd.zoo import check_frames, export_weights, write_card

    folder = root / name
    check_output_dir(folder, "--name")
    test = RadarHDDataset.open(data or [Path(DEFAULT_REAL_TEST)])
    source = load_checkpoint(ckpt)
    weights = export_weights(source, folder)
    published = load_checkpoint(folder)
    model = model_from_checkpoint(published).eval()
    cut = published.get("probability_cut")
    frames = select_frames(test, start=model.config.history, every=every)  # 40 for the published networks
    if len(frames) < 2:
        raise CommandError(f"--data {', '.join(map(str, data or [DEFAULT_REAL_TEST]))}: {len(frames)} frame(s) from "
                           f"frame {model.config.history} at --every {every}; a card needs at least two")
    if check:
        keys = []
        for item in check.split(","):
            traj, sep, frame = item.partition("/")
            if not sep or not frame.isdigit() or int(frame) not in test.frames.get(traj, ()) \
                    or int(frame) < model.config.history:
                raise CommandError(f"--check {item!r}: expected TRAJ/FRAME of a test frame >= "
                                   f"{model.config.history} (its history)")
            keys.append((traj, int(frame)))
    elif len({t for t, _ in frames}) > 1:
        walks = sorted({t for t, _ in frames}, key=lambda t: (len(t), t))
        per_walk = {w: [k for k in frames if k[0] == w] for w in (walks[0], walks[-1])}
        keys = [scored[len(scored) // 2] for scored in per_walk.values()]
    else:  # one walk: a third and two thirds of the way through it
        keys = [frames[len(frames) // 3], frames[2 * len(frames) // 3]]
    with tempfile.TemporaryDirectory() as scratch:
        raw_dir = Path(scratch) / "raw"
        bar, task = _progress(len(frames), "predicting the test frames")
        with bar:
            predict_dataset(model, test, raw_dir, epoch=0, frames=frames, fast=False,
                            progress=lambda n: bar.update(task, advance=n))
        predictions = {"raw": Predictions.open(raw_dir)}
        if cut is not None:
            cut_dir = write_cut_predictions(raw_dir, Path(scratch) / "cut", frames, cut, {"checkpoint": str(weights)})
            predictions["cut"] = Predictions.open(cut_dir)
        summary = summarise_rows(evaluate(EvalPlan(test, frames, predictions), workers=workers))
    train_config = source.get("train_config") or {}
    machine = environment()
    card = {
        "name": name, "description": description, "model": train_config.get("model", "?"),
        "model_config": published["model_config"], "parameters": count_parameters(model),
        "weights_mib": weights.stat().st_size / 2 ** 20,
        "data": f"{', '.join(train_config.get('data', []))}; walks "
                f"{', '.join(train_config.get('trajectories') or ['all'])}; validation "
                f"{', '.join(train_config.get('val_trajectories') or ['none'])}"
                + (f"; initialised from {train_config['init']}" if train_config.get("init") else ""),
        "recipe": f"{source.get('samples_seen')} samples, batch {train_config.get('batch_size')}, lr "
                  f"{train_config.get('lr')} ({train_config.get('schedule')}), seed {train_config.get('seed')}",
        "command": command, "train_config": train_config,
        "machine": f"{machine.get('cpu_model')} ({', '.join(machine.get('cpu_features', []))}), "
                   f"{machine.get('cpus')} cores, torch {machine.get('torch')}",
        "date": datetime.date.today().isoformat(), "commit": machine.get("git_commit"),
        "probability_cut": cut, "source": published["source"],
        "test": {"data": [str(p) for p in (data or [DEFAULT_REAL_TEST])], "every": every, "frames": len(frames),
                 "trajectories": len({t for t, _ in frames}),
                 "medians": {k: {"chamfer_median_m": s.chamfer_median_m, "mhd_median_m": s.mhd_median_m}
                             for k, s in summary.items()}},
        "check_frames": check_frames(model, test, keys), "check_tolerance_m": tolerance,
        "reproduce": [f"radarhd predict --ckpt {folder} --data {(data or [DEFAULT_REAL_TEST])[0]} --every {every} "
                      f"--raw --fp32 --out runs/{name}_raw",
                      f"radarhd eval --data {(data or [DEFAULT_REAL_TEST])[0]} --pred {name}=runs/{name}_raw "
                      f"--every {every} --json runs/{name}_eval.json"],
    }
    write_card(folder, card)
    raw = card["test"]["medians"]["raw"]
    typer.echo(f"published {folder}: {card['weights_mib']:.1f} MiB fp16; test Chamfer / MHD medians "
               f"{raw['chamfer_median_m']:.3f} / {raw['mhd_median_m']:.3f} m raw over {len(frames)} frames; "
               f"card {folder / 'card.md'}")


@app.command("residual-train", interrupted="interrupted: RUN/best.pt holds the best network validated so far; "
                                           "rerun the command to train again")
def residual_train_command(
    twins: Annotated[Path, typer.Option(help="output folder of radarsim twin: twin/<traj>.json (which real frame "
                                             "each twin frame is) and dataset/<traj>/ (the twin's frames)",
                                        exists=True, file_okay=False, rich_help_panel="Data")],
    val_trajs: Annotated[str, typer.Option("--val-trajs", help="held-out walks to validate on, comma-separated "
                                                              "(twins the network never trains on)",
                                           rich_help_panel="Data")],
    out: Annotated[Path, typer.Option(help="run folder: config.json, validation.csv, last.pt, best.pt, "
                                           "summary.json")],
    real: Annotated[list[Path] | None, typer.Option(help="the real dataset the twins re-simulate: folder or tar(s); "
                                                     f"repeat to combine (default: {DEFAULT_REAL_TRAIN})", exists=True,
                                                rich_help_panel="Data")] = None,
    trajs: Annotated[str | None, typer.Option("--trajs", help="training walks, comma-separated (default: every "
                                                              "twin in --twins but the validation walks)",
                                              rich_help_panel="Data")] = None,
    history: Annotated[int, typer.Option(min=0, max=2, help="earlier simulated frames stacked with the current one "
                                                            "(needs twins simulated at every frame, stride 1)",
                                         rich_help_panel="Model")] = 0,
    width: Annotated[int, typer.Option(min=4, max=32, help="channels of the first level [channels]",
                                       rich_help_panel="Model")] = 12,
    levels: Annotated[int, typer.Option(min=2, max=3, help="U-Net levels (2: 256×64 and 128×32 pixels)",
                                        rich_help_panel="Model")] = 2,
    max_samples: Annotated[int, typer.Option(min=1, help="training budget [samples]", rich_help_panel="Budget")]
    = 20_000,
    crop_rows: Annotated[int, typer.Option(min=0, max=256, help="train on random windows of this many range rows "
                                                                "(multiple of 8; 64: a quarter of the compute per "
                                                                "sample); 0: whole frames [rows]",
                                           rich_help_panel="Budget")] = 0,
    batch_size: Annotated[int, typer.Option(min=1, rich_help_panel="Budget")] = 8,
    lr: Annotated[float, typer.Option(help="Adam learning rate at the start, cosine decay to lr/100 over the budget",
                                      rich_help_panel="Budget")] = 5e-3,
    validations: Annotated[int, typer.Option(min=1, help="validations over the budget (and one before the first "
                                                         "step)", rich_help_panel="Budget")] = 10,
    val_every: Annotated[int, typer.Option(min=1, help="validate on every n-th frame of the held-out walks",
                                           rich_help_panel="Budget")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the initial weights and the sample order")] = 0,
) -> None:
    """Train the sensor residual: a small U-Net from a twin's simulated radar image to the real one
    of the same pose (a per-pixel gain and offset: range and azimuth tables plus a context term),
    with a loss for pairs that are not pixel-exact (coarse L1, range-row and azimuth-column
    profiles, texture). Validation on held-out walks beside the identity map (the simulated image
    as it is): a gain > 0 means it learned something. See docs/design/sensor-residual.md."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
    from rich.table import Table

    from radarhd.residual import (
        LOSS_TERMS,
        ResidualNetConfig,
        ResidualTrainConfig,
        load_twin_pairs,
        train_residual,
        twin_trajectories,
    )

    check_output_dir(out, "--out")
    if (out / "last.pt").exists():
        raise CommandError(f"--out {out}: holds a finished residual run (last.pt); choose another folder or remove it")
    validation = _parse_list(val_trajs) or []
    if not validation:
        raise CommandError("--val-trajs: give at least one held-out walk")
    training = _parse_list(trajs) or [t for t in twin_trajectories(twins) if t not in validation]
    try:
        config = ResidualTrainConfig(net=ResidualNetConfig(history=history, width=width, levels=levels),
                                     max_samples=max_samples, batch_size=batch_size, lr=lr, seed=seed,
                                     crop_rows=crop_rows or None, validations=validations, val_every=val_every)
    except ValueError as exc:
        raise CommandError(f"invalid options: {exc}") from None
    real = real or [Path(DEFAULT_REAL_TRAIN)]
    typer.echo(f"reading twins of {', '.join(training)} (training) and {', '.join(validation)} (validation)")
    pairs = load_twin_pairs(twins, real, [*training, *validation])
    train_pairs, val_pairs = pairs[:len(training)], pairs[len(training):]
    sources = {"twins": str(twins), "real": [str(p) for p in real], "trajectories": training,
               "val_trajectories": validation}
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("samples"),
                   TimeRemainingColumn())
    task = bar.add_task("training", total=max_samples)
    with bar:
        summary = train_residual(train_pairs, val_pairs, config, out, sources=sources,
                                 progress=lambda n, loss: bar.update(task, completed=n,
                                                                     description=f"training (loss {loss:.4f})"))
    table = Table(title=f"validation on {', '.join(validation)} ({summary.last.frames} frames)")
    for column in ("", "loss", *LOSS_TERMS, "lit pixels"):
        table.add_column(column, justify="left" if column == "" else "right")
    for name, score in ((f"network, last ({summary.samples} samples)", summary.last),
                        (f"network, best ({summary.best_samples} samples)", summary.best)):
        table.add_row(name, f"{score.loss:.4f}", *[f"{score.terms[k]:.4f}" for k in LOSS_TERMS],
                      f"{score.lit_pixels:.0f}")
    score = summary.last
    table.add_row("identity (simulated as is)", f"{score.identity_loss:.4f}",
                  *[f"{score.identity_terms[k]:.4f}" for k in LOSS_TERMS], f"{score.lit_pixels_sim:.0f}")
    table.add_row("real", "", *[""] * len(LOSS_TERMS), f"{score.lit_pixels_real:.0f}")
    Console(width=max(Console().width, 120)).print(table)
    typer.echo(f"gain over the identity map: {summary.best.gain:+.1%} of its validation loss (best), "
               f"{summary.last.gain:+.1%} (last); wrote {out / 'last.pt'}, {out / 'best.pt'}, {out / 'summary.json'}")


@app.command("residual-apply", interrupted="interrupted: the frames written are kept; rerun the same command to "
                                           "continue")
def residual_apply_command(
    ckpt: Annotated[Path, typer.Option(help="residual checkpoint (RUN/last.pt or RUN/best.pt of residual-train)",
                                       exists=True, dir_okay=False)],
    data: Annotated[Path, typer.Option(help="synthetic dataset folder (radarsim generate): radar/, lidar/, meta/, "
                                            "multipath/", exists=True, file_okay=False)],
    out: Annotated[Path, typer.Option(help="new dataset folder: radar/ rewritten, lidar/ and multipath/ hard-linked, "
                                           "meta/ copied, residual.json (resumable)")],
    batch_size: Annotated[int, typer.Option(min=1, help="frames per network call [frames]")] = 16,
    device: Annotated[str, typer.Option(help="cpu, cuda, auto")] = "cpu",
) -> None:
    """Map every radar frame of a synthetic dataset through a sensor residual into a new dataset that
    radarhd train reads (e.g. --pretrain-data NEW), the lidar labels unchanged. Frames already in
    --out from the same checkpoint and source are kept; another checkpoint's or source's are refused."""
    import torch

    from radarhd.evaluate import _progress
    from radarhd.residual import apply_residual

    check_output_dir(out, "--out")
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    bar, task = _progress(None, "applying the residual")
    with bar:
        result = apply_residual(ckpt, data, out, batch_size=batch_size, device=device,
                                planned=lambda n: bar.update(task, total=n),
                                progress=lambda n: bar.update(task, advance=n))
    kept = f"; {result.kept} kept from an earlier run" if result.kept else ""
    typer.echo(f"{result.written} radar frames written to {out / 'radar'}{kept}; lidar, multipath and meta carried "
               f"from {data}; record in {out / 'residual.json'}")


@app.command("odometry")
def odometry_command(
    data: Annotated[Path, typer.Argument(help="dataset with meta/<traj>/poses.tum (radarsim generate), or a "
                                              "real capture with --reference lidar", exists=True)],
    ckpt: Annotated[Path | None, typer.Option(help="network checkpoint (or published weights/<name>) for the "
                                                   "'network' source", exists=True)] = None,
    trajs: TrajOpt = None,
    cfar_threshold: Annotated[float | None, typer.Option(help="CFAR threshold [dB] (default: the best median "
                                                              "Chamfer on each trajectory)")] = None,
    cfar_sweep: Annotated[bool, typer.Option(help=f"also run CFAR at every threshold {_DEFAULT_THRESHOLDS} dB")]
    = False,
    network_probability: Annotated[float | None, typer.Option(min=0.0, max=0.99, help="network pixels above "
                                                              "this probability become points (default: the cut "
                                                              "with the best median Chamfer)")] = None,
    reference: Annotated[str, typer.Option(help="poses to score against: 'truth' (meta/<traj>/poses.tum), "
                                                "'lidar' (KISS-ICP on the lidar images: real captures, which have "
                                                "no ground truth) or 'auto' (truth where the file exists)")]
    = "auto",
    out: Annotated[Path, typer.Option(help="TUM trajectories, maps and odometry.json")] = Path("runs/odometry"),
) -> None:
    """KISS-ICP odometry and occupancy mapping from lidar, network and CFAR point clouds; absolute
    trajectory error (SE(3)-aligned) and relative pose error per metre [m] with evo. Without an
    explicit --network-probability the network's points are the pixels above the checkpoint's
    validation-chosen cut when it has one, else above the cut with the best median Chamfer on
    the trajectory (as CFAR's best threshold)."""
    from rich.console import Console
    from rich.table import Table

    from radarapps.experiments.odometry import lidar_reference_tum, run_odometry
    from radarcore.cfar import DEFAULT_THRESHOLDS_DB
    from radarcore.data import RadarHDDataset
    from radarcore.layout import POSES_FILE, meta_dir
    from radarcore.poses import read_tum_rows
    from radarhd.report import write_json
    from radarhd.train import load_checkpoint, model_from_checkpoint

    if reference not in ("auto", "truth", "lidar"):
        raise CommandError(f"--reference {reference!r}: choose truth, lidar or auto")
    check_output_dir(out, "--out")
    dataset = RadarHDDataset.open(data, trajectories=_parse_list(trajs))
    checkpoint = load_checkpoint(ckpt) if ckpt else None
    model = model_from_checkpoint(checkpoint) if checkpoint else None
    if network_probability is None and checkpoint is not None and checkpoint.get("probability_cut"):
        network_probability = float(checkpoint["probability_cut"])
        typer.echo(f"network points: pixels above the checkpoint's validation-chosen cut {network_probability:.3g}")
    results = []
    for traj in dataset.trajectories:
        poses = meta_dir(data, traj) / POSES_FILE
        use_lidar = reference == "lidar" or (reference == "auto" and not poses.exists())
        if not use_lidar and not poses.exists():
            raise CommandError(f"{poses}: no ground-truth poses for trajectory {traj} (generated datasets carry "
                               "them); --reference lidar scores against the lidar's own odometry")
        typer.echo(f"trajectory {traj}" + (" (reference: lidar odometry)" if use_lidar else ""))
        rows = lidar_reference_tum(dataset, traj) if use_lidar else read_tum_rows(poses)
        results.append(run_odometry(dataset, traj, rows, model=model,
                                    cfar_threshold_db=cfar_threshold,
                                    cfar_sweep_db=list(DEFAULT_THRESHOLDS_DB) if cfar_sweep else (),
                                    network_probability=network_probability, out=out,
                                    reference_is_lidar=use_lidar))
    table = Table(title="Odometry (KISS-ICP) and mapping: ATE after SE(3) alignment, RPE per 1 m, map Chamfer [m]")
    for column in ("trajectory", "path [m]", "source", "ATE rmse", "ATE median", "RPE rmse", "map Chamfer"):
        table.add_column(column, justify="left" if column in ("source", "trajectory") else "right")
    for r in results:
        for name, s in r["sources"].items():
            table.add_row(r["trajectory"], f"{r['path_length_m']:.1f}", name, f"{s['ate_rmse_m']:.3f}",
                          f"{s['ate_median_m']:.3f}", f"{s['rpe_rmse_m_per_m']:.3f}", f"{s['map_chamfer_m']:.3f}")
    Console(width=max(Console().width, 110)).print(table)
    write_json({"data": str(data), "checkpoint": str(ckpt) if ckpt else None, "trajectories": results},
               out / "odometry.json")
    typer.echo(f"wrote {out / 'odometry.json'} and per-trajectory TUM files and *_maps.png in {out}")


@app.command("transfer")
def transfer_command(
    frames_csv: Annotated[Path, typer.Argument(help="per-frame CSV of one radarhd eval run (X_frames.csv beside "
                                                    "its --json X.json), every network a --pred ARM@SEED=folder",
                                               exists=True, dir_okay=False)],
    base: Annotated[str, typer.Option(help="the arm every other arm is compared with (e.g. the recipe before a "
                                           "realism change)")] = "base",
    trajs: TrajOpt = None,
    resamples: Annotated[int, typer.Option(min=100, help="bootstrap resamples over walks")] = 2000,
    out_json: JsonOpt = None,
) -> None:
    """Realism judged by transfer: synthetic-only arms (ARM@SEED predictions of one radarhd eval run)
    against a base arm. Per arm the Chamfer / MHD medians [m] of each seed and of the seeds averaged
    per frame; per arm the paired gain over the base [m] (positive = better) with its 95 % bootstrap
    interval over walks, and the rule: kept when an interval excludes 0 in its favour and none
    against it. Score the real training walks to choose, the test walks once at the end."""
    from radarapps.experiments.transfer import compare, markdown, read_rows
    from radarhd.report import write_json

    if out_json is not None:
        check_output_file(out_json, "--json")
    rows = read_rows(frames_csv)
    keep = _parse_list(trajs)
    if keep:
        rows = [r for r in rows if r.traj in set(keep)]
        if not rows:
            raise CommandError(f"{frames_csv}: none of the walks {', '.join(keep)} is in it")
    try:
        report = compare(rows, base, resamples)
    except ValueError as exc:
        raise CommandError(f"{frames_csv}: {exc}") from None
    typer.echo(markdown(report))
    if out_json is not None:
        write_json(report, out_json)
        typer.echo(f"wrote {out_json}")


@app.command("stress-eval")
def stress_eval_command(
    sweep: Annotated[Path, typer.Argument(help="folder made by radarsim stress (with sweep.json)", exists=True)],
    ckpt: Annotated[Path | None, typer.Option(help="checkpoint (or published weights/<name>) to evaluate "
                                                   "beside CFAR", exists=True)] = None,
    cfar_threshold: Annotated[float, typer.Option(help="CFAR threshold [dB]")] = 5.0,
    every: Annotated[int, typer.Option(min=1, help=f"every n-th frame from frame {DEFAULT_HISTORY}")] = 2,
    out: Annotated[Path | None, typer.Option(help="JSON and plot (default: inside the sweep folder)")] = None,
    raw: Annotated[bool, typer.Option(help="score the network's raw sigmoid, ignoring the probability cut its "
                                           "run chose on validation (what radarhd predict applies)")] = False,
) -> None:
    """CFAR (and a checkpoint) across a stress sweep: Chamfer and modified Hausdorff medians [m],
    ghost rate (predicted points > 0.3 m from lidar), share of ghosts on multipath pixels, recall."""
    from rich.console import Console
    from rich.table import Table

    from radarapps.experiments.ghosts import METRICS, evaluate_sweep, plot_sweep
    from radarhd.report import write_json
    from radarhd.train import load_checkpoint, model_from_checkpoint

    out = out or sweep
    check_output_dir(out, "--out")
    checkpoint = load_checkpoint(ckpt) if ckpt else None
    model = model_from_checkpoint(checkpoint) if checkpoint else None
    cut = None if raw or checkpoint is None else checkpoint.get("probability_cut")
    if cut:
        typer.echo(f"network: pixels above the checkpoint's validation-chosen cut {cut:.3g} (--raw: all)")
    report = evaluate_sweep(sweep, cfar_threshold, model, every, cut)
    write_json(report, out / "stress_eval.json")
    plot_sweep(report, out / "stress_eval.png")
    table = Table(title=f"stress sweep over {report['parameter']}")
    for column in ("value", "method", "frames", *METRICS):
        table.add_column(column, justify="left" if column == "method" else "right")
    for r in report["results"]:
        for method, m in r["methods"].items():
            table.add_row(f"{r['value']:g}", method, str(m["frames"]), *[f"{m[k]:.3f}" for k in METRICS])
    Console(width=max(Console().width, 120)).print(table)
    typer.echo(f"wrote {out / 'stress_eval.json'}, {out / 'stress_eval.png'}")


def _sim2real_default(name: str) -> str:
    """Sim2RealConfig's default of ``name``, for a help text."""
    from radarapps.experiments.sim2real_config import Sim2RealConfig

    value = Sim2RealConfig.model_fields[name].default
    return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) if isinstance(value, list) \
        else str(value)


def _parse_budgets(text: str) -> dict[float, int]:
    """``0.01=2400,0.05=4800`` → {0.01: 2400, 0.05: 4800}."""
    budgets = {}
    for item in text.split(","):
        fraction, sep, samples = item.partition("=")
        try:
            budgets[float(fraction)] = int(samples)
        except ValueError:
            raise CommandError(f"--budgets {item!r}: expected FRACTION=SAMPLES, e.g. 0.05=4800") from None
        if not sep:
            raise CommandError(f"--budgets {item!r}: expected FRACTION=SAMPLES, e.g. 0.05=4800")
    return budgets


@app.command("sim2real", interrupted="interrupted: finished arms are kept; rerun the same command to continue")
def sim2real_command(
    context: typer.Context,
    config_file: ConfigOpt = None,
    synthetic: Annotated[list[str] | None, typer.Option(help="NAME=PATH of a synthetic dataset (repeatable): each "
                                                             "gives a synthetic-only and a sim2real arm family")]
    = None,
    real_train: Annotated[Path | None, typer.Option(help="real training dataset (default: "
                                                         f"{_sim2real_default('real_train')})", exists=True)] = None,
    real_test: Annotated[Path | None, typer.Option(help="real test dataset (default: "
                                                        f"{_sim2real_default('real_test')})", exists=True)] = None,
    fractions: Annotated[str | None, typer.Option(help="real training fractions, comma-separated: whole walks "
                                                       "in name order, then a contiguous stretch of the next, "
                                                       "to the frame (default: "
                                                       f"{_sim2real_default('fractions')})")] = None,
    val_trajs: Annotated[str | None, typer.Option("--val-trajs", help="held-out real training trajectories "
                                                  f"(default: {_sim2real_default('val_trajectories')})")] = None,
    model: Annotated[str | None, typer.Option(help="model preset for every arm (cpu: 2.5 GFLOP/frame) "
                                                   f"(default: {_sim2real_default('model')})")] = None,
    budget_samples: Annotated[int | None, typer.Option(min=1, help="training samples per arm, pretraining "
                                                       f"included (default: {_sim2real_default('budget_samples')})")]
    = None,
    budgets: Annotated[str | None, typer.Option(help="per-fraction budgets [samples], e.g. 0.01=2400,0.05=4800, "
                                                     "in place of --budget-samples: the real-only arm's, and the "
                                                     "sim2real arm's (its fine-tuning alone with "
                                                     "--pretrain-samples, else pretraining included)")] = None,
    pretrain_samples: Annotated[int | None, typer.Option(min=1, help="pretrain once per seed and synthetic set "
                                                         "for this many samples, shared by every fraction (also the "
                                                         "synthetic-only arm); sim2real arms then fine-tune for "
                                                         "their fraction's whole budget (default: equal compute, "
                                                         "--pretrain-share of the budget)")] = None,
    pretrain_share: Annotated[float | None, typer.Option(min=0.01, max=0.99, help="share of a sim2real arm's "
                                                         "budget spent on synthetic pretraining (default: "
                                                         f"{_sim2real_default('pretrain_share')})")] = None,
    lr: Annotated[float | None, typer.Option(help=f"Adam learning rate (default: {_sim2real_default('lr')})")]
    = None,
    batch_size: Annotated[int | None, typer.Option(min=1, help=f"(default: {_sim2real_default('batch_size')})")]
    = None,
    every: Annotated[int | None, typer.Option(min=1, help="evaluate every n-th real test frame from frame "
                                                          f"{DEFAULT_HISTORY} (default: {_sim2real_default('every')})")]
    = None,
    original: Annotated[str | None, typer.Option(help="original model's predictions to list beside ('none' to "
                                                      f"skip) (default: {_sim2real_default('original')})")] = None,
    thresholds: Annotated[str | None, typer.Option(help="CFAR thresholds [dB] listed beside: 'LO..HI', list or "
                                                        f"'none' (default: {_DEFAULT_THRESHOLDS})")] = None,
    seeds: Annotated[str | None, typer.Option(help="comma-separated seeds: every arm trained once per seed, "
                                                   "gains with bootstrap intervals over test trajectories "
                                                   f"(default: {_sim2real_default('seeds')})")] = None,
    convergence_factor: Annotated[float | None, typer.Option(min=0, help="also train the real-only arm of the "
                                                             "largest fraction, first seed, at this multiple of the "
                                                             "budget, to show the budget converges; 0 skips it "
                                                             f"(default: {_sim2real_default('convergence_factor')})")]
    = None,
    convergence_arms: Annotated[str | None, typer.Option(help="largest: the doubling run for the real-only arm of "
                                                         "the largest fraction; every: for every arm family "
                                                         f"(default: {_sim2real_default('convergence_arms')})")]
    = None,
    session_minutes: Annotated[float | None, typer.Option(min=0.01, help="start no new arm after this many minutes "
                                                          "[min]; the report then covers the finished arms, and a "
                                                          "rerun of the same command goes on")] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="processes "
                                                f"(default: {_sim2real_default('workers')})")] = None,
    out: Annotated[Path | None, typer.Option(help="experiment folder (resumable) "
                                             f"(default: {_sim2real_default('out')})")] = None,
    ledger: Annotated[str | None, typer.Option(help="folder to commit: each finished arm's per-frame test scores "
                                               "and run summaries, a shared pretraining's fp16 weights; a rerun "
                                               "in a fresh checkout skips the arms it holds; none: no ledger "
                                               f"(default: {_sim2real_default('ledger')})")] = None,
) -> None:
    """Sim-to-real experiment: real-only, synthetic-only and synthetic→real arms at several real
    fractions, one model and a budget in samples per arm, scored on the real test trajectories beside
    the original predictions and CFAR → sim2real.json, sim2real.md, sim2real_cdf.png. Options left
    out take their value from --config, else Sim2RealConfig's default (radarapps/experiments/sim2real_config.py)."""
    from radarapps.experiments.sim2real import Sim2RealConfig, run_sim2real

    named = {}
    for spec in synthetic or ():
        name, sep, path = spec.partition("=")
        if not sep or not Path(path).exists():
            raise CommandError(f"--synthetic {spec!r}: expected NAME=PATH of an existing dataset")
        named[name] = path
    values = dict(synthetic=named, real_train=str(real_train), real_test=str(real_test),
                  fractions=[float(f) for f in fractions.split(",")] if fractions else None,
                  val_trajs=_parse_list(val_trajs), model=model, budget_samples=budget_samples,
                  budgets=_parse_budgets(budgets) if budgets else None, pretrain_samples=pretrain_samples,
                  pretrain_share=pretrain_share, lr=lr, batch_size=batch_size, every=every,
                  original=None if original == "none" else original,
                  thresholds=_parse_thresholds(thresholds) if thresholds is not None else None,
                  seeds=[int(v) for v in seeds.split(",")] if seeds else None,
                  convergence_factor=convergence_factor or None, convergence_arms=convergence_arms,
                  session_minutes=session_minutes,
                  workers=workers, out=str(out), ledger=None if ledger == "none" else ledger)
    fields = {"val_trajs": "val_trajectories", "thresholds": "cfar_thresholds_db"}
    options = {fields.get(name, name): values[name] for name in _given(context, *values)}
    config = _resolve_config(Sim2RealConfig, config_file, options, "options")
    check_output_dir(Path(config.out), "--out")
    report = run_sim2real(config)
    result = Path(config.out)
    typer.echo((result / "sim2real.md").read_text())
    typer.echo(f"wrote {result / 'sim2real.json'}, {result / 'sim2real.md'}, {result / 'sim2real_cdf.png'}; "
               f"{report['frames']} frames")


@app.command("model-family", interrupted="interrupted: finished runs and predictions are kept; rerun the same "
                                         "command to continue")
def model_family_command(
    candidates: Annotated[str, typer.Option(help="comma-separated model presets, each optionally with overrides, "
                                                 "preset[:field=value+...] (fields: width, head_width, head_convs, "
                                                 "history), e.g. cpu,cpu:head_width=8; the first is the reference")]
    = "cpu,cpu_shuffle,cpu_lite",
    samples: Annotated[int, typer.Option(min=1, help="training budget of the reference candidate (the first) "
                                                     "[samples]; the others get the same wall time")] = 3600,
    lr: Annotated[float, typer.Option(help="one-cycle peak learning rate")] = 2e-3,
    every: Annotated[int, typer.Option(min=1, help="score every n-th real test frame")] = 10,
    real_train: Annotated[Path, typer.Option(help="real training dataset (validation on trajectory 119)",
                                             exists=True)] = Path(DEFAULT_REAL_TRAIN),
    real_test: Annotated[Path, typer.Option(help="real test dataset", exists=True)] = Path(DEFAULT_REAL_TEST),
    out: Annotated[Path, typer.Option(help="experiment folder: throughput.json, one run folder per candidate "
                                           "(resumable)")] = Path("runs/model_family"),
    out_json: Annotated[Path, typer.Option("--json", help="result JSON (rates, runs, Chamfer / MHD, the table)")
                        ] = Path("runs/bench/model_family.json"),
    workers: WorkersOpt = 2,
) -> None:
    """CPU network candidates at equal wall time: training throughput [samples/s] of each (batch 6, the
    fast path of radarhd train) measured side by side in alternating rounds, then each trained in its
    own process on the samples it runs in the reference's wall time [min], and scored on the real test
    frames raw and with its probability cut (median Chamfer / MHD [m]), beside its cost [GFLOP/frame]."""
    from radarapps.analysis.run_record import write_result
    from radarapps.experiments.model_family import model_family

    specs = _parse_list(candidates) or []
    check_output_dir(out, "--out")
    check_output_file(out_json, "--json")
    result = model_family(specs, out, samples=samples, lr=lr, every=every, real_train=str(real_train),
                          real_test=str(real_test), workers=workers, progress=typer.echo)
    typer.echo("\n".join(result["markdown"]))
    write_result(result, out_json)
    typer.echo(f"wrote {out_json}")


@app.command("demo")
def demo_command(
    every: Annotated[int, typer.Option(min=1, help="every n-th frame for the CFAR sweep (10 = the 1,045 "
                                                   "frames of the conventions doc)")] = 10,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/demo"),
    workers: WorkersOpt = 2,
) -> None:
    """The main job on the embedded default: the original RadarHD model's shipped predictions and
    CFAR at 1…8 dB on the 12 real test trajectories, one metric, one table."""
    from radarcore.cfar import DEFAULT_THRESHOLDS_DB
    from radarcore.paths import REAL_DATASET, SHARED_DIR, original_predictions, real_split
    from radarhd.evaluate import run_evaluation

    test, preds = real_split("test"), original_predictions()
    if test is None or preds is None:
        raise CommandError(f"the real RadarHD data ({SHARED_DIR}/{REAL_DATASET}) was not found; set RADARHD_SHARED "
                           "to the folder that holds data/")
    check_output_dir(out, "--out")
    all_frames, against_cfar = out / "original_all_frames.json", out / f"original_vs_cfar_every{every}.json"
    for report in (all_frames, against_cfar):
        _check_report_paths(report, "--out", examples=True)
    typer.echo(f"real test set: {test}\noriginal predictions: {preds}")
    run_evaluation([test], [f"original={preds}"], [], 1, DEFAULT_HISTORY, all_frames, workers,
                   title=f"Original RadarHD model, all frames >= {DEFAULT_HISTORY}")
    run_evaluation([test], [f"original={preds}"], list(DEFAULT_THRESHOLDS_DB), every, DEFAULT_HISTORY,
                   against_cfar, workers, title=f"Original model vs CFAR, every {every}th frame >= {DEFAULT_HISTORY}")


def main() -> None:
    try:
        app()
    except BrokenPipeError:
        sys.exit(1)


if __name__ == "__main__":
    main()
