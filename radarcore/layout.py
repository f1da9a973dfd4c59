"""The RadarHD dataset layout, in one place: folder names, frame file names and the patterns that
read them back. The reader (``radarcore.data``), the simulator's writer (``radarsim.dataset``) and
``radarsim bin2images`` all name files through this module::

    <root>/radar/R_<traj>_<i>.png   <root>/lidar/L_<traj>_<i>.png   <root>/multipath/M_<traj>_<i>.png
    <root>/meta/<traj>/{poses.tum, config.json, timings.json, done.json}
    <root>/raw/<traj>.{bin,cfg}   <root>/generate.json   <root>/throughput.json
    <root>/.staging/<traj>/        (unfinished work; hidden, so the reader never sees it)
    <epoch:03d>_<traj>_<frame>_pred.png   (predictions)

Frame indices run 0…N-1 per trajectory; a trajectory name is any text (the published data use
numbers). NumPy-free, so both packages import it at no cost.
"""

from __future__ import annotations

import re
from pathlib import Path

RADAR_DIR = "radar"
LIDAR_DIR = "lidar"
MULTIPATH_DIR = "multipath"
META_DIR = "meta"  #: one folder per trajectory: poses, resolved config, timings, done marker
RAW_DIR = "raw"  #: DCA1000 captures ``<traj>.bin`` and their profiles ``<traj>.cfg``
STAGING_DIR = ".staging"  #: trajectories being written; hidden from the reader
IMAGE_DIRS = (RADAR_DIR, LIDAR_DIR, MULTIPATH_DIR)
#: file-name prefix of the frames in each image folder
PREFIXES = {RADAR_DIR: "R", LIDAR_DIR: "L", MULTIPATH_DIR: "M"}

POSES_FILE = "poses.tum"
CONFIG_FILE = "config.json"
TIMINGS_FILE = "timings.json"
DONE_FILE = "done.json"  #: written last: a trajectory without it is unfinished
GENERATE_FILE = "generate.json"  #: the resolved config of the command that made the dataset
THROUGHPUT_FILE = "throughput.json"

#: ``R_<traj>_<frame>.png`` (and L_, M_) → groups ``traj``, ``frame``
FRAME_PATTERNS = {folder: re.compile(rf"^{prefix}_(?P<traj>.+)_(?P<frame>\d+)\.png$")
                  for folder, prefix in PREFIXES.items()}
#: ``<epoch>_<traj>_<frame>_pred.png`` → groups ``epoch``, ``traj``, ``frame``
PREDICTION_PATTERN = re.compile(r"^(?P<epoch>\d+)_(?P<traj>.+)_(?P<frame>\d+)_pred\.png$")


def frame_name(folder: str, traj: str, frame: int | str) -> str:
    """The file name of frame ``frame`` of ``traj`` in image folder ``folder`` (``radar`` …)."""
    return f"{PREFIXES[folder]}_{traj}_{frame}.png"


def radar_name(traj: str, frame: int | str) -> str:
    """``R_<traj>_<frame>.png``."""
    return frame_name(RADAR_DIR, traj, frame)


def lidar_name(traj: str, frame: int | str) -> str:
    """``L_<traj>_<frame>.png``."""
    return frame_name(LIDAR_DIR, traj, frame)


def multipath_name(traj: str, frame: int | str) -> str:
    """``M_<traj>_<frame>.png``: the multipath share of each radar pixel × 255."""
    return frame_name(MULTIPATH_DIR, traj, frame)


def frame_path(root: Path | str, folder: str, traj: str, frame: int | str) -> Path:
    """``<root>/<folder>/<prefix>_<traj>_<frame>.png``."""
    return Path(root) / folder / frame_name(folder, traj, frame)


def frame_glob(folder: str, traj: str) -> str:
    """A glob for every frame of ``traj`` in image folder ``folder``."""
    return f"{PREFIXES[folder]}_{traj}_*.png"


def parse_frame_name(folder: str, name: str) -> tuple[str, int] | None:
    """``(traj, frame)`` of a file name of image folder ``folder``, None for any other name."""
    match = FRAME_PATTERNS[folder].match(name)
    return (match["traj"], int(match["frame"])) if match else None


def meta_dir(root: Path | str, traj: str) -> Path:
    """``<root>/meta/<traj>``."""
    return Path(root) / META_DIR / traj


def capture_paths(root: Path | str, traj: str) -> tuple[Path, Path]:
    """``(<root>/raw/<traj>.bin, <root>/raw/<traj>.cfg)``."""
    raw = Path(root) / RAW_DIR
    return raw / f"{traj}.bin", raw / f"{traj}.cfg"


def prediction_filename(epoch: int, traj: str, frame: int) -> str:
    """The original naming, ``<epoch:03d>_<traj>_<frame>_pred.png``."""
    return f"{epoch:03d}_{traj}_{frame}_pred.png"


def parse_prediction_filename(name: str) -> tuple[int, str, int] | None:
    """``(epoch, traj, frame)`` of a prediction file name, None for any other name."""
    match = PREDICTION_PATTERN.match(name)
    return (int(match["epoch"]), match["traj"], int(match["frame"])) if match else None
