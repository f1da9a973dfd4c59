"""``radarsim generate``: synthetic RadarHD datasets, one trajectory per job.

The stages live beside this entry point: ``knobs`` (the knob registry: names, defaults, ranges),
``config`` (``GenerateConfig``, from the command line or a TOML file), ``seeds``, ``world``
(profile, scene, trajectory), ``pipeline`` (one trajectory, frame by frame), ``writer`` (staging,
publishing, the dataset's records) and ``runners`` (this process, local processes or Ray). Output
(the radarhd reader takes it unchanged; names in ``radarcore.layout``)::

    OUT/radar/R_<traj>_<i>.png   OUT/lidar/L_<traj>_<i>.png   OUT/multipath/M_<traj>_<i>.png
    OUT/meta/<traj>/poses.tum, config.json (resolved, with seeds), timings.json, done.json
    OUT/raw/<traj>.bin (DCA1000, with --write-bin)   OUT/generate.json   OUT/throughput.json

A trajectory is written to ``OUT/.staging/<traj>`` and moved into place only when complete, then
marked ``done.json``: an interrupted run never leaves a trajectory that looks finished, and a rerun
skips finished ones. Trajectories run in parallel on local processes, or on a Ray cluster.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from radarcore.errors import CommandError, PartialFailure, check_output_dir
from radarcore.layout import IMAGE_DIRS, STAGING_DIR, THROUGHPUT_FILE
from radarsim.dataset import runners, writer
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.pipeline import STAGES
from radarsim.dataset.world import check_inputs, radar_config


class TrajectoryError(PartialFailure):
    """Some trajectories failed (the others finished and were kept)."""

    def __init__(self, failures: dict[str, str], finished: int):
        self.failures = failures
        lines = "; ".join(f"trajectory {name}: {error}" for name, error in failures.items())
        super().__init__(f"{len(failures)} trajectories failed ({finished} finished and kept): {lines}. Rerun the same "
                         f"command to retry them")


def generate(config: GenerateConfig, progress: bool = True, config_file: Path | str | None = None,
             notify: Callable[[str], object] | None = None) -> dict:
    """Generate (or finish) a dataset; returns throughput and per-stage timings.

    Raises ``ValueError`` before any work, leaving ``out`` as it was, when ``out`` cannot be a
    dataset folder, an input is bad (the mesh and its material map included), the folder holds
    trajectories made with other settings or from input files that changed since (sha256 of every
    input file, ``config_file`` included, is recorded in ``generate.json``), or the disk cannot
    hold what the run writes; ``notify`` gets the run's estimate of disk and time first. A
    trajectory that fails does not stop the others; a ``TrajectoryError`` names it after they
    finish (finished ones are kept)."""
    out = Path(config.out)
    check_output_dir(out, "--out")
    check_inputs(config)
    hashes = writer.input_hashes(config, config_file)
    writer.check_existing(config, hashes)
    todo = writer.pending_trajectories(config)
    if todo:
        plan = estimate(config, todo)
        if notify:
            notify(plan.describe())
        plan.check_room()
    writer.write_generate_record(config, hashes)
    for k in todo:
        writer.remove_partial(out, config.trajectory_names()[k])
    started = time.perf_counter()
    payload = config.model_dump_json()
    with _frame_progress(config.frames * len(todo) if progress else 0) as advance:
        results, failures = _run(config, payload, todo, advance)
    summary = _summary(config, results, len(todo), time.perf_counter() - started)
    if results:
        writer.write_throughput(out, summary)
    if failures:
        raise TrajectoryError(failures, len(results))
    _remove_empty(out / STAGING_DIR)
    return summary


def _remove_empty(folder: Path) -> None:
    """Remove ``folder`` if it is an empty folder (``.staging`` after a run that finished)."""
    try:
        folder.rmdir()
    except OSError:
        pass  # absent, or it holds something


#: frame pairs/s of ``radarsim generate`` with its defaults (100k rays, 2 processes) on 2 cores
#: (docs: speed results, generation, 2026-12-15): the time estimate of a folder without a
#: ``throughput.json``
TYPICAL_FRAME_PAIRS_PER_S = (8.0, 10.0)
#: bytes of one frame's PNG by image folder, for the disk estimate before any frame is written
#: (measured ones replace them: a few hundred bytes to a few kB each)
TYPICAL_PNG_BYTES = {"radar": 4096, "lidar": 2048, "multipath": 1024}
#: bytes of a TUM pose line; files per trajectory besides its frames (meta, done marker)
POSE_LINE_BYTES, META_FILES = 80, 4
#: at most this many PNGs of a folder are measured for the estimate
MEASURED_PNGS = 200


@dataclass
class Estimate:
    """What a run into ``out`` will write and how long it may take: ``frames`` frame pairs
    (``frame_bytes`` each, on average) in ``files`` files taking ``bytes`` of the file system of
    ``folder`` (``out`` or its nearest existing ancestor), which has ``free`` bytes and
    ``free_files`` inodes free (None where it sets no limit), at ``rate`` frame pairs/s (low,
    high) measured in ``out`` (``measured``) or typical."""

    out: Path
    frames: int
    trajectories: int
    bytes: int
    files: int
    frame_bytes: int
    folder: Path
    free: int
    free_files: int | None
    rate: tuple[float, float]
    measured: bool

    def describe(self) -> str:
        low, high = (self.frames / r for r in self.rate[::-1])
        took = _duration(high) if self.measured or _duration(low) == _duration(high) else \
            f"{_duration(low)}–{_duration(high)}"
        rate = (f"{self.rate[0]:.2f} frame pairs/s, as the last run into this folder" if self.measured else
                f"{self.rate[0]:g}–{self.rate[1]:g} frame pairs/s, typical of 2 cores with 100k rays")
        return (f"{self.frames} frame pairs to generate ({self.trajectories} "
                f"{'trajectory' if self.trajectories == 1 else 'trajectories'}): about "
                f"{_size(self.bytes)} on disk ({_size(self.frame_bytes)} a frame pair; {_size(self.free)} free on "
                f"{self.folder}'s file system) and {'' if took.startswith('under') else 'about '}{took} at {rate}")

    def check_room(self) -> None:
        """Raise ``CommandError`` when the file system cannot hold the run (bytes or inodes)."""
        if self.bytes > self.free:
            raise CommandError(f"--out {self.out}: {self.frames} frame pairs need about {_size(self.bytes)} on disk "
                               f"({_size(self.frame_bytes)} a frame pair), but {self.folder}'s file system has "
                               f"{_size(self.free)} free; generate fewer --frames or --trajectories, or choose "
                               "another --out")
        if self.free_files is not None and self.files > self.free_files:
            raise CommandError(f"--out {self.out}: {self.frames} frame pairs need {self.files} files, but "
                               f"{self.folder}'s file system has room for {self.free_files} more; generate fewer "
                               "--frames or --trajectories, or choose another --out")


def estimate(config: GenerateConfig, todo: list[int]) -> Estimate:
    """The disk and time a run of trajectories ``todo`` takes: each frame's PNGs (their mean size
    in the folder where it has some, else ``TYPICAL_PNG_BYTES``) and DCA1000 frame (with
    ``write_bin``), each file rounded up to the file system's block, and the frame rate of the
    folder's ``throughput.json`` or ``TYPICAL_FRAME_PAIRS_PER_S``."""
    out = Path(config.out)
    folder = out
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    folder = folder.resolve()
    stats = os.statvfs(folder)
    block = stats.f_frsize or 4096

    def blocks(n: int) -> int:
        return -(-n // block) * block

    frame_bytes = sum(blocks(_png_bytes(out / sub, sub)) for sub in IMAGE_DIRS)
    total = files = 0
    for k in todo:
        bin_bytes = _bin_frame_bytes(config, k)
        total += config.frames * frame_bytes + blocks(config.frames * bin_bytes) + \
            blocks(config.frames * POSE_LINE_BYTES) + (META_FILES + 1) * block
        files += config.frames * len(IMAGE_DIRS) + META_FILES + (2 if bin_bytes else 0)
    frames = config.frames * len(todo)
    rate, measured = TYPICAL_FRAME_PAIRS_PER_S, False
    try:
        measured_rate = float(json.loads((out / THROUGHPUT_FILE).read_text())["frame_pairs_per_s"])
        if measured_rate > 0:
            rate, measured = (measured_rate, measured_rate), True
    except (OSError, ValueError, KeyError, TypeError):
        pass  # no earlier run here: the typical rate
    return Estimate(out, frames, len(todo), total, files, total // max(frames, 1), folder,
                    shutil.disk_usage(folder).free, stats.f_favail if stats.f_files else None, rate, measured)


def _bin_frame_bytes(config: GenerateConfig, k: int) -> int:
    """Bytes of one frame of trajectory ``k``'s DCA1000 capture: 0 without one; the first TDM loop's
    chirps, or every chirp of the frame (``"full"``), × RX × samples × 4 (int16 I and Q)."""
    if config.write_bin in (False, None, "off"):
        return 0
    radar = radar_config(config, k)
    chirps = radar.chirps_per_frame if config.write_bin == "full" else len(radar.tx_order)
    return chirps * radar.rx_channels * radar.adc_samples * 4


def _png_bytes(folder: Path, sub: str) -> int:
    """The mean size of up to ``MEASURED_PNGS`` of the PNGs in ``folder``, else the typical one."""
    sizes = []
    if folder.is_dir():
        with os.scandir(folder) as entries:
            for entry in entries:
                if entry.name.endswith(".png") and entry.is_file():
                    sizes.append(entry.stat().st_size)
                    if len(sizes) >= MEASURED_PNGS:
                        break
    return round(sum(sizes) / len(sizes)) if sizes else TYPICAL_PNG_BYTES[sub]


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} PB"


def _duration(seconds: float) -> str:
    if seconds < 60:
        return "under a minute"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h" if seconds < 172_800 else f"{seconds / 86_400:.1f} days"


def _run(config: GenerateConfig, payload: str, todo: list[int], advance) -> tuple[list[dict], dict[str, str]]:
    """The trajectories ``todo`` on Ray, in this process (one worker or one trajectory) or on local
    processes: (timings of the finished ones, error by failed trajectory name)."""
    if not todo:
        return [], {}
    if config.ray_address:
        return runners.run_ray(config, payload, todo, advance), {}
    if config.workers == 1 or len(todo) == 1:
        return runners.run_here(config, payload, todo, advance)
    return runners.run_processes(config, payload, todo, advance)


@contextmanager
def _frame_progress(total_frames: int):
    """A rich progress bar over ``total_frames`` (none for 0); yields ``advance(frames)``."""
    if not total_frames:
        yield lambda n: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn("generating frames"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    task = bar.add_task("frames", total=total_frames)
    bar.start()
    try:
        yield lambda n: bar.update(task, advance=n)
    finally:
        bar.stop()


def _summary(config: GenerateConfig, results: list[dict], attempted: int, elapsed: float) -> dict:
    """Throughput and stage totals [s] of a run that took on ``attempted`` trajectories."""
    frames = sum(r["frames"] for r in results)
    stage_totals = {s: sum(r[s] for r in results) for s in STAGES}
    busy = sum(stage_totals.values()) or 1.0
    return {"trajectories_generated": len(results), "trajectories_skipped": config.trajectories - attempted,
            "frames": frames, "elapsed_s": elapsed, "frame_pairs_per_s": frames / elapsed if elapsed else 0.0,
            "stage_seconds": stage_totals, "stage_share": {s: v / busy for s, v in stage_totals.items()},
            "workers": config.workers if not config.ray_address else "ray"}
