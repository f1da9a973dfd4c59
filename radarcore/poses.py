"""TUM trajectory files (``t x y z qx qy qz qw`` per line, ``#`` comments): the one reader and
writer, shared by ``radarsim``'s trajectories (``meta/<traj>/poses.tum``, ``--poses``) and
``radarhd``'s odometry. Times [s], positions [m], unit quaternions (scalar last). NumPy only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

TUM_COLUMNS = "t x y z qx qy qz qw"
#: a TUM quaternion may deviate this much from unit norm (6-digit files) before it is refused
QUATERNION_NORM_TOL = 1e-3


def read_tum_rows(path: str | Path) -> np.ndarray:
    """The poses of a TUM file, checked: ``[n, 8]`` rows (t [s], x y z [m], qx qy qz qw), at least
    one, all finite, times strictly increasing, quaternions of unit norm (within
    ``QUATERNION_NORM_TOL``; not renormalised here). Raises ``ValueError`` naming the file and
    the pose (1-based, comment lines not counted)."""
    import warnings

    path = Path(path)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "loadtxt: input contained no data", UserWarning)  # reported below
            rows = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a TUM trajectory ({TUM_COLUMNS} per line): {exc}") from exc
    if len(rows) == 0:
        raise ValueError(f"{path}: no poses (the file holds only comments or blank lines); give one line of "
                         f"{TUM_COLUMNS} per pose")
    if rows.shape[1] != 8:
        raise ValueError(f"{path}: TUM lines need 8 values ({TUM_COLUMNS}), got {rows.shape[1]}")
    bad = np.nonzero(~np.isfinite(rows).all(axis=1))[0]
    if len(bad):
        raise ValueError(f"{path}: pose {bad[0] + 1} has a NaN or infinite value ({rows[bad[0]].tolist()}); "
                         f"every line needs finite {TUM_COLUMNS}")
    steps = np.diff(rows[:, 0])
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise ValueError(f"{path}: timestamps must increase; pose {i + 1} (t = {rows[i, 0]:.6f} s) does not come "
                         f"after pose {i} (t = {rows[i - 1, 0]:.6f} s); sort the file or drop repeated poses "
                         f"(velocities and Doppler come from the time differences)")
    norm = np.linalg.norm(rows[:, 4:8], axis=1)
    if np.any(np.abs(norm - 1) > QUATERNION_NORM_TOL):
        i = int(np.argmax(np.abs(norm - 1) > QUATERNION_NORM_TOL))
        raise ValueError(f"{path}: pose {i + 1} has a quaternion of norm {norm[i]:.4g}, not a rotation; give unit "
                         f"quaternions (qx qy qz qw, |q| = 1)")
    return rows


def write_tum_rows(path: str | Path, rows: np.ndarray) -> None:
    """Write ``[n, 8]`` TUM rows (six decimals, a header line), creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, rows, fmt="%.6f", header=TUM_COLUMNS, comments="# ")
