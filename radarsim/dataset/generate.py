"""``radarsim generate``: synthetic RadarHD datasets, one trajectory per job.

The stages live beside this entry point: ``knobs`` (realism knobs and their defaults),
``config`` (``GenerateConfig``, from the command line or a TOML file), ``seeds``, ``world``
(profile, scene, trajectory), ``pipeline`` (one trajectory, frame by frame), ``writer`` (staging,
publishing, the dataset's records) and ``runners`` (this process, local processes or Ray). Output
(the radarhd reader takes it unchanged; names in ``radarhd.layout``)::

    OUT/radar/R_<traj>_<i>.png   OUT/lidar/L_<traj>_<i>.png   OUT/multipath/M_<traj>_<i>.png
    OUT/meta/<traj>/poses.tum, config.json (resolved, with seeds), timings.json, done.json
    OUT/raw/<traj>.bin (DCA1000, with --write-bin)   OUT/generate.json   OUT/throughput.json

A trajectory is written to ``OUT/.staging/<traj>`` and moved into place only when complete, then
marked ``done.json``: an interrupted run never leaves a trajectory that looks finished, and a rerun
skips finished ones. Trajectories run in parallel on local processes, or on a Ray cluster.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

from radarhd.cli_support import PartialFailure
from radarsim.dataset import runners, writer
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.pipeline import STAGES
from radarsim.dataset.world import check_inputs


class TrajectoryError(PartialFailure):
    """Some trajectories failed (the others finished and were kept)."""

    def __init__(self, failures: dict[str, str], finished: int):
        self.failures = failures
        lines = "; ".join(f"trajectory {name}: {error}" for name, error in failures.items())
        super().__init__(f"{len(failures)} trajectories failed ({finished} finished and kept): {lines}. Rerun the same "
                         f"command to retry them")


def generate(config: GenerateConfig, progress: bool = True) -> dict:
    """Generate (or finish) a dataset; returns throughput and per-stage timings.

    Raises ``ValueError`` before any work when an input is bad or the folder holds trajectories
    made with other settings. A trajectory that fails does not stop the others; a
    ``TrajectoryError`` names it after they finish (finished ones are kept)."""
    out = Path(config.out)
    writer.check_existing(config)
    check_inputs(config)
    writer.write_generate_record(config)
    todo = writer.pending_trajectories(config)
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
    return summary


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
