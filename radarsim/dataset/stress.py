"""``radarsim stress``: matched datasets over one swept parameter — surface roughness, share of
metal, share of glass, or multipath depth — on the same offices and walks.

Matched means: the same seeds everywhere, and the office generator draws the same random numbers
whatever the material shares are (each metal/glass choice consumes one draw), so the geometry and
the walks are identical across the sweep and only the swept property changes. Each value gets its
own dataset folder ``OUT/<parameter>=<value>/`` with multipath labels; ``OUT/sweep.json`` lists
them. An office knob's default sweep spans its range in the knob registry
(``radarsim.dataset.knobs``), and values outside that range are refused.
"""

from __future__ import annotations

import json
from pathlib import Path

from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate
from radarsim.dataset.knobs import Knob, knob

#: swept parameter → how it enters the generator: the ``office.*`` knob of that name, or the
#: tracer's depth (``GenerateConfig.max_depth``)
PARAMETERS = {
    "roughness_scale": "office",
    "metal_share": "office",
    "glass_share": "office",
    "max_depth": "tracer",
}
#: values of an office knob's default sweep, spanning its range (``Knob.grid``)
SWEEP_POINTS = 4
#: the default sweep of ``max_depth``
MAX_DEPTHS = (1, 2, 3)


def swept_knob(parameter: str) -> Knob | None:
    """The registry's knob that ``parameter`` sweeps (None for ``max_depth``)."""
    return knob(f"office.{parameter}") if PARAMETERS[parameter] == "office" else None


def default_values(parameter: str) -> tuple[float, ...]:
    """The default sweep of ``parameter``: ``SWEEP_POINTS`` values across its knob's range, on the
    knob's scale (geometric for roughness), or ``MAX_DEPTHS``."""
    swept = swept_knob(parameter)
    return swept.grid(SWEEP_POINTS) if swept is not None else MAX_DEPTHS


def sweep_folder(out: Path, parameter: str, value: float) -> Path:
    return out / f"{parameter}={value:g}"


def run_stress(base: GenerateConfig, parameter: str, values: list[float] | None = None,
               progress: bool = True) -> dict:
    """Generate one dataset per value of ``parameter`` (resumable, like ``generate``)."""
    if parameter not in PARAMETERS:
        raise ValueError(f"cannot sweep {parameter!r}; choose one of {', '.join(PARAMETERS)}")
    if base.mesh and PARAMETERS[parameter] == "office":
        raise ValueError(f"{parameter} is an office knob; it cannot be swept on a user mesh (use max_depth)")
    values = list(values or default_values(parameter))
    swept = swept_knob(parameter)
    outside = [v for v in values if swept is not None and not swept.low <= v <= swept.high]
    if outside:
        raise ValueError(f"{parameter} {', '.join(f'{v:g}' for v in outside)} leaves {swept.name}'s range "
                         f"{swept.range_text()}; sweep within it")
    out = Path(base.out)
    entries = []
    for value in values:
        folder = sweep_folder(out, parameter, value)
        if PARAMETERS[parameter] == "office":
            overrides = {**(base.overrides or {}), f"office.{parameter}": float(value)}
            config = base.model_copy(update={"out": str(folder), "overrides": overrides})
        else:
            config = base.model_copy(update={"out": str(folder), "max_depth": int(value)})
        summary = generate(config, progress=progress)
        entries.append({"value": value, "dataset": str(folder), "frames": summary["frames"]})
    manifest = {"parameter": parameter, "values": values, "datasets": entries,
                "base": json.loads(base.model_dump_json())}
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
