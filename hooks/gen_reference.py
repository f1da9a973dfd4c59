"""MkDocs hook: the reference pages that come from the code, made at build time so they cannot go
stale: the two command lines (click's own help text of every typer command), the realism knobs,
the default material library, and the shipped config and preset files."""

from __future__ import annotations

import inspect
import math
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent
GENERATED = "This page is generated from the code when the site is built."


def _help(command, ctx) -> str:
    """``command --help`` as the user sees it (plain click formatting; typer's own when rich)."""
    text = command.get_help(ctx)
    if not text.strip():  # a rich help formatter prints instead of returning
        from typer.testing import CliRunner

        text = CliRunner().invoke(ctx.find_root().command, [*ctx.command_path.split()[1:], "--help"],
                                  terminal_width=100).output
    return text.rstrip()


def cli_page() -> str:
    import click
    import typer

    from radarapps.hd_cli import app as radarhd_app
    from radarapps.sim_cli import app as radarsim_app

    lines = ["# Command line", "", GENERATED + " Every command also prints it with `--help`.", ""]
    for program, app in (("radarsim", radarsim_app), ("radarhd", radarhd_app)):
        group = typer.main.get_command(app)
        root = click.Context(group, info_name=program, terminal_width=100, max_content_width=100)
        lines += [f"## {program}", "", "```text", _help(group, root), "```", ""]
        for name, command in group.commands.items():
            ctx = click.Context(command, info_name=name, parent=root, terminal_width=100, max_content_width=100)
            lines += [f"### {program} {name}", "", "```text", _help(command, ctx), "```", ""]
    return "\n".join(lines)


def _number(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "unset"
    return f"{value:g}" if isinstance(value, float | int) and not isinstance(value, bool) else str(value)


def _field_comments(owner) -> dict[str, str]:
    """``name: type = value  #: text`` comments of a class's fields (the ``#:`` lines above a field too)."""
    comments, pending = {}, []
    for line in inspect.getsource(owner).splitlines():
        above = re.match(r"\s+#:\s?(.*)$", line)
        field = re.match(r"\s+(\w+)\s*:[^=]*=.*?(?:#:\s?(.*))?$", line)
        if above:
            pending.append(above.group(1))
        elif field:
            comments[field.group(1)] = " ".join(pending + [field.group(2) or ""]).strip()
            pending = []
        else:
            pending = []
    return comments


def _datasheet(knobs, key: str) -> str:
    try:
        return _number(knobs.knob_default(key))
    except (TypeError, ValueError):  # a field that is not one number (e.g. a tuple of values)
        from radarsim.radar.config import RadarConfig

        return _number(getattr(RadarConfig(), key.partition(".")[2]))


def knobs_page() -> str:
    from radarsim.dataset import knobs

    lines = ["# Knobs", "", GENERATED + " A knob is set with `radarsim generate --set NAME=VALUE`, drawn per "
             "trajectory with `--randomise NAME=LOW:HIGH`, or written in a `--config` file's `[overrides]` / "
             "`[randomise]` tables. *Datasheet* is the value under `--no-realism-defaults`; *realism* the "
             "value `radarsim generate` starts from by default (see "
             "[realism defaults](../design/realism-defaults.md)).", ""]
    if hasattr(knobs, "KNOBS"):
        lines += ["| knob | unit | datasheet | realism | range | what (field of) |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for k in knobs.KNOBS:
            span = "" if k.low is None else f"{_number(k.low)} … {_number(k.high)}" + (" (log)" if k.log else "")
            realism = "" if k.realism_default is None else _number(k.realism_default)
            owner = getattr(k.owner, "__name__", str(k.owner))
            what = f"{k.help} (`{owner}`)".replace("|", "\\|")
            lines.append(f"| `{k.name}` | {k.unit or ''} | {_number(k.default)} | {realism} | {span} | {what} |")
        return "\n".join(lines) + "\n"
    # before the registry: names from knob_names(), values from the owners' defaults and REALISM_DEFAULTS
    from radarsim.radar.config import RadarConfig
    from radarsim.radar.synthesis import ReceiverOptions
    from radarsim.scene.office import OfficeConfig

    helps = {"office": _field_comments(OfficeConfig), "receiver": _field_comments(ReceiverOptions),
             "radar": {n: f.description or "" for n, f in RadarConfig.model_fields.items()}}
    helps["radar"] = {n: text or _field_comments(RadarConfig).get(n, "") for n, text in helps["radar"].items()}
    helps["material"] = {"permittivity_scale": "× this library material's complex permittivity (ε′ and σ)"}
    helps["tracer"] = {"polarisation_deg": "the antenna's linear polarisation, E-field angle from the sensor's "
                       "y axis [deg] (90 = vertical; unset = unpolarised)"}
    lines += ["| knob | datasheet | realism | what |", "| --- | --- | --- | --- |"]
    for group, names in knobs.knob_names().items():
        for name in sorted(names):
            key = f"{group}.{name}"
            realism = _number(knobs.REALISM_DEFAULTS[key]) if key in knobs.REALISM_DEFAULTS else ""
            what = helps[group].get(name.rpartition(".")[2], "").replace("|", "\\|")
            lines.append(f"| `{key}` | {_datasheet(knobs, key)} | {realism} | {what} |")
    return "\n".join(lines) + "\n"


def materials_page() -> str:
    from radarsim.scene.materials import default_library

    lines = ["# Materials", "", GENERATED + " The built-in library at 77 GHz (`radarsim.scene.materials."
             "default_library`): ITU-R P.2040-3 permittivities, diffuse shares from each finish's RMS height, "
             "common sheet thicknesses. Each material is also available as `itu_<name>` (the names Sionna RT "
             "scene files use). Map your meshes to these names in a material map, or define new ones in a "
             "`[materials.<name>]` table (see [simulate your own room](../tutorials/own-room.md)).", "",
             "| material | ε′ | σ [S/m] | lobe half-width [deg] | diffuse share | thickness [mm] (0 = opaque) "
             "| lidar reflectivity | lidar passes |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, m in default_library().items():
        if name.startswith("itu_"):
            continue
        lines.append(f"| `{name}` | {m.relative_permittivity:.3g} | {m.conductivity_s_per_m:.3g} | "
                     f"{m.roughness_deg:g} | {m.diffuse_fraction:.3g} | {m.thickness_m * 1e3:g} | "
                     f"{m.lidar_reflectivity:g} | {'yes' if m.lidar_transparent else 'no'} |")
    return "\n".join(lines) + "\n"


def configs_page() -> str:
    lines = ["# Configs and presets", "", GENERATED + " `configs/` holds `--config` files for `radarsim "
             "generate` (any field of its `generate.json`; options on the command line override them); "
             "`scenes/` holds the office presets `--preset NAME` takes (installed as `radarsim.presets`).", ""]
    for folder in ("configs", "scenes"):
        for path in sorted((ROOT / folder).glob("*.toml")):
            lines += [f"## {folder}/{path.name}", "", "```toml", path.read_text().rstrip(), "```", ""]
    return "\n".join(lines)


PAGES = {"reference/cli.md": cli_page, "reference/knobs.md": knobs_page,
         "reference/materials.md": materials_page, "reference/configs.md": configs_page}


def on_files(files, config):
    for path, make in PAGES.items():
        files.append(File.generated(config, path, content=make()))
    return files
