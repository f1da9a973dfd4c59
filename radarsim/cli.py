"""``radarsim``: the FMCW radar simulator (AWR1843 + DCA1000). Ranges in metres, angles in
degrees, times in seconds unless an option says otherwise."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help=__doc__)


def _fail(message: str) -> None:
    typer.secho(f"radarsim: {message}", err=True, fg="red")
    raise typer.Exit(2)


def _load_config(cfg: Path | None):
    from radarsim.config import CfgError, RadarConfig

    if cfg is None:
        return RadarConfig()
    try:
        return RadarConfig.from_ti_cfg(cfg)
    except CfgError as exc:
        _fail(str(exc))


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
    out: Annotated[Path, typer.Option(help="dataset folder; images go to OUT/radar/R_<traj>_<i>.png")],
    traj: Annotated[str, typer.Option(help="trajectory name used in the file names")] = "0",
    cfg: CfgOpt = None,
) -> None:
    """Turn a real (or synthetic) DCA1000 capture into RadarHD radar images with the same DSP as the
    simulator (first TDM loop of every frame, conventions §7)."""
    from radarhd.data import write_png
    from radarsim.dca1000 import read_bin
    from radarsim.dsp import frame_to_radarhd_image

    config = _load_config(cfg)
    try:
        cube = read_bin(capture, config.chirps_per_frame, config.rx_channels, config.adc_samples)
    except ValueError as exc:
        _fail(str(exc))
    from rich.progress import track

    for i, frame in enumerate(track(cube, description="frames")):
        write_png(out / "radar" / f"R_{traj}_{i}.png", frame_to_radarhd_image(frame, config.tx_order))
    typer.echo(f"{len(cube)} radar images in {out / 'radar'}")


@app.command("orientation")
def orientation_command(
    data: Annotated[Path, typer.Option(help="RadarHD dataset (folder or tars)", exists=True)],
    every: Annotated[int, typer.Option(min=1, help="every n-th frame of each trajectory")] = 40,
) -> None:
    """Do radar and lidar images agree better as stored or with the radar mirrored in azimuth?
    (Pearson correlation with the lidar max-pooled to the radar's 64 columns.)"""
    from radarhd.data import DatasetError, RadarHDDataset
    from radarsim.inspect import orientation_check

    try:
        check = orientation_check(RadarHDDataset.open(data), every=every)
    except DatasetError as exc:
        _fail(str(exc))
    typer.echo(f"frames {check.frames}: correlation as stored {check.correlation_unmirrored:.4f}, mirrored "
               f"{check.correlation_mirrored:.4f}; as stored wins in {check.unmirrored_wins * 100:.1f} % of frames")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
