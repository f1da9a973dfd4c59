"""``radarsim``: the FMCW radar simulator (AWR1843 + DCA1000). Ranges in metres, angles in
degrees, times in seconds unless an option says otherwise."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer
from typer.core import TyperCommand

from radarapps.cli_support import CommandApp, warn
from radarcore.errors import CommandError
from radarcore.layout import RADAR_DIR, frame_path, radar_name

PROGRAM = "radarsim"
app = CommandApp(program=PROGRAM, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                 help=__doc__)


def _load_config(cfg: Path | None):
    """The radar profile of ``cfg`` (RadarHD's without one); its warnings are printed."""
    from radarsim.radar.config import CfgWarning, RadarConfig

    if cfg is None:
        return RadarConfig()
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CfgWarning)
        config = RadarConfig.from_ti_cfg(cfg)
    for warning in caught:
        warn(PROGRAM, str(warning.message))
    return config


FRAMES_HELP = "frames per trajectory (one pose per radar frame: 20 Hz with RadarHD's profile)"
#: knobs the help of ``--set`` and ``--randomise`` shows, with their values, units and ranges from
#: the registry (``radarsim.dataset.knobs``)
SET_EXAMPLES = ("office.roughness_scale", "office.clutter", "receiver.tx2_gain_db", "radar.noise_figure_db",
                "material.carpet.permittivity_scale", "tracer.polarisation_deg")
RANDOMISE_EXAMPLES = ("office.roughness_scale", "receiver.channel_phase_rms_deg", "radar.noise_figure_db")


def _knob_help(kind: str) -> str:
    """The help of ``--set`` (``kind`` "set") or ``--randomise``, its examples from the knob registry."""
    from radarsim.dataset.knobs import help_examples

    if kind == "set":
        return (f"override a knob, NAME=VALUE (repeatable; any value its model accepts), e.g. [unit, the range "
                f"of searches and --randomise] {help_examples(SET_EXAMPLES)}; knobs: office.<OfficeConfig "
                "field>, receiver.<ReceiverOptions field>, radar.<RadarConfig field>, material.<library "
                "material>.permittivity_scale, tracer.polarisation_deg (unset = unpolarised)")
    return (f"domain randomisation, NAME=LOW:HIGH drawn uniformly per trajectory inside the knob's range "
            f"(repeatable), e.g. these whole ranges: {help_examples(RANDOMISE_EXAMPLES, ranges=True)}")


def _mesh_knobs() -> str:
    """The ``office.*`` knobs that act on a user mesh's materials (``SurfaceScales``' fields)."""
    from dataclasses import fields

    from radarsim.scene.materials import SurfaceScales

    return ", ".join(f"office.{f.name}" for f in fields(SurfaceScales))
CfgOpt = Annotated[Path | None, typer.Option("--cfg", help="TI mmWave SDK CLI .cfg (default: RadarHD's AWR1843 "
                                                             "profile)", exists=True, dir_okay=False)]


@app.command("config")
def config_command(
    cfg: CfgOpt = None,
    export: Annotated[Path | None, typer.Option(help="write the profile as a TI .cfg here")] = None,
) -> None:
    """Print a radar profile and its derived values (range resolution, maximum range and velocity…)."""
    config = _load_config(cfg)
    for key, value in config.summary().items():
        typer.echo(f"{key:28s} {value}")
    if export:
        export.write_text(config.to_ti_cfg())
        typer.echo(f"wrote {export}")


@app.command("bin2images")
def bin_to_images_command(
    capture: Annotated[Path, typer.Argument(help="DCA1000 raw capture (adc_data.bin)", exists=True, dir_okay=False)],
    out: Annotated[Path, typer.Option(help=f"dataset folder; images go to OUT/{RADAR_DIR}/"
                                           f"{radar_name('<traj>', '<i>')}")],
    traj: Annotated[str, typer.Option(help="trajectory name used in the file names")] = "0",
    cfg: Annotated[Path | None, typer.Option(
        "--cfg", help="TI mmWave SDK CLI .cfg the capture was recorded with (default: the .cfg beside the capture, "
                      "CAPTURE with .cfg for .bin, as radarsim generate --write-bin writes it; else RadarHD's "
                      "AWR1843 profile)", exists=True, dir_okay=False)] = None,
) -> None:
    """Turn a real (or synthetic) DCA1000 capture into RadarHD radar images with the same DSP as the
    simulator (first TDM loop of every frame, conventions §7). Range bins, chirp order and the
    azimuth row (TX0 and TX2) come from the profile."""
    from radarcore.data import write_png
    from radarsim.radar.dca1000 import read_capture, sidecar_cfg
    from radarsim.radar.dsp import check_radarhd_array, frame_to_radarhd_image

    beside = sidecar_cfg(capture)
    if cfg is None and beside.is_file():
        cfg = beside
        typer.echo(f"profile: {beside} (beside the capture)")
    elif cfg is not None and beside.is_file() and beside.resolve() != cfg.resolve():
        ours, theirs = _load_config(cfg), _load_config(beside)
        layout = ("chirps_per_frame", "rx_channels", "adc_samples")
        if any(getattr(ours, k) != getattr(theirs, k) for k in layout):
            raise CommandError(f"{cfg} ({ours.chirps_per_frame} chirps × {ours.rx_channels} RX × {ours.adc_samples} "
                               f"samples a frame) disagrees with {beside} beside the capture "
                               f"({theirs.chirps_per_frame} × {theirs.rx_channels} × {theirs.adc_samples}); drop "
                               f"--cfg to use the one beside the capture")
    config = _load_config(cfg)
    try:
        check_radarhd_array(config)
    except ValueError as exc:  # name the profile: the message alone does not say which file
        raise CommandError(f"{cfg or 'radar profile'}: {exc}") from None
    cube = read_capture(capture, config)
    from rich.progress import track

    for i, frame in enumerate(track(cube, description="frames")):
        write_png(frame_path(out, RADAR_DIR, traj, i), frame_to_radarhd_image(frame, config))
    typer.echo(f"{len(cube)} radar images in {out / RADAR_DIR}")


@app.command("orientation")
def orientation_command(
    data: Annotated[Path, typer.Option(help="RadarHD dataset (folder or tars)", exists=True)],
    every: Annotated[int, typer.Option(min=1, help="every n-th frame of each trajectory")] = 40,
) -> None:
    """Do radar and lidar images agree better as stored or with the radar mirrored in azimuth?
    (Pearson correlation with the lidar max-pooled to the radar's 64 columns.)"""
    from radarapps.analysis.statistics import orientation_check
    from radarcore.data import RadarHDDataset

    check = orientation_check(RadarHDDataset.open(data), every=every)
    typer.echo(f"frames {check.frames}: correlation as stored {check.correlation_unmirrored:.4f}, mirrored "
               f"{check.correlation_mirrored:.4f}; as stored wins in {check.unmirrored_wins * 100:.1f} % of frames")


def parse_knobs(items: list[str]) -> dict[str, float] | None:
    """``["office.clutter=1", …]`` → ``{"office.clutter": 1.0, …}``."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise typer.BadParameter(f"{item!r}: expected NAME=VALUE, e.g. office.diffuse_scale=2")
    return out or None


def parse_knob_ranges(items: list[str]) -> dict[str, tuple[float, float]] | None:
    """``["office.roughness_scale=0.5:2", …]`` → ``{"office.roughness_scale": (0.5, 2.0), …}``."""
    out = {}
    for item in items:
        name, _, span = item.partition("=")
        low, _, high = span.partition(":")
        try:
            out[name.strip()] = (float(low), float(high))
        except ValueError:
            raise typer.BadParameter(f"{item!r}: expected NAME=LOW:HIGH, e.g. office.roughness_scale=0.5:2") from None
    return out or None


def _default(field: str):
    """``GenerateConfig``'s default of ``field``: the one place it is set."""
    from radarsim.dataset.config import GenerateConfig

    return GenerateConfig.model_fields[field].default


def _strings(paths) -> list[str] | None:
    return [str(p) for p in paths] if paths else None


#: ``radarsim generate`` parameter → (GenerateConfig field, conversion of the option's value)
GENERATE_OPTIONS = {
    "out": ("out", str), "preset": ("preset", None), "mesh": ("mesh", str), "materials": ("materials", str),
    "trajectories": ("trajectories", None), "frames": ("frames", None), "sensor_height": ("sensor_height_m", None),
    "walk_clearance": ("walk_clearance_m", None), "walk_min_clearance": ("walk_min_clearance_m", None),
    "static": ("static", None), "poses": ("poses", _strings), "rays": ("rays", None),
    "max_depth": ("max_depth", None), "cfg": ("radar_cfg", str), "write_bin": ("write_bin", None),
    "knob": ("overrides", lambda items: parse_knobs(items or [])),
    "randomise": ("randomise", lambda items: parse_knob_ranges(items or [])),
    "realism_defaults": ("realism_defaults", None), "seed": ("seed", None), "workers": ("workers", None),
    "ray_address": ("ray_address", None),
}


def given_options(context: typer.Context, values: dict, options: dict = GENERATE_OPTIONS) -> dict:
    """The config fields of the options the user gave (not those left at their defaults), so that
    a ``--config`` file's settings hold unless the command line names them. (Typer ships its own
    copy of click, so the context comes in as a parameter, not from ``click.get_current_context``.)"""
    given = {}
    for name, (field, convert) in options.items():
        source = context.get_parameter_source(name)
        if source is None or source.name in ("DEFAULT", "DEFAULT_MAP"):
            continue
        given[field] = convert(values[name]) if convert else values[name]
    return given


class WriteBinCommand(TyperCommand):
    """``generate``, whose ``--write-bin`` takes off, first or full: given with no value after it
    (the end of the line or another option next) it reads as ``--write-bin first`` and
    ``--no-write-bin`` as ``--write-bin off``, so command lines from when it was a flag still work."""

    def parse_args(self, ctx, args):
        args = list(args)
        for i, arg in enumerate(args):
            if arg == "--":
                break
            if arg == "--no-write-bin":
                args[i] = "--write-bin=off"
            elif arg == "--write-bin" and (i + 1 == len(args) or args[i + 1].startswith("-")):
                args[i] = "--write-bin=first"
        return super().parse_args(ctx, args)


@app.command("generate", cls=WriteBinCommand,
             interrupted="interrupted: finished trajectories are kept; rerun the same command to continue")
def generate_command(
    context: typer.Context,
    out: Annotated[Path | None, typer.Option(help="dataset folder (radar/, lidar/, multipath/, meta/); required "
                                                  "unless the --config file sets out")] = None,
    config_file: Annotated[Path | None, typer.Option(
        "--config", exists=True, dir_okay=False,
        help="TOML file of settings named as in generate.json (seed = 3, frames = 100, preset = \"single_room\", "
             "radar_cfg = \"…\", an [overrides] table of knobs …); options given here override it, --set / "
             "--randomise entries add to its tables. Paths in it are relative to the working folder")] = None,
    preset: Annotated[str, typer.Option(help="office preset (scenes/*.toml) or a TOML file",
                                        rich_help_panel="World")] = _default("preset"),
    mesh: Annotated[Path | None, typer.Option(help="your mesh (OBJ, PLY, GLB/glTF, STL) or Mitsuba XML instead",
                                              exists=True, rich_help_panel="World")] = None,
    materials: Annotated[Path | None, typer.Option(help="TOML: [materials] mesh-name glob = radar material",
                                                   exists=True, rich_help_panel="World")] = None,
    trajectories: Annotated[int, typer.Option(min=1, rich_help_panel="Trajectories")] = _default("trajectories"),
    frames: Annotated[int, typer.Option(min=1, help=FRAMES_HELP, rich_help_panel="Trajectories")] = _default("frames"),
    sensor_height: Annotated[float, typer.Option(help="sensor height [m]", rich_help_panel="Trajectories")
                             ] = _default("sensor_height_m"),
    walk_clearance: Annotated[float, typer.Option(min=0, help="walks keep this far from walls and furniture where "
                                                  "they can [m], as people walk down a corridor's middle, e.g. 1; "
                                                  "0 = shortest paths (--walk-min-clearance from corners)",
                                                  rich_help_panel="Trajectories")
                              ] = _default("walk_clearance_m"),
    walk_min_clearance: Annotated[float, typer.Option(min=0.01, max=2.0, help="no walk comes nearer than this to "
                                                      "walls and furniture [m]", rich_help_panel="Trajectories")
                                  ] = _default("walk_min_clearance_m"),
    static: Annotated[bool, typer.Option(help="static viewpoints instead of walks",
                                         rich_help_panel="Trajectories")] = _default("static"),
    poses: Annotated[list[Path] | None, typer.Option(help="TUM pose file per trajectory (replaces walks)",
                                                      exists=True, rich_help_panel="Trajectories")] = None,
    rays: Annotated[int, typer.Option(min=1000, help="radar rays per frame", rich_help_panel="Radar")
                    ] = _default("rays"),
    max_depth: Annotated[int, typer.Option(min=1, max=6, help="interactions per path", rich_help_panel="Radar")
                         ] = _default("max_depth"),
    cfg: CfgOpt = None,
    write_bin: Annotated[Literal["off", "first", "full"], typer.Option(
        metavar="[off|first|full]",
        help="also write raw I/Q as a DCA1000 capture, raw/<traj>.bin with its .cfg: first (the first TDM loop "
             "of every frame, the chirps the images are made from; --write-bin alone), full (every loop of every "
             "frame, as the DCA1000 records the profile: for Doppler or real-time chains; 64× the size with "
             "RadarHD's), off", rich_help_panel="Radar")] = _default("write_bin"),
    knob: Annotated[list[str] | None, typer.Option(
        "--set", help=_knob_help("set"), rich_help_panel="Realism")] = None,
    randomise: Annotated[list[str] | None, typer.Option(
        help=_knob_help("randomise"), rich_help_panel="Realism")] = None,
    realism_defaults: Annotated[bool, typer.Option(
        help="start from the knob values tuned to real RadarHD captures (off: datasheet physics)",
        rich_help_panel="Realism")] = _default("realism_defaults"),
    seed: int = _default("seed"),
    workers: Annotated[int, typer.Option(min=1, help="local processes (one trajectory each)")] = _default("workers"),
    ray_address: Annotated[str | None, typer.Option(help="run on a Ray cluster: its address, or 'local'")] = None,
) -> None:
    """Generate a synthetic RadarHD dataset: office (or your mesh) → walks → ray tracing → I/Q → RadarHD
    radar, lidar and multipath-label images. Resumable: finished trajectories are skipped. The resolved
    settings are written to OUT/generate.json."""
    from radarsim.dataset.config import resolve_config
    from radarsim.dataset.generate import generate

    config = resolve_config(config_file, given_options(context, locals()))
    summary = generate(config, config_file=config_file, notify=lambda line: typer.echo(f"{PROGRAM}: {line}", err=True))
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"generated {summary['frames']} frame pairs ({summary['trajectories_skipped']} "
                        f"trajectories already done)")
    table.add_column("stage")
    table.add_column("seconds", justify="right")
    table.add_column("share", justify="right")
    for stage, seconds in summary["stage_seconds"].items():
        table.add_row(stage, f"{seconds:.1f}", f"{summary['stage_share'][stage] * 100:.0f} %")
    Console().print(table)
    typer.echo(f"{summary['frame_pairs_per_s']:.2f} frame pairs/s over {summary['elapsed_s']:.0f} s → {config.out}")


@app.command("stress", interrupted="interrupted: finished datasets are kept; rerun the same command to continue")
def stress_command(
    out: Annotated[Path, typer.Option(help="sweep folder: one dataset per value, OUT/<parameter>=<value>/")],
    parameter: Annotated[str, typer.Option(help="roughness_scale, metal_share, glass_share or max_depth")],
    values: Annotated[str | None, typer.Option(help="comma-separated values inside the knob's range (default: "
                                                    "values spanning it; max_depth 1 to 3)")] = None,
    preset: Annotated[str, typer.Option(help="office preset")] = "office_default",
    trajectories: Annotated[int, typer.Option(min=1)] = 2,
    frames: Annotated[int, typer.Option(min=1, help=FRAMES_HELP)] = 100,
    rays: Annotated[int, typer.Option(min=1000)] = 100_000,
    seed: int = 0,
    workers: Annotated[int, typer.Option(min=1)] = 2,
) -> None:
    """Matched datasets over one swept parameter (same offices, same walks, same seeds), with
    multipath labels: how a model's output changes with specularity and multipath."""
    from radarsim.dataset.config import GenerateConfig
    from radarsim.dataset.stress import run_stress

    try:
        parsed = [float(v) for v in values.split(",")] if values else None
    except ValueError:
        raise CommandError(f"--values {values!r}: expected comma-separated numbers, e.g. 0,0.3,0.6") from None
    base = GenerateConfig(out=str(out), preset=preset, trajectories=trajectories, frames=frames, rays=rays,
                          seed=seed, workers=workers)
    manifest = run_stress(base, parameter, parsed)
    for entry in manifest["datasets"]:
        typer.echo(f"{parameter} = {entry['value']:g}: {entry['dataset']}")
    typer.echo(f"wrote {out / 'sweep.json'}")


@app.command("inspect")
def inspect_command(
    dataset: Annotated[Path, typer.Argument(help="RadarHD dataset (folder or tars)", exists=True)],
    against: Annotated[Path | None, typer.Option(help="another dataset to compare with (e.g. the real one)",
                                                 exists=True)] = None,
    reference: Annotated[Path | None, typer.Option(
        help="a second real dataset: the same comparisons of it against --against are printed beside, as the "
             "real-vs-real floor (default: the test/ beside an --against named train/, as in RadarHD's "
             "dataset_5)", exists=True)] = None,
    every: Annotated[int, typer.Option(min=1, help="every n-th frame of each trajectory (statistics)")] = 10,
    out: Annotated[Path, typer.Option(help="folder for inspect.json and frames.png")] = Path("runs/inspect"),
    two_sample: Annotated[bool, typer.Option(
        help="with --against: also train classifiers to tell the two datasets' radar frames apart (trajectory "
             "folds, bootstrap interval over trajectories; balanced accuracy 50 % = indistinguishable); "
             "1-5 min on 2 cores")] = False,
    classifier: Annotated[str, typer.Option(help="two-sample classifier: features (gradient-boosted trees on "
                                                 "structure, profiles and history), cnn, or both")] = "features",
    two_sample_every: Annotated[int, typer.Option(min=1, help="every n-th frame for the two-sample test (then at "
                                                             "most 200 per trajectory, evenly spread)")] = 1,
) -> None:
    """Per-frame statistics of radar and lidar images (non-zero pixels, blobs and their size, range bands,
    background, peak-to-floor, intensity histogram, range and azimuth occupancy), distances to another
    dataset (and one realism distance, 0 = identical), an optional two-sample test, each beside the
    real-vs-real reference, and a picture of a few frames side by side."""
    import json

    from radarapps.analysis.statistics import (
        PEAK_KEYS,
        compare_statistics,
        frame_statistics,
        side_by_side,
        summarise_statistics,
    )
    from radarcore.data import RadarHDDataset

    if two_sample and not against:
        raise CommandError("--two-sample needs --against (the dataset to tell apart from)")
    classifiers = ("features", "cnn") if classifier == "both" else (classifier,)
    if any(c not in ("features", "cnn") for c in classifiers):
        raise CommandError(f"--classifier {classifier!r}: choose features, cnn or both")
    if against and reference is None and against.name == "train" and (against.parent / "test").is_dir():
        reference = against.parent / "test"
    if reference is not None and not against:
        raise CommandError("--reference needs --against (the real dataset both are compared with)")
    datasets = {dataset.name: RadarHDDataset.open(dataset)}
    if against:
        datasets[f"{against.name} (against)"] = RadarHDDataset.open(against)
    if reference is not None and reference.resolve() != dataset.resolve():
        datasets[f"{reference.name} (reference)"] = RadarHDDataset.open(reference)
    stats = {name: frame_statistics(ds, every) for name, ds in datasets.items()}
    report = {name: summarise_statistics(s) for name, s in stats.items()}
    names = list(stats)
    pairs = {}  # comparison → (dataset, against)
    if against:
        pairs["dataset"] = (names[0], names[1])
        if len(names) > 2:
            pairs["reference"] = (names[2], names[1])
    if pairs:
        from radarapps.analysis.realism import realism_distance, two_sample_test

        for label, (a, b) in pairs.items():
            distances = compare_statistics(stats[a], stats[b])
            distances["realism_distance"] = realism_distance(distances)
            report["distances" if label == "dataset" else "reference_distances"] = distances
            if two_sample:
                report["two_sample" if label == "dataset" else "reference_two_sample"] = {
                    c: two_sample_test(datasets[b], datasets[a], every=two_sample_every, classifier=c)
                    for c in classifiers}
    out.mkdir(parents=True, exist_ok=True)
    (out / "inspect.json").write_text(json.dumps(report, indent=1) + "\n")
    side_by_side(datasets, out / "frames.png")
    from rich.console import Console
    from rich.table import Table

    table = Table(title="dataset statistics (per frame; medians unless named)")
    table.add_column("statistic")
    for name in names:
        table.add_column(name, justify="right")
    for key in ("frames", "radar_nonzero_mean", "radar_nonzero_median", "blobs_median", "blob_area_px_median",
                "blob_width_columns_median", "blob_range_extent_rows_median", "range_bands_median",
                "background_fraction_median", "peak_to_floor_median", "front_of_lidar_share_median",
                "behind_lidar_share_median", "lidar_nonzero_median", "radar_mean_range_m", "lidar_mean_range_m"):
        table.add_row(key, *[f"{report[n][key]:.3g}" if isinstance(report[n][key], float) else str(report[n][key])
                             for n in names])
    for key in PEAK_KEYS:  # the brightest pixel, median
        table.add_row(f"{key}_median", *["–" if report[n][f"{key}_p25_p50_p75"] is None
                                         else f"{report[n][f'{key}_p25_p50_p75'][1]:.3g}" for n in names])
    table.add_row("peak_within_1_5_m_share", *[f"{report[n]['peak_within_1_5_m_share']:.3g}" for n in names])
    Console(width=140).print(table)
    if against:
        reference_distances = report.get("reference_distances", {})
        typer.echo(f"{'distance to ' + names[1]:34s} {names[0]:>12s}" + (f" {names[2]:>22s}" if len(names) > 2 else ""))
        for key, value in report["distances"].items():
            beside = f" {reference_distances[key]:22.3f}" if key in reference_distances else ""
            typer.echo(f"{key:34s} {value:12.3f}{beside}")
    for c, t in report.get("two_sample", {}).items():
        line = (f"two-sample ({c}) balanced accuracy {t['accuracy'] * 100:.1f} % (95 % CI {t['interval'][0] * 100:.1f}"
                f"–{t['interval'][1] * 100:.1f} %, bootstrap over trajectories) on {t['test_frames']} frames")
        ref = report.get("reference_two_sample", {}).get(c)
        if ref:
            line += f"; real vs real ({names[2]}): {ref['accuracy'] * 100:.1f} %"
        typer.echo(line + "; 50 % = indistinguishable")
    typer.echo(f"wrote {out / 'inspect.json'}, {out / 'frames.png'}")


@app.command("office")
def office_command(
    export: Annotated[Path, typer.Option(help="output: .glb / .gltf / .obj, or .xml (Mitsuba / Sionna RT + PLYs)")],
    preset: Annotated[str, typer.Option(help="preset name (scenes/*.toml) or TOML file")] = "office_default",
    seed: Annotated[int | None, typer.Option(help="override the preset's seed")] = None,
) -> None:
    """Generate a procedural office and export it with its radar material names."""
    from dataclasses import replace

    from radarsim.scene.office import generate_office, load_preset

    config = load_preset(preset)
    if seed is not None:
        config = replace(config, seed=seed)
    office = generate_office(config)
    office.export(export)
    typer.echo(f"{len(office.boxes)} objects, {config.area_m2:.0f} m² → {export}")


@app.command("twin", interrupted="interrupted: finished twins are kept; rerun the same command to continue")
def twin_command(
    real: Annotated[Path, typer.Argument(help="real RadarHD dataset: a folder or a trajectory's .tar.gz", exists=True)],
    out: Annotated[Path, typer.Option(help="twin folder: meshes/, poses/, maps/, dataset/, agreement.*")],
    trajs: Annotated[str | None, typer.Option(help="comma-separated real trajectories (default: all in REAL)")] = None,
    first: Annotated[int, typer.Option(min=0, help="first real frame re-simulated")] = 0,
    frames: Annotated[int | None, typer.Option(min=1, help="frames re-simulated per trajectory (default: all)")
                      ] = None,
    stride: Annotated[int, typer.Option(min=1, help="re-simulate every n-th real frame (1: a 20 Hz dataset that "
                                                    "trains like a real one)")] = 1,
    sensor_height: Annotated[float, typer.Option(help="radar height above the floor [m] (not in the capture)")
                             ] = 1.0,
    ceiling: Annotated[float, typer.Option(min=2.0, help="floor to ceiling [m] (not in the capture)")] = 2.7,
    wall_material: Annotated[str, typer.Option(help="radar material of the fitted walls")] = "plasterboard",
    rays: Annotated[int, typer.Option(min=1000, help="radar rays per frame")] = _default("rays"),
    knob: Annotated[list[str] | None, typer.Option(
        "--set", help=f"override a realism knob, NAME=VALUE (as in generate; {_mesh_knobs()} act on a "
                      "mesh)")] = None,
    realism_defaults: Annotated[bool, typer.Option(help="start from the tuned realism knobs")] = True,
    calibration: Annotated[Path | None, typer.Option(
        help="calibration.json of `radarsim twin-calibrate`: its best knobs (on the datasheet physics, "
             "replacing the realism defaults) and wall material", exists=True, dir_okay=False)] = None,
    cfar_db: Annotated[float | None, typer.Option(
        "--cfar-db", help="CA-CFAR threshold [dB] of the agreement's point sets (default: 1, the threshold "
                          "validation trajectory 119 chooses)")] = None,
    seed: int = 0,
) -> None:
    """Real-to-sim twins: each real trajectory's poses (KISS-ICP on its lidar), a floor plan fitted to
    its lidar map (walls, furniture, obstacles) extruded to a mesh, every chosen frame re-simulated at
    its pose, and the paired agreement of each real radar frame with its twin (CFAR Chamfer / MHD,
    image and range-profile correlation) beside the twin of another pose and the next real frame.
    Needs kiss-icp and scikit-image: pip install 'radarsim-radarhd[twin]'."""
    from radarapps.experiments.twin import TwinSettings, agreement_table, loop_text, run_twins
    from radarcore.data import RadarHDDataset

    names = _trajectory_list(trajs) or RadarHDDataset.open(real).trajectories
    overrides = parse_knobs(knob or []) or {}
    if calibration is not None:
        import json

        from radarapps.experiments.twin import split_calibration

        record = json.loads(calibration.read_text())
        if wall_material != "plasterboard":
            warn(PROGRAM, f"--wall-material {wall_material} is replaced by the calibration's")
        fitted, wall_material = split_calibration(record["best"])
        overrides, realism_defaults = {**fitted, **overrides}, False
        fitted_geometry = record.get("settings", {})
        if (fitted_geometry.get("sensor_height_m", sensor_height) != sensor_height
                or fitted_geometry.get("floorplan", {}).get("height_m", ceiling) != ceiling):
            warn(PROGRAM, f"{calibration} was fitted with sensor height {fitted_geometry.get('sensor_height_m')} m "
                          f"and ceiling {fitted_geometry.get('floorplan', {}).get('height_m')} m, not "
                          f"{sensor_height} / {ceiling} m")
    settings = TwinSettings.at(sensor_height, ceiling, wall_material)
    summary = run_twins(real, names, out, first=first, count=frames, stride=stride, rays=rays, seed=seed,
                        overrides=overrides, realism_defaults=realism_defaults, settings=settings,
                        progress=lambda message: typer.echo(message), **_cfar_option(cfar_db))
    typer.echo(agreement_table({"all": summary["all"]}))
    for traj, record in summary["trajectories"].items():
        typer.echo(f"{traj}: {record['path_length_m']:.1f} m walked, {loop_text(record['loop'])}, "
                   f"{record['walls']} walls, {record['furniture']} furniture, {record['obstacles']} obstacles; "
                   f"twin lidar vs real {record['agreement']['lidar']['chamfer_m']:.3f} m Chamfer")
    typer.echo(f"→ {out}/agreement.md, maps in {out}/maps/")


def _cfar_option(cfar_db: float | None) -> dict:
    return {} if cfar_db is None else {"cfar_db": cfar_db}


def _trajectory_list(text: str | None) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()] if text else []


@app.command("twin-calibrate", interrupted="interrupted: finished trials are kept; rerun the same command to go on")
def twin_calibrate_command(
    real: Annotated[Path, typer.Argument(help="real RadarHD dataset (folder or .tar.gz) holding the fit trajectories",
                                         exists=True)],
    fit: Annotated[str, typer.Option(help="comma-separated real trajectories whose twins steer the fit")],
    out: Annotated[Path, typer.Option(help="calibration folder (Optuna journal, trials, calibration.json)")],
    trials: Annotated[int, typer.Option(min=1, help="Optuna trials (a rerun adds the missing ones)")] = 12,
    objective: Annotated[str, typer.Option(
        help="what the fit minimises over frames: chamfer (median CFAR Chamfer [m], real frame vs its twin) or "
             "contrast (that less the distance to the twin of another pose: the twin must beat a wrong pose)")
    ] = "chamfer",
    frames: Annotated[int, typer.Option(min=1, help="frames re-simulated per trajectory and trial")] = 12,
    stride: Annotated[int, typer.Option(min=1, help="every n-th real frame")] = 50,
    rays: Annotated[int, typer.Option(min=1000, help="radar rays per frame")] = _default("rays"),
    sensor_height: Annotated[float, typer.Option(help="radar height above the floor [m] (not in the capture)")
                             ] = 1.0,
    ceiling: Annotated[float, typer.Option(min=2.0, help="floor to ceiling [m] (not in the capture)")] = 2.7,
    cfar_db: Annotated[float | None, typer.Option(
        "--cfar-db", help="CA-CFAR threshold [dB] of the agreement's point sets (default: 1, the threshold "
                          "validation trajectory 119 chooses)")] = None,
    seed: int = 0,
) -> None:
    """Calibrate the simulator on twins: Optuna (TPE) over roughness and diffuse scales, transmission,
    wall material, permittivity (all materials, then floor, ceiling and wood each), the element
    pattern, noise figure [dB] and channel mismatch [deg, dB], on the datasheet physics, each
    trial scored by --objective over the real frames and their twins (CFAR point sets). Apply
    the result with `radarsim twin --calibration OUT/calibration.json` on other trajectories."""
    from radarapps.experiments.twin import TwinSettings, calibrate_twins

    result = calibrate_twins(real, _trajectory_list(fit), out, trials=trials, count=frames, stride=stride, rays=rays,
                             seed=seed, settings=TwinSettings.at(sensor_height, ceiling),
                             objective=objective, progress=lambda message: typer.echo(message),
                             **_cfar_option(cfar_db))
    typer.echo(f"best of {result['trials']} trials (#{result['best_trial']}): {result['objective_is']} "
               f"{result['objective']:.3f} ± {result['objective_se']:.3f} m")
    for name, value in result["best"].items():
        spread = result["uncertainty"][name]
        shown = f"{value:.3g} (trials within 2 SE: {spread[0]:.3g} … {spread[1]:.3g})" if isinstance(value, float) \
            else f"{value} (within 2 SE: {', '.join(spread)})"
        typer.echo(f"  {name} = {shown}")
    typer.echo(f"→ {out}/calibration.json")


@app.command("demo")
def demo_command(
    out: Annotated[Path, typer.Option(help="output folder (reruns resume)")] = Path("runs/demo_e2e"),
    frames: Annotated[int, typer.Option(min=41, help="synthetic frames per trajectory (20 Hz)")] = 120,
    pretrain_samples: Annotated[int, typer.Option(min=1, help="synthetic pretraining budget [samples]")] = 1_200,
    finetune_samples: Annotated[int, typer.Option(min=1, help="real fine-tuning budget [samples]")] = 4_800,
    max_minutes: Annotated[float, typer.Option(min=0.1, help="cap on each training stage's wall time [min]")] = 4.0,
    rays: Annotated[int | None, typer.Option(min=1000, help="radar rays per synthetic frame (default: the demo's "
                                                            "own, radarapps.experiments.demo.DEMO_RAYS)")] = None,
    workers: Annotated[int, typer.Option(min=1, help="processes for generation and evaluation")] = 2,
    real: Annotated[Path | None, typer.Option(help="RadarHD dataset_5 folder with train/ and test/ "
                                                   "(default: ../shared)", exists=True)] = None,
) -> None:
    """The end-to-end demo: simulate → pretrain → fine-tune on real pairs → evaluate against CFAR and the
    original model, in minutes on 2 cores."""
    from radarapps.experiments.demo import run_demo

    run_demo(out, frames=frames, pretrain_samples=pretrain_samples, finetune_samples=finetune_samples,
             max_minutes=max_minutes, workers=workers, real_root=real, **({} if rays is None else {"rays": rays}))


def main() -> None:
    app()


if __name__ == "__main__":
    main()
