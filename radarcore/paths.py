"""Where the shipped real data lives: ``$RADARHD_SHARED``, else ``../shared`` beside the project.

The one home of the shared folder's layout: every default path to the real data is built here.
"""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SHARED_DIR = "shared"  #: the shared folder's name, beside the project
REAL_DATASET = "data/radarhd_dataset5"  #: the real RadarHD pairs (``train/``, ``test/``), under shared
ORIGINAL_PREDICTIONS = "data/radarhd_original_pred"  #: the original model's shipped test predictions
#: the defaults of options that name the real data, relative to the working directory (as written in configs)
DEFAULT_REAL_TRAIN = f"../{SHARED_DIR}/{REAL_DATASET}/train"
DEFAULT_REAL_TEST = f"../{SHARED_DIR}/{REAL_DATASET}/test"
DEFAULT_ORIGINAL_PREDICTIONS = f"../{SHARED_DIR}/{ORIGINAL_PREDICTIONS}"


def shared_root() -> Path | None:
    """The ``shared`` folder with ``data/radarhd_dataset5``, or None when there is none."""
    candidates = []
    if os.environ.get("RADARHD_SHARED"):
        candidates.append(Path(os.environ["RADARHD_SHARED"]))
    candidates += [PROJECT_ROOT.parent / SHARED_DIR, Path.cwd().parent / SHARED_DIR, Path.cwd() / SHARED_DIR]
    for path in candidates:
        if (path / REAL_DATASET).is_dir():
            return path
    return None


def real_split(split: str) -> Path | None:
    """``shared/data/radarhd_dataset5/<split>`` (``train`` or ``test``), or None."""
    root = shared_root()
    return root / REAL_DATASET / split if root else None


def original_predictions() -> Path | None:
    root = shared_root()
    return root / ORIGINAL_PREDICTIONS if root else None
