"""``radarsim``: the FMCW radar simulator's command line (grows with the simulator issues)."""

from __future__ import annotations

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help=__doc__)


@app.command("config")
def config_command() -> None:
    """Print the default radar configuration (RadarHD's AWR1843 profile) and its derived values."""
    from radarsim.config import RadarConfig

    config = RadarConfig()
    for key, value in config.summary().items():
        typer.echo(f"{key:32s} {value}")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
