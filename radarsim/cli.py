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


def main() -> None:
    app()


if __name__ == "__main__":
    main()
