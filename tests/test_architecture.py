"""The import rules of docs/architecture.md, checked on the source (every import, module-level or
inside a function): which package may import which, so that the folder listing is the layering.

    radarapps (the two CLIs, demo, twins, sim-to-real, analyses)   benchmarks/ (speed, memory)
        ↓                         ↓
    radarsim (simulator)      radarhd (learning stack)
        ↓                         ↓
    radarcore (dataset layout, geometry, poses, PNG/tar I/O, CFAR, the metric, error types)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("radarcore", "radarsim", "radarhd", "radarapps")

#: a package imports only packages of a lower layer and itself (radarsim and radarhd never each other)
PACKAGE_LAYERS = {"radarcore": 0, "radarsim": 1, "radarhd": 1, "radarapps": 2}
#: radarsim's layers, lowest first: a module imports only its own layer and those below
RADARSIM_LAYERS = {
    "radarsim.constants": 0, "radarsim.backend": 0,
    "radarsim.scene": 1,
    "radarsim.propagation": 2,
    "radarsim.radar": 3,
    "radarsim.dataset": 4,
}
#: the one thing radar/ takes from propagation/: the record of paths (as Sionna RT keeps Paths)
RADAR_FROM_PROPAGATION = {"radarsim.propagation.paths"}
#: third-party packages each package may import (the rest of the standard library aside)
SIMULATOR_ONLY = ("mitsuba", "drjit", "finufft", "trimesh")  # the extra `sim`
CORE_THIRD_PARTY = {"numpy", "scipy", "PIL"}


def parse_imports(source: str) -> list[tuple[str, bool]]:
    """(module, inside a function) of every absolute import in ``source``."""
    tree = ast.parse(source)
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(id(n) for n in ast.walk(node) if n is not node)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, id(node) in inside) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, id(node) in inside))
    return found


def _modules() -> dict[str, list[tuple[str, bool]]]:
    """module name → (imported module, inside a function) of every import, for the project's packages
    and benchmarks/ (``benchmarks.<file>``)."""
    out = {}
    for package in (*PROJECT, "benchmarks"):
        for path in sorted((ROOT / package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            out[name] = parse_imports(path.read_text())
    return out


MODULES = _modules()


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _package(module: str) -> str | None:
    return next((p for p in PROJECT if _in(module, p)), None)


def upward_imports(module: str, imports: list[tuple[str, bool]]) -> list[str]:
    """The project imports of ``module`` that go up or sideways between packages."""
    own = _package(module)
    if own is None:  # benchmarks/ sit on top of everything
        return []
    return [target for target, _ in imports
            if _package(target) not in (None, own) and PACKAGE_LAYERS[_package(target)] >= PACKAGE_LAYERS[own]]


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle of module-level imports (each once, as a list of modules), by depth-first search."""
    cycles, state, stack = [], {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == "open":
                cycles.append(stack[stack.index(target):] + [target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_package_imports_only_downwards(module):
    assert upward_imports(module, MODULES[module]) == []


def test_an_upward_import_is_caught():
    """The rule itself: an import of radarsim from radarhd, of radarapps from radarcore, or of
    radarhd from radarsim fails; radarapps importing both and benchmarks importing anything pass."""
    assert upward_imports("radarhd.train", parse_imports("from radarsim.scene import meshes")) == ["radarsim.scene"]
    assert upward_imports("radarcore.data", parse_imports("def f():\n    import radarapps.sim_cli\n")) == [
        "radarapps.sim_cli"]
    assert upward_imports("radarsim.radar.dsp", parse_imports("from radarhd.models import build_model")) == [
        "radarhd.models"]
    assert upward_imports("radarapps.experiments.demo", parse_imports("import radarsim.dataset\nimport radarhd")) == []
    assert upward_imports("benchmarks.bench_unet", parse_imports("from radarapps import sim_cli")) == []


def test_nothing_imports_benchmarks_and_no_import_cycle():
    """No module imports benchmarks/, and no chain of imports (module-level or inside functions)
    comes back to where it started."""
    assert [m for m, imports in MODULES.items() if not _in(m, "benchmarks")
            and any(_in(t, "benchmarks") for t, _ in imports)] == []
    graph = {m: {t for t, _ in imports if t in MODULES and t != m} for m, imports in MODULES.items() if _package(m)}
    assert import_cycles(graph) == []
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]  # the search finds one


def test_every_radarsim_module_has_a_layer():
    assert [m for m in MODULES if _in(m, "radarsim") and m != "radarsim" and _layer(m) is None
            and not _in(m, "radarsim.presets")] == []


def _layer(module: str) -> int | None:
    for prefix, layer in RADARSIM_LAYERS.items():
        if _in(module, prefix):
            return layer
    return None


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "radarsim")])
def test_radarsim_imports_only_downwards_inside_itself(module):
    upward = []
    for target, _ in MODULES[module]:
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


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "radarcore")])
def test_the_base_needs_numpy_scipy_and_pillow_only(module):
    import sys

    third_party = {t.split(".")[0] for t, _ in MODULES[module]} - set(PROJECT) - set(sys.stdlib_module_names)
    assert third_party <= CORE_THIRD_PARTY | {"__future__"}


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "radarhd")])
def test_the_learning_stack_never_needs_the_simulators_packages(module):
    """radarhd installs and runs without the extra `sim` (tests/test_packaging.py runs it so)."""
    assert [t for t, _ in MODULES[module] if t.split(".")[0] in SIMULATOR_ONLY] == []


def test_dsp_never_imports_torch():
    assert not any(_in(t, "torch") for t, _ in MODULES["radarsim.radar.dsp"])


@pytest.mark.parametrize("module", [m for m in MODULES if _package(m) and m != "radarapps.cli_support"
                                    and not m.endswith("_cli")])
def test_libraries_never_exit_the_process(module):
    """Libraries raise their own errors; the CLIs turn them into exit codes in one place."""
    path = ROOT / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = ROOT / module.replace(".", "/") / "__init__.py"
    source = path.read_text()
    assert "typer.Exit" not in source and "sys.exit(" not in source


@pytest.mark.parametrize("module", [m for m in MODULES if _package(m) in ("radarcore", "radarsim", "radarhd")])
def test_only_the_applications_use_typer(module):
    assert [t for t, _ in MODULES[module] if t.split(".")[0] == "typer"] == []


#: the two programs import a command's modules when the command runs: `radarhd --help` starts in
#: 0.8 s instead of 4.7 s (torch), and `radarhd` runs without the simulator's extra
LAZY_IMPORTERS = {"radarapps.hd_cli", "radarapps.sim_cli"}


@pytest.mark.parametrize("module", [m for m in MODULES if _package(m) and m not in LAZY_IMPORTERS])
def test_no_project_import_inside_a_function(module):
    """A project import inside a function is a dependency worked around; optional third-party
    packages (kiss-icp, ray, optuna, Mitsuba through radarsim.backend) may still be imported there."""
    assert [t for t, inside in MODULES[module] if inside and _package(t)] == []
