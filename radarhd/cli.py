"""``radarhd``: train, predict, evaluate and CFAR on RadarHD data (real or synthetic).

Distances are in metres, CFAR thresholds in dB, budgets in samples or minutes.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help=__doc__)

_EVAL = "Frames"
_CFAR = "CFAR"
_OUT = "Outputs"


def _fail(message: str) -> None:
    typer.secho(f"radarhd: {message}", err=True, fg="red")
    raise typer.Exit(2)


def _warn(message: str) -> None:
    typer.secho(f"radarhd: warning: {message}", err=True, fg="yellow")


def _check_writable(path: Path, option: str, folder: bool = False) -> None:
    """Fail before any work when ``path`` (a file, or a ``folder``) cannot be written."""
    if folder and path.exists() and not path.is_dir():
        _fail(f"{option} {path}: is a file; give a folder")
    if not folder and path.is_dir():
        _fail(f"{option} {path}: is a folder; give a file name, e.g. {path / 'report.json'}")
    ancestor = path if folder else path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        _fail(f"{option} {path}: cannot be created, {ancestor} is a file; choose another path")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        _fail(f"{option} {path}: {ancestor} is not writable; choose another path")


def _report_paths(out_json: Path | None, csv_path: Path | None, plot: Path | None) -> list[Path]:
    """The summary JSON, per-frame CSV and CDF plot (the last two beside the JSON by default)."""
    if out_json:
        base = out_json.with_suffix("")
        csv_path = csv_path or base.with_name(base.name + "_frames.csv")
        plot = plot or base.with_name(base.name + "_cdf.png")
    return [p for p in (out_json, csv_path, plot) if p]


def _load_model(ckpt: Path | None):
    """The model of a checkpoint (None without one); a bad file exits with its reason."""
    if ckpt is None:
        return None
    from radarhd.train import load_checkpoint, model_from_checkpoint

    try:
        return model_from_checkpoint(load_checkpoint(ckpt))
    except (ValueError, FileNotFoundError, KeyError) as exc:
        _fail(str(exc))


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
            return [float(v) for v in range(int(lo), int(hi) + 1)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        _fail(f"--thresholds {text!r}: expected 'LO..HI', a comma-separated list of dB or 'none'")
        raise


def _progress(total: int, description: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn(description), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   transient=False)
    return bar, bar.add_task(description, total=total)


def run_evaluation(data: list[Path], preds: list[str], thresholds: list[float], every: int, start: int,
                   out_json: Path | None, workers: int, window=None, trajs: list[str] | None = None,
                   title: str = "RadarHD metric", plot: Path | None = None, csv_path: Path | None = None,
                   epoch: int | None = None, out_option: str = "--json") -> dict:
    """Shared body of ``eval``, ``cfar`` and ``demo``: score, report, return the JSON report."""
    from radarhd.cfar import CfarWindow
    from radarhd.data import DatasetError, Predictions, RadarHDDataset
    from radarhd.evaluate import EvalPlan, evaluate, prediction_coverage, select_frames
    from radarhd.report import cfar_comparison, plot_cdfs, print_table, summarise_rows, write_json, write_rows_csv

    outputs = _report_paths(out_json, csv_path, plot)
    for path in outputs:
        _check_writable(path, out_option)
    try:
        dataset = RadarHDDataset.open(data, trajectories=trajs)
        predictions = {}
        for spec in preds:
            name, _, path = spec.rpartition("=")
            path_obj = Path(path)
            predictions[name or path_obj.name.removesuffix(".tar.gz")] = Predictions.open(path_obj, epoch)
        selected = select_frames(dataset, start=start, every=every)
        frames = select_frames(dataset, list(predictions.values()), start=start, every=every)
    except DatasetError as exc:
        _fail(str(exc))
    coverage = prediction_coverage(selected, predictions)
    for cov in coverage:
        if not cov.complete:
            _warn(f"predictions {cov.name!r} ({predictions[cov.name].root}) cover {cov.covered} of the "
                  f"{cov.selected} selected frames (frames >= {start}, every {every}); covered per trajectory "
                  f"where incomplete: {cov.gaps()}")
    if not frames:
        _fail("no frame is covered by the dataset and every prediction set "
              f"(frames >= {start}, every {every}); check --data and --pred")
    if len(frames) < len(selected):
        _warn(f"scoring only the {len(frames)} of {len(selected)} selected frames that every prediction set covers")
    plan = EvalPlan(dataset, frames, predictions, thresholds, window or CfarWindow())
    if not plan.method_names:
        _fail("nothing to evaluate: give --pred and/or CFAR --thresholds")
    bar, task = _progress(len(frames), "evaluating frames")
    started = time.perf_counter()
    try:
        with bar:
            rows = evaluate(plan, workers=workers, progress=lambda n: bar.update(task, advance=n))
    except DatasetError as exc:
        _fail(str(exc))
    summary = summarise_rows(rows)
    comparison = cfar_comparison(summary)
    print_table(summary, comparison, title=title)
    report = {
        "data": [str(p) for p in data],
        "predictions": {name: str(p.root) for name, p in predictions.items()},
        "prediction_epochs": {name: p.epoch for name, p in predictions.items()},
        "frames": {"start": start, "every": every, "count": len(frames), "selected": len(selected),
                   "trajectories": sorted({t for t, _ in frames})},
        "prediction_coverage": {c.name: {"covered": c.covered, "selected": c.selected} for c in coverage},
        "cfar_window": vars(plan.cfar_window) if thresholds else None,
        "methods": summary,
        "cfar_comparison": comparison,
        "elapsed_s": time.perf_counter() - started,
    }
    if out_json:
        write_json(report, out_json)
        csv_path, plot = outputs[1], outputs[2]
    if csv_path:
        write_rows_csv(rows, csv_path)
    if plot:
        plot_cdfs(rows, plot)
    if outputs:
        typer.echo("wrote " + ", ".join(map(str, outputs)))
    return report


DataOpt = Annotated[list[Path], typer.Option("--data", help="dataset root: folder (radar/, lidar/) or "
                                                            "tar(s); repeat to combine", exists=True)]
EveryOpt = Annotated[int, typer.Option(min=1, help="evaluate every n-th frame from --start", rich_help_panel=_EVAL)]
StartOpt = Annotated[int, typer.Option(min=0, help="first frame index (the model needs 40 earlier frames)",
                                       rich_help_panel=_EVAL)]
TrajOpt = Annotated[str | None, typer.Option("--trajs", help="comma-separated trajectories (default: all)",
                                             rich_help_panel=_EVAL)]
WorkersOpt = Annotated[int, typer.Option(min=1, help="processes")]
JsonOpt = Annotated[Path | None, typer.Option("--json", help="summary JSON; the per-frame CSV and CDF "
                                                           "plot go beside it", rich_help_panel=_OUT)]


@app.command("eval")
def eval_command(
    data: DataOpt,
    pred: Annotated[list[str], typer.Option(help="[NAME=]folder or tar of <epoch>_<traj>_<frame>_pred.png; "
                                                 "repeatable")] = [],  # noqa: B006
    thresholds: Annotated[str, typer.Option(help="CFAR thresholds [dB] to add as baselines: 'LO..HI', list "
                                                 "or 'none'", rich_help_panel=_CFAR)] = "none",
    every: EveryOpt = 1,
    start: StartOpt = 40,
    trajs: TrajOpt = None,
    out_json: JsonOpt = None,
    epoch: Annotated[int | None, typer.Option(min=0, help="score the predictions of this epoch (needed when a "
                                                          "--pred folder holds several)")] = None,
    workers: WorkersOpt = 2,
) -> None:
    """Score predictions (and optionally CFAR) with the published metric: polar → Cartesian,
    threshold, Chamfer and modified Hausdorff distance [m]; medians over frames. Frames that a
    prediction set lacks are reported and left out of every method's score."""
    run_evaluation(data, pred, _parse_thresholds(thresholds), every, start, out_json, workers,
                   trajs=_parse_list(trajs), epoch=epoch)


@app.command("cfar")
def cfar_command(
    data: DataOpt,
    thresholds: Annotated[str, typer.Option(help="thresholds [dB] above the training-cell mean: "
                                                 "'LO..HI' (step 1), list", rich_help_panel=_CFAR)] = "1..8",
    guard_range: Annotated[int, typer.Option(min=0, help="guard cells each side in range",
                                             rich_help_panel=_CFAR)] = 2,
    guard_azimuth: Annotated[int, typer.Option(min=0, help="guard cells each side in azimuth",
                                               rich_help_panel=_CFAR)] = 1,
    train_range: Annotated[int, typer.Option(min=0, help="training cells beyond the guard, each side, "
                                                         "in range", rich_help_panel=_CFAR)] = 4,
    train_azimuth: Annotated[int, typer.Option(min=0, help="training cells beyond the guard, each side, "
                                                           "in azimuth", rich_help_panel=_CFAR)] = 2,
    every: EveryOpt = 10,
    start: StartOpt = 40,
    trajs: TrajOpt = None,
    out_json: JsonOpt = None,
    write_images: Annotated[Path | None, typer.Option(help="also write CFAR images (256 × 512, 0/255) "
                                                           "here, named <threshold>_<traj>_<frame>_pred.png",
                                                      rich_help_panel=_OUT)] = None,
    workers: WorkersOpt = 2,
) -> None:
    """2-D cell-averaging CFAR on the radar images, evaluated with the same metric as a network."""
    from radarhd.cfar import CfarWindow

    try:
        window = CfarWindow(guard_range, guard_azimuth, train_range, train_azimuth)
    except ValueError as exc:
        _fail(str(exc))
    values = _parse_thresholds(thresholds)
    if not values:
        _fail("--thresholds: give at least one threshold")
    if write_images:
        _check_writable(write_images, "--write-images", folder=True)
    run_evaluation(data, [], values, every, start, out_json, workers, window=window,
                   trajs=_parse_list(trajs), title="CFAR (cell averaging)")
    if write_images:
        from radarhd.cfar import cfar_radar_image, detections_to_lidar_image
        from radarhd.data import DatasetError, RadarHDDataset, prediction_filename, write_png
        from radarhd.evaluate import select_frames

        dataset = RadarHDDataset.open(data, trajectories=_parse_list(trajs))
        frames = select_frames(dataset, start=start, every=every)
        bar, task = _progress(len(frames), "writing CFAR images")
        try:
            with bar:
                for traj, frame in frames:
                    images = detections_to_lidar_image(cfar_radar_image(dataset.radar(traj, frame), values, window))
                    for threshold, image in zip(values, images, strict=True):
                        write_png(write_images / f"{threshold:g}dB" / prediction_filename(int(threshold), traj,
                                                                                          frame), image)
                    bar.update(task, advance=1)
        except DatasetError as exc:
            _fail(str(exc))


@app.command("train")
def train_command(
    data: DataOpt,
    out: Annotated[Path, typer.Option(help="run folder: config.json, loss.csv, last.pt, best.pt")] = Path("runs/train"),
    model: Annotated[str, typer.Option(help="preset: unet1 (published, 54.5 GFLOP/frame), half, cpu "
                                            "(2.5 GFLOP), tiny", rich_help_panel="Model")] = "unet1",
    width: Annotated[int | None, typer.Option(help="override: first-block channels", rich_help_panel="Model")] = None,
    head_width: Annotated[int | None, typer.Option(help="override: width-upsampling channels",
                                                   rich_help_panel="Model")] = None,
    head_convs: Annotated[int | None, typer.Option(help="override: convs per width-upsampling block (1, 2)",
                                                   rich_help_panel="Model")] = None,
    history: Annotated[int | None, typer.Option(help="override: earlier radar frames per sample",
                                                rich_help_panel="Model")] = None,
    trajs: Annotated[str | None, typer.Option("--trajs", help="training trajectories (default: all)",
                                              rich_help_panel="Data")] = None,
    val_trajs: Annotated[str | None, typer.Option("--val-trajs", help="held-out validation trajectories",
                                                  rich_help_panel="Data")] = None,
    val_count: Annotated[int, typer.Option(min=0, help="hold out this many random trajectories when "
                                                       "--val-trajs is unset", rich_help_panel="Data")] = 0,
    every: Annotated[int, typer.Option(min=1, help="use every n-th frame as a sample", rich_help_panel="Data")] = 1,
    val_every: Annotated[int, typer.Option(min=1, help="validate on every n-th validation frame",
                                           rich_help_panel="Data")] = 5,
    epochs: Annotated[int, typer.Option(min=1, rich_help_panel="Budget")] = 120,
    max_samples: Annotated[int | None, typer.Option(min=1, help="stop after this many samples",
                                                    rich_help_panel="Budget")] = None,
    max_minutes: Annotated[float | None, typer.Option(min=0.01, help="stop after this wall time [min]",
                                                      rich_help_panel="Budget")] = None,
    batch_size: Annotated[int, typer.Option(min=1, rich_help_panel="Optimiser")] = 6,
    lr: Annotated[float, typer.Option(help="Adam learning rate", rich_help_panel="Optimiser")] = 1e-4,
    weight_decay: Annotated[float, typer.Option(rich_help_panel="Optimiser")] = 5e-4,
    seed: int = 0,
    workers: Annotated[int, typer.Option(min=0, help="DataLoader worker processes")] = 0,
    device: Annotated[str, typer.Option(help="auto, cpu, cuda, cuda:N")] = "auto",
    amp: Annotated[bool, typer.Option(help="mixed precision on CUDA")] = True,
    init: Annotated[Path | None, typer.Option(help="start from this checkpoint's weights (fine-tuning)",
                                              exists=True, dir_okay=False)] = None,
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
    resume: Annotated[bool, typer.Option(help="continue the run in --out from last.pt")] = False,
) -> None:
    """Train a RadarHD U-Net: 0.9·BCE + 0.1·Dice, Adam. Synthetic and real data go through the same
    reader; sim-to-real is --pretrain-data SYN … --data REAL, or two runs joined by --init.
    Multi-GPU: ``torchrun --nproc_per_node N -m radarhd.cli train ...``."""
    from pydantic import ValidationError

    from radarhd.data import DatasetError
    from radarhd.train import TrainConfig, train

    try:
        config = TrainConfig(
            data=[str(p) for p in data], trajectories=_parse_list(trajs), val_trajectories=_parse_list(val_trajs),
            val_count=val_count, val_every=val_every, model=model, width=width, head_width=head_width,
            head_convs=head_convs,
            history=history, epochs=epochs, max_samples=max_samples, max_minutes=max_minutes,
            batch_size=batch_size, lr=lr, weight_decay=weight_decay, every=every, seed=seed,
            workers=workers, device=device, amp=amp, init=str(init) if init else None, out=str(out),
            pretrain_data=[str(p) for p in pretrain_data] if pretrain_data else None,
            pretrain_samples=pretrain_samples, pretrain_minutes=pretrain_minutes, pretrain_lr=pretrain_lr)
        config.unet()
        summary = train(config, resume=resume)
    except ValidationError as exc:
        _fail(f"invalid training options: {exc}")
    except (DatasetError, FileExistsError, FileNotFoundError, ValueError, RuntimeError) as exc:
        _fail(str(exc))
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (radarhd.train.TrainingInterrupted)
        signum = getattr(exc, "signum", signal.SIGINT)
        typer.secho(f"interrupted ({signal.Signals(signum).name}): progress saved in {out / 'last.pt'}; "
                    "continue with --resume", err=True)
        raise typer.Exit(128 + signum) from None
    if int(os.environ.get("RANK", "0")) == 0:  # one summary under torchrun
        typer.echo(json.dumps(summary, indent=1))


@app.command("predict")
def predict_command(
    ckpt: Annotated[Path, typer.Option(help="checkpoint (last.pt / best.pt)", exists=True, dir_okay=False)],
    data: DataOpt,
    out: Annotated[Path, typer.Option(help="folder for <epoch>_<traj>_<frame>_pred.png")],
    every: Annotated[int, typer.Option(min=1, help="predict every n-th frame from frame 40")] = 1,
    trajs: TrajOpt = None,
    batch_size: Annotated[int, typer.Option(min=1)] = 8,
    device: Annotated[str, typer.Option(help="cpu, cuda, auto")] = "auto",
    overwrite: Annotated[bool, typer.Option(help="replace the folder's predictions: rewrite existing PNGs and "
                                                 "delete those this run does not write (default: resume a run "
                                                 "of the same checkpoint, refuse another's)")] = False,
) -> None:
    """Write predictions as PNG in the original naming (sigmoid × 255, 256 × 512). Takes a
    checkpoint of radarhd train or the original's <epoch>.pt_gen; OUT/predict.json records which."""
    import torch

    from radarhd.data import DatasetError, RadarHDDataset, prediction_filename, sample_frames
    from radarhd.predict import PredictionSource, StalePredictionsError, predict_dataset, prepare_output
    from radarhd.train import load_checkpoint, model_from_checkpoint

    _check_writable(out, "--out", folder=True)
    try:
        checkpoint = load_checkpoint(ckpt)
        model = model_from_checkpoint(checkpoint)
        dataset = RadarHDDataset.open(data, trajectories=_parse_list(trajs))
    except (DatasetError, ValueError, FileNotFoundError, KeyError) as exc:
        _fail(str(exc))
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    epoch = int(checkpoint["epoch"])
    keys = sample_frames(dataset, _parse_list(trajs), model.config.history, every)
    source = PredictionSource.of(ckpt, epoch, data=[str(p) for p in data], every=every, trajectories=trajs)
    try:
        prepared = prepare_output(out, source, [out / prediction_filename(epoch, t, f) for t, f in keys], overwrite)
    except StalePredictionsError as exc:
        _fail(str(exc))
    if prepared.removed:
        typer.echo(f"--overwrite: removed {len(prepared.removed)} earlier predictions from {out} "
                   "that this run does not rewrite")
    if prepared.kept:
        typer.echo(f"resuming: {prepared.kept} predictions of this checkpoint already in {out} are kept")
    bar, task = _progress(len(keys), "predicting")
    try:
        with bar:
            paths = predict_dataset(model, dataset, out, epoch=epoch, frames=keys, batch_size=batch_size,
                                    device=device, overwrite=overwrite,
                                    progress=lambda n: bar.update(task, advance=n))
    except DatasetError as exc:
        _fail(str(exc))
    typer.echo(f"{len(paths)} predictions in {out}")


@app.command("odometry")
def odometry_command(
    data: Annotated[Path, typer.Argument(help="dataset with meta/<traj>/poses.tum (radarsim generate)", exists=True)],
    ckpt: Annotated[Path | None, typer.Option(help="network checkpoint for the 'network' source", exists=True,
                                              dir_okay=False)] = None,
    trajs: TrajOpt = None,
    cfar_threshold: Annotated[float | None, typer.Option(help="CFAR threshold [dB] (default: the best median "
                                                              "Chamfer on each trajectory)")] = None,
    cfar_sweep: Annotated[bool, typer.Option(help="also run CFAR at every threshold 1…8 dB")] = False,
    network_probability: Annotated[float | None, typer.Option(min=0.0, max=0.99, help="network pixels above "
                                                              "this probability become points (default: the cut "
                                                              "with the best median Chamfer)")] = None,
    out: Annotated[Path, typer.Option(help="TUM trajectories, maps and odometry.json")] = Path("runs/odometry"),
) -> None:
    """KISS-ICP odometry and occupancy mapping from lidar, network and CFAR point clouds; absolute
    trajectory error (SE(3)-aligned) and relative pose error per metre [m] with evo."""
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from radarhd.data import DatasetError, RadarHDDataset
    from radarhd.experiments.odometry import run_odometry
    from radarhd.report import write_json

    try:
        dataset = RadarHDDataset.open(data, trajectories=_parse_list(trajs))
    except DatasetError as exc:
        _fail(str(exc))
    model = _load_model(ckpt)
    results = []
    for traj in dataset.trajectories:
        poses = data / "meta" / traj / "poses.tum"
        if not poses.exists():
            _fail(f"{poses}: no ground-truth poses for trajectory {traj} (generated datasets carry them)")
        typer.echo(f"trajectory {traj}")
        try:
            results.append(run_odometry(dataset, traj, np.loadtxt(poses, comments="#", ndmin=2), model=model,
                                        cfar_threshold_db=cfar_threshold,
                                        cfar_sweep_db=[float(t) for t in range(1, 9)] if cfar_sweep else (),
                                        network_probability=network_probability, out=out))
        except ImportError as exc:
            _fail(str(exc))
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


@app.command("stress-eval")
def stress_eval_command(
    sweep: Annotated[Path, typer.Argument(help="folder made by radarsim stress (with sweep.json)", exists=True)],
    ckpt: Annotated[Path | None, typer.Option(help="checkpoint to evaluate beside CFAR", exists=True,
                                              dir_okay=False)] = None,
    cfar_threshold: Annotated[float, typer.Option(help="CFAR threshold [dB]")] = 5.0,
    every: Annotated[int, typer.Option(min=1, help="every n-th frame from frame 40")] = 2,
    out: Annotated[Path | None, typer.Option(help="JSON and plot (default: inside the sweep folder)")] = None,
) -> None:
    """CFAR (and a checkpoint) across a stress sweep: Chamfer and modified Hausdorff medians [m],
    ghost rate (predicted points > 0.3 m from lidar), share of ghosts on multipath pixels, recall."""
    from rich.console import Console
    from rich.table import Table

    from radarhd.experiments.ghosts import METRICS, evaluate_sweep, plot_sweep
    from radarhd.report import write_json

    model = _load_model(ckpt)
    try:
        report = evaluate_sweep(sweep, cfar_threshold, model, every)
    except (FileNotFoundError, ValueError) as exc:
        _fail(str(exc))
    out = out or sweep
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


@app.command("sim2real")
def sim2real_command(
    synthetic: Annotated[list[str], typer.Option(help="NAME=PATH of a synthetic dataset (repeatable): each gives "
                                                      "a synthetic-only and a sim2real arm family")],
    real_train: Annotated[Path, typer.Option(help="real training dataset", exists=True)] = Path(
        "../shared/data/radarhd_dataset5/train"),
    real_test: Annotated[Path, typer.Option(help="real test dataset", exists=True)] = Path(
        "../shared/data/radarhd_dataset5/test"),
    fractions: Annotated[str, typer.Option(help="real training fractions (whole trajectories, closest share)")]
    = "0.05,0.25,1",
    val_trajs: Annotated[str, typer.Option("--val-trajs", help="held-out real training trajectories")] = "119",
    model: Annotated[str, typer.Option(help="model preset for every arm (cpu: 2.5 GFLOP/frame)")] = "cpu",
    budget_samples: Annotated[int, typer.Option(min=1, help="training samples per arm, pretraining included")] = 2400,
    pretrain_share: Annotated[float, typer.Option(min=0.01, max=0.99, help="share of a sim2real arm's budget "
                                                                          "spent on synthetic pretraining")] = 0.5,
    lr: Annotated[float, typer.Option(help="Adam learning rate")] = 1e-3,
    batch_size: Annotated[int, typer.Option(min=1)] = 6,
    every: Annotated[int, typer.Option(min=1, help="evaluate every n-th real test frame from frame 40")] = 10,
    original: Annotated[str, typer.Option(help="original model's predictions to list beside ('none' to skip)")]
    = "../shared/data/radarhd_original_pred",
    thresholds: Annotated[str, typer.Option(help="CFAR thresholds [dB] listed beside")] = "1..8",
    seed: int = 0,
    workers: WorkersOpt = 2,
    out: Annotated[Path, typer.Option(help="experiment folder (resumable)")] = Path("runs/sim2real"),
) -> None:
    """Sim-to-real experiment: real-only, synthetic-only and synthetic→real arms at several real
    fractions, one model and one sample budget per arm, scored on the real test trajectories beside
    the original predictions and CFAR → sim2real.json, sim2real.md, sim2real_cdf.png."""
    from pydantic import ValidationError

    from radarhd.data import DatasetError
    from radarhd.experiments.sim2real import Sim2RealConfig, run_sim2real

    try:
        named = {}
        for spec in synthetic:
            name, sep, path = spec.partition("=")
            if not sep or not Path(path).exists():
                _fail(f"--synthetic {spec!r}: expected NAME=PATH of an existing dataset")
            named[name] = path
        config = Sim2RealConfig(
            real_train=str(real_train), real_test=str(real_test), synthetic=named,
            fractions=[float(f) for f in fractions.split(",")], val_trajectories=_parse_list(val_trajs),
            model=model, lr=lr, batch_size=batch_size, budget_samples=budget_samples, pretrain_share=pretrain_share,
            every=every, original=None if original == "none" else original,
            cfar_thresholds_db=_parse_thresholds(thresholds), seed=seed, workers=workers, out=str(out))
        report = run_sim2real(config)
    except ValidationError as exc:
        _fail(f"invalid options: {exc}")
    except (DatasetError, FileNotFoundError, ValueError) as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        typer.secho("interrupted: finished arms are kept; rerun the same command to continue", err=True)
        raise typer.Exit(130) from None
    typer.echo((out / "sim2real.md").read_text())
    typer.echo(f"wrote {out / 'sim2real.json'}, {out / 'sim2real.md'}, {out / 'sim2real_cdf.png'}; "
               f"{report['frames']} frames")


@app.command("demo")
def demo_command(
    every: Annotated[int, typer.Option(min=1, help="every n-th frame for the CFAR sweep (10 = the 1,045 "
                                                   "frames of the conventions doc)")] = 10,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/demo"),
    workers: WorkersOpt = 2,
) -> None:
    """The main job on the embedded default: the original RadarHD model's shipped predictions and
    CFAR at 1…8 dB on the 12 real test trajectories, one metric, one table."""
    from radarhd.paths import original_predictions, real_split

    test, preds = real_split("test"), original_predictions()
    if test is None or preds is None:
        _fail("the real RadarHD data (shared/data/radarhd_dataset5) was not found; set RADARHD_SHARED "
              "to the folder that holds data/")
    _check_writable(out, "--out", folder=True)
    typer.echo(f"real test set: {test}\noriginal predictions: {preds}")
    run_evaluation([test], [f"original={preds}"], [], 1, 40, out / "original_all_frames.json", workers,
                   title="Original RadarHD model, all frames >= 40", out_option="--out")
    run_evaluation([test], [f"original={preds}"], _parse_thresholds("1..8"), every, 40,
                   out / f"original_vs_cfar_every{every}.json", workers,
                   title=f"Original model vs CFAR, every {every}th frame >= 40", out_option="--out")


def main() -> None:
    try:
        app()
    except BrokenPipeError:
        sys.exit(1)


if __name__ == "__main__":
    main()
