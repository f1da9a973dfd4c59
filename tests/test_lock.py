"""The lock of tested versions (requirements.lock) and its check (scripts/check_lock.py)."""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent


def load_check_lock():
    spec = importlib.util.spec_from_file_location("check_lock", ROOT / "scripts" / "check_lock.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


check_lock = load_check_lock()


def test_differences_name_each_missing_or_other_version_and_ignore_local_labels_and_unlocked_packages():
    locked = check_lock.read_lock(
        "# a comment\nfinufft==2.6.0\ntorch==2.13.0  # CPU or CUDA\nJinja2==3.1.6\n\nray==2.61.0\n")
    installed = {"finufft": "2.5.1", "torch": "2.13.0+cpu", "jinja2": "3.1.6", "nvidia-cublas": "12.0"}
    assert check_lock.differences(locked, installed) == ["finufft: installed 2.5.1, lock 2.6.0",
                                                         "ray: not installed (lock: 2.61.0)"]
    assert check_lock.differences(locked, {**installed, "finufft": "2.6.0", "ray": "2.61.0"}) == []


def test_a_malformed_lock_line_is_refused_with_its_number():
    with pytest.raises(ValueError, match=r"requirements.lock, line 2: expected 'name==version', got 'numpy>=2'"):
        check_lock.read_lock("scipy==1.17.1\nnumpy>=2\n", "requirements.lock")


def test_the_lock_pins_every_dependency_within_pyproject_ranges():
    """Every direct dependency and extra of pyproject.toml is locked, at a version its range allows."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    locked = check_lock.read_lock((ROOT / "requirements.lock").read_text())
    requirements = [Requirement(r) for r in project["dependencies"]]
    requirements += [Requirement(r) for extra in project["optional-dependencies"].values() for r in extra]
    for requirement in requirements:
        name = check_lock.normalise(requirement.name)
        if name == check_lock.normalise(project["name"]):  # an extra that names others (test = [sim,docs] + …)
            continue
        assert name in locked, f"{requirement.name} is not in requirements.lock"
        assert requirement.specifier.contains(locked[name], prereleases=True), \
            f"requirements.lock's {requirement.name}=={locked[name]} is outside pyproject's {requirement.specifier}"
