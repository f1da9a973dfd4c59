"""The import rules of docs/architecture.md, checked on the source (every import, module-level or
inside a function): which package may import which, so the folder listing stays the pipeline."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: radarsim's layers, lowest first: a module imports only its own layer and those below
RADARSIM_LAYERS = {
    "radarsim.constants": 0, "radarsim.backend": 0,
    "radarsim.scene": 1,
    "radarsim.propagation": 2,
    "radarsim.radar": 3,
    "radarsim.dataset": 4, "radarsim.analysis": 4,
    "radarsim.cli": 5,
}
#: the one thing radar/ takes from propagation/: the record of paths (as Sionna RT keeps Paths)
RADAR_FROM_PROPAGATION = {"radarsim.propagation.paths"}


def _modules() -> dict[str, set[str]]:
    """module name → every radarsim / radarhd / third-party top-level module it imports."""
    out = {}
    for package in ("radarsim", "radarhd"):
        for path in sorted((ROOT / package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            imported = set()
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    imported.update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    imported.add(node.module)
            out[name] = imported
    return out


MODULES = _modules()


def _layer(module: str) -> int | None:
    for prefix, layer in RADARSIM_LAYERS.items():
        if module == prefix or module.startswith(prefix + "."):
            return layer
    return None


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_every_radarsim_module_has_a_layer():
    assert [m for m in MODULES if _in(m, "radarsim") and m != "radarsim" and _layer(m) is None
            and not _in(m, "radarsim.presets")] == []


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "radarsim")])
def test_radarsim_imports_only_downwards(module):
    upward = []
    for target in MODULES[module]:
        if not _in(target, "radarsim") or target == "radarsim":
            continue
        layer, target_layer = _layer(module), _layer(target)
        if target_layer is None or layer is None:
            continue
        if target_layer > layer or (target_layer == layer and target.split(".")[1] != module.split(".")[1]
                                    and layer != 0):
            upward.append(target)
        if (_in(module, "radarsim.radar") and _in(target, "radarsim.propagation")
                and target not in RADAR_FROM_PROPAGATION):
            upward.append(target)
    assert upward == []


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "radarhd") and not _in(m, "radarhd.experiments")
                                    and m != "radarhd.cli"])
def test_radarhd_core_never_imports_the_simulator_experiments_or_the_cli(module):
    """The learning stack installs and runs without Mitsuba; experiments and the CLI sit on top."""
    forbidden = ("radarsim", "mitsuba", "drjit", "radarhd.experiments", "radarhd.cli")
    bad = [t for t in MODULES[module] if any(_in(t, f) for f in forbidden) and t != "radarhd.cli_support"]
    assert bad == []


@pytest.mark.parametrize("module", [m for m in MODULES if m != "radarsim.cli"])
def test_only_the_clis_import_the_clis(module):
    assert [t for t in MODULES[module] if t in ("radarsim.cli", "radarhd.cli")] == []


def test_only_the_radarsim_cli_reaches_radarhd_experiments():
    reach = {m for m, targets in MODULES.items() if _in(m, "radarsim") and any(_in(t, "radarhd.experiments")
                                                                              for t in targets)}
    assert reach <= {"radarsim.cli"}


def test_dsp_never_imports_torch():
    assert not any(_in(t, "torch") for t in MODULES["radarsim.radar.dsp"])


@pytest.mark.parametrize("module", [m for m in MODULES if m != "radarhd.cli_support" and not m.endswith(".cli")])
def test_libraries_never_exit_the_process(module):
    """Libraries raise their own errors; the CLIs turn them into exit codes in one place."""
    path = ROOT / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = ROOT / module.replace(".", "/") / "__init__.py"
    source = path.read_text()
    assert "typer.Exit" not in source and "sys.exit(" not in source
