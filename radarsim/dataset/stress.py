"""``radarsim stress``: matched datasets over one swept parameter — surface roughness, share of
metal, share of glass, or multipath depth — on the same offices and walks.

Matched means: the same seeds everywhere, and the office generator draws the same random numbers
whatever the material shares are (each metal/glass choice consumes one draw), so the geometry and
the walks are identical across the sweep and only the swept property changes. Each value gets its
own dataset folder ``OUT/<parameter>=<value>/`` with multipath labels; ``OUT/sweep.json`` lists
them.
"""

from __future__ import annotations

import json
from pathlib import Path

from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate

#: swept parameter → how it enters the generator
PARAMETERS = {
    "roughness_scale": "office",
    "metal_share": "office",
    "glass_share": "office",
    "max_depth": "tracer",
}
DEFAULT_VALUES = {
    "roughness_scale": (0.25, 0.5, 1.0, 2.0),
    "metal_share": (0.0, 0.3, 0.6, 0.9),
    "glass_share": (0.0, 0.3, 0.6, 0.9),
    "max_depth": (1, 2, 3),
}


def sweep_folder(out: Path, parameter: str, value: float) -> Path:
    return out / f"{parameter}={value:g}"


def run_stress(base: GenerateConfig, parameter: str, values: list[float] | None = None,
               progress: bool = True) -> dict:
    """Generate one dataset per value of ``parameter`` (resumable, like ``generate``)."""
    if parameter not in PARAMETERS:
        raise ValueError(f"cannot sweep {parameter!r}; choose one of {', '.join(PARAMETERS)}")
    if base.mesh and PARAMETERS[parameter] == "office":
        raise ValueError(f"{parameter} is an office knob; it cannot be swept on a user mesh (use max_depth)")
    values = list(values or DEFAULT_VALUES[parameter])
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
