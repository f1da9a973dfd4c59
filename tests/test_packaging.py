"""The learning stack without the simulator: radarcore, radarhd and the radarhd program import and
their tests pass where Mitsuba, Dr.Jit, finufft and trimesh (the extra `sim`) cannot be imported,
as after `pip install radarsim-radarhd` without `[sim]`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: run first in the child: every import of the simulator's packages fails as if they were absent
WITHOUT_SIMULATOR = '''
import importlib.abc, sys
class Absent(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"mitsuba", "drjit", "finufft", "trimesh"}:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Absent())
'''


#: the tests run without the simulator by default (the whole of both folders under ``-m slow``)
TESTS = ["tests/radarcore/test_metrics.py", "tests/radarcore/test_cfar.py", "tests/radarcore/test_data.py",
         "tests/radarcore/test_layout.py", "tests/radarhd/test_models.py", "tests/radarhd/test_report.py"]


def run_without_simulator(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_SIMULATOR + code, *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=1800)


def test_the_blocker_really_hides_the_simulator():
    done = run_without_simulator("import finufft\n")
    assert done.returncode != 0 and "No module named 'finufft'" in done.stderr
    done = run_without_simulator("from radarsim.backend import mitsuba\nmitsuba()\n")
    assert done.returncode != 0 and "Mitsuba 3 is not importable" in done.stderr


def test_the_learning_stack_and_its_program_run_without_the_simulator():
    """Every module of radarcore and radarhd imports, `radarhd --help` lists its commands, and the
    tests of the metric, CFAR, the dataset reader, the models and the reports pass, with the
    simulator's packages absent (all of tests/radarcore and tests/radarhd: ``-m slow``)."""
    done = run_without_simulator(
        "import importlib, pkgutil, sys\n"
        "import radarcore, radarhd\n"
        "for package in (radarcore, radarhd):\n"
        "    for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):\n"
        "        importlib.import_module(info.name)\n"
        "from typer.testing import CliRunner\n"
        "from radarapps.hd_cli import app\n"
        "result = CliRunner().invoke(app, ['--help'])\n"
        "assert result.exit_code == 0 and 'train' in result.output and 'eval' in result.output, result.output\n"
        "assert not any(m.split('.')[0] in {'mitsuba', 'drjit', 'finufft', 'trimesh'} for m in sys.modules)\n"
        "import pytest\n"
        "sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', *sys.argv[1:]]))\n", *TESTS)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert " passed" in done.stdout and " failed" not in done.stdout


@pytest.mark.slow
def test_all_tests_of_the_learning_stack_pass_without_the_simulator():
    done = run_without_simulator("import sys, pytest\nsys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', "
                                 "'tests/radarcore', 'tests/radarhd']))\n")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
