"""Where the shipped real data lives: ``$RADARHD_SHARED``, else ``../shared`` beside the project."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def shared_root() -> Path | None:
    """The ``shared`` folder with ``data/radarhd_dataset5``, or None when there is none."""
    candidates = []
    if os.environ.get("RADARHD_SHARED"):
        candidates.append(Path(os.environ["RADARHD_SHARED"]))
    candidates += [PROJECT_ROOT.parent / "shared", Path.cwd().parent / "shared", Path.cwd() / "shared"]
    for path in candidates:
        if (path / "data" / "radarhd_dataset5").is_dir():
            return path
    return None


def real_split(split: str) -> Path | None:
    """``shared/data/radarhd_dataset5/<split>`` (``train`` or ``test``), or None."""
    root = shared_root()
    return root / "data" / "radarhd_dataset5" / split if root else None


def original_predictions() -> Path | None:
    root = shared_root()
    return root / "data" / "radarhd_original_pred" if root else None
