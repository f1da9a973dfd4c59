"""Writing a generated dataset (layout in ``radarhd.layout``): each trajectory is written to
``OUT/.staging/<traj>`` and moved into place only when complete, then marked ``done.json``, so an
interrupted run never leaves a trajectory that looks finished and a rerun skips finished ones.
Also the dataset's records: ``generate.json`` (the command's resolved config), ``throughput.json``
and the check that a rerun uses the settings the folder was made with."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np

from radarhd.layout import (
    CONFIG_FILE,
    DONE_FILE,
    GENERATE_FILE,
    IMAGE_DIRS,
    LIDAR_DIR,
    META_DIR,
    MULTIPATH_DIR,
    POSES_FILE,
    RADAR_DIR,
    STAGING_DIR,
    THROUGHPUT_FILE,
    TIMINGS_FILE,
    capture_paths,
    frame_glob,
    lidar_name,
    meta_dir,
    multipath_name,
    radar_name,
)
from radarsim.dataset.config import RUN_SETTINGS, GenerateConfig

_STAGED_BIN, _STAGED_CFG = "raw.bin", "raw.cfg"  #: a staged trajectory's capture, before it is named


def open_staging(out: Path, name: str) -> Path:
    """A fresh staging folder for trajectory ``name`` (anything left by an interrupted run is removed)."""
    stage = out / STAGING_DIR / name
    shutil.rmtree(stage, ignore_errors=True)
    for sub in (*IMAGE_DIRS, META_DIR):
        (stage / sub).mkdir(parents=True, exist_ok=True)
    return stage


def write_frame(stage: Path, name: str, i: int, radar_image: np.ndarray, lidar_image: np.ndarray,
                multipath_image: np.ndarray, adc_codes: np.ndarray | None = None) -> None:
    """Frame ``i``'s images (uint8: radar ``[256, 64]``, lidar and multipath ``[256, 512]``) and,
    with ``adc_codes`` ``[chirp, rx, sample]``, its DCA1000 frame appended to the staged capture."""
    from radarhd.data import write_png
    from radarsim.radar.dca1000 import write_bin

    write_png(stage / RADAR_DIR / radar_name(name, i), radar_image)
    write_png(stage / LIDAR_DIR / lidar_name(name, i), lidar_image)
    write_png(stage / MULTIPATH_DIR / multipath_name(name, i), multipath_image)
    if adc_codes is not None:
        write_bin(stage / _STAGED_BIN, adc_codes[None], append=i > 0)


def capture_profile(radar, frames: int):
    """The profile of a ``--write-bin`` capture: the radar's, one TDM loop per frame (the chirps
    the images are made from), ``frames`` frames; written beside the ``.bin`` as ``<traj>.cfg``."""
    return radar.model_copy(update={"loops_per_frame": 1, "frames_per_capture": frames})


def write_trajectory_meta(stage: Path, trajectory, resolved: dict, timings: dict, capture=None) -> None:
    """The staged trajectory's poses, resolved config and stage timings [s], and with ``capture``
    (its ``capture_profile``) the capture's ``.cfg``."""
    trajectory.write_tum(stage / META_DIR / POSES_FILE)
    if capture is not None:
        (stage / _STAGED_CFG).write_text(capture.to_ti_cfg())
    (stage / META_DIR / CONFIG_FILE).write_text(json.dumps(resolved, indent=1, default=str) + "\n")
    (stage / META_DIR / TIMINGS_FILE).write_text(json.dumps(timings, indent=1) + "\n")


def capture_record(name: str) -> str:
    """Where a trajectory's capture profile lies, relative to the dataset (recorded in its config.json)."""
    return capture_paths(Path(), name)[1].as_posix()


def publish(stage: Path, out: Path, name: str, with_bin: bool) -> None:
    """Move a finished trajectory into place, then mark it done (the marker is written last)."""
    for sub in IMAGE_DIRS:
        (out / sub).mkdir(parents=True, exist_ok=True)
        for f in (stage / sub).iterdir():
            f.replace(out / sub / f.name)
    meta = meta_dir(out, name)
    shutil.rmtree(meta, ignore_errors=True)
    meta.parent.mkdir(parents=True, exist_ok=True)
    (stage / META_DIR).replace(meta)
    if with_bin:
        bin_path, cfg_path = capture_paths(out, name)
        bin_path.parent.mkdir(exist_ok=True)
        (stage / _STAGED_CFG).replace(cfg_path)
        (stage / _STAGED_BIN).replace(bin_path)
    (meta / DONE_FILE).write_text(json.dumps({"finished": time.time()}) + "\n")
    shutil.rmtree(stage, ignore_errors=True)


def remove_partial(out: Path, name: str) -> None:
    """Frames of a trajectory whose publishing was interrupted (moved into place, no done.json)."""
    for sub in IMAGE_DIRS:
        for f in (out / sub).glob(frame_glob(sub, name)) if (out / sub).exists() else []:
            f.unlink()


def is_done(out: Path, name: str) -> bool:
    return (meta_dir(out, name) / DONE_FILE).exists()


def pending_trajectories(config: GenerateConfig) -> list[int]:
    """Indices of the trajectories not yet finished."""
    out = Path(config.out)
    return [k for k, name in enumerate(config.trajectory_names()) if not is_done(out, name)]


def check_existing(config: GenerateConfig) -> None:
    """Refuse to add to a dataset made with other settings (its generate.json would then lie)."""
    path = Path(config.out) / GENERATE_FILE
    if not path.is_file():
        return
    try:
        before = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: unreadable ({exc}); remove it if the folder holds no finished trajectory") from None
    now = json.loads(config.model_dump_json())
    differ = sorted(k for k in set(before) | set(now) if k not in RUN_SETTINGS and before.get(k) != now.get(k))
    first = before.get("first_name", config.first_name)
    done = [str(first + k) for k in range(before.get("trajectories", 0)) if is_done(Path(config.out), str(first + k))]
    if differ and done:
        changes = ", ".join(f"{key} {before.get(key)!r} → {now.get(key)!r}" for key in differ)
        raise ValueError(f"{config.out} already holds {len(done)} trajectories generated with other settings "
                         f"({changes}); rerun with the same settings to finish it, or choose another --out")


def write_generate_record(config: GenerateConfig) -> None:
    """``OUT/generate.json``: the resolved config. A rerun with more (or fewer) trajectories keeps
    the largest count on record."""
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    previous = out / GENERATE_FILE
    recorded = config
    if previous.is_file():
        before = json.loads(previous.read_text()).get("trajectories", 0)
        recorded = config.model_copy(update={"trajectories": max(before, config.trajectories)})
    previous.write_text(recorded.model_dump_json(indent=1) + "\n")


def write_throughput(out: Path, summary: dict) -> None:
    (out / THROUGHPUT_FILE).write_text(json.dumps(summary, indent=1) + "\n")
