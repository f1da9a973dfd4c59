"""The documentation site builds with warnings as errors: a broken link, a missing page or anchor, a
nav entry without a file, or a docstring the API pages cannot render fails the default test run."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: the build takes ~15 s on 2 cores; the limit only stops a hung build
BUILD_TIMEOUT_S = 300


@pytest.mark.skipif(any(importlib.util.find_spec(m) is None for m in ("mkdocs", "material", "mkdocstrings_handlers")),
                    reason="mkdocs, mkdocs-material or mkdocstrings[python] is not installed "
                           "(pip install mkdocs mkdocs-material 'mkdocstrings[python]')")
def test_the_documentation_site_builds_strictly(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                             str(ROOT / "mkdocs.yml"), "--site-dir", str(tmp_path / "site")],
                            cwd=ROOT, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stdout}\n{result.stderr}"
    for page in ("index.html", "reference/cli/index.html", "reference/knobs/index.html",
                 "reference/api/scene/index.html", "results/index.html"):
        assert (tmp_path / "site" / page).is_file(), page
