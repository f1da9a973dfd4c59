"""Where trajectories run: in this process, on local processes (spawned, watched: they exit with
their parent, and a crashed one costs only its trajectory), or on a Ray cluster. Each runner takes
the config as JSON and trajectory indices, calls ``advance(frames)`` as frames finish, and returns
the trajectories' timings (and, locally, the failures by trajectory name)."""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.pipeline import generate_trajectory, share_cores

Advance = Callable[[int], object]
PARENT_POLL_S = 0.5  #: how often a worker checks that its parent is alive [s]
POOL_POLL_S = 0.2  #: how often the parent collects progress and finished trajectories [s]


class _CallbackQueue:
    """A progress queue that calls back at once (trajectories in this process)."""

    def __init__(self, callback: Advance):
        self.callback = callback

    def put(self, n: int) -> None:
        self.callback(n)


def run_here(config: GenerateConfig, payload: str, todo: list[int], advance: Advance
             ) -> tuple[list[dict], dict[str, str]]:
    """Trajectories one after the other in this process; one that raises is reported and the
    others go on."""
    queue = _CallbackQueue(advance)
    results: list[dict] = []
    failures: dict[str, str] = {}
    for k in todo:
        try:
            results.append(generate_trajectory(payload, k, queue))
        except (ValueError, RuntimeError, OSError) as exc:  # reported; the other trajectories go on
            failures[config.trajectory_names()[k]] = f"{type(exc).__name__}: {exc}"
    return results, failures


_PROGRESS = None  #: the progress queue of a worker process (set by _worker_init)


def _worker_init(queue, parent_pid: int, processes: int) -> None:
    """In each worker: remember the progress queue, take its share of the cores, and exit as soon
    as the parent is gone (a killed ``radarsim generate`` must not leave its workers running)."""
    import threading

    global _PROGRESS
    _PROGRESS = queue
    share_cores(processes)

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(PARENT_POLL_S)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _worker_trajectory(payload: str, k: int) -> dict:
    return generate_trajectory(payload, k, _PROGRESS)


def run_processes(config: GenerateConfig, payload: str, todo: list[int], advance: Advance, job=None
                  ) -> tuple[list[dict], dict[str, str]]:
    """Trajectories on local processes (spawned: Dr.Jit / LLVM state must not be forked). A
    trajectory that raises is reported and the others go on. A worker that dies (a crash in a
    native library) breaks the pool: the trajectories it took down are retried one per process,
    so only the one that crashes is lost. ``job(payload, k)`` runs one trajectory (default: generate it)."""
    job = job or _worker_trajectory
    results, failures, broken = _pool_pass(config, payload, todo, advance, config.workers, job)
    for k in broken:
        retried, failed, again = _pool_pass(config, payload, [k], advance, 1, job)
        results += retried
        failures.update(failed)
        if again:
            failures[config.trajectory_names()[k]] = "its worker process died (a crash in a native library, killed, " \
                                                     "or out of memory)"
    return results, failures


def _pool_pass(config: GenerateConfig, payload: str, todo: list[int], advance: Advance, workers: int, job
               ) -> tuple[list[dict], dict[str, str], list[int]]:
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    queue = ctx.SimpleQueue()
    results: list[dict] = []
    failures: dict[str, str] = {}
    broken: list[int] = []

    def drain() -> None:
        while not queue.empty():
            advance(queue.get())

    processes = min(workers, len(todo))
    with ProcessPoolExecutor(processes, mp_context=ctx, initializer=_worker_init,
                             initargs=(queue, os.getpid(), processes)) as pool:
        futures = {pool.submit(job, payload, k): k for k in todo}
        remaining = set(futures)
        while remaining:
            drain()
            for future in [f for f in remaining if f.done()]:
                remaining.discard(future)
                try:
                    results.append(future.result())
                except BrokenProcessPool:
                    broken.append(futures[future])
                except Exception as exc:  # noqa: BLE001 - reported per trajectory, the others go on
                    failures[config.trajectory_names()[futures[future]]] = f"{type(exc).__name__}: {exc}"
            time.sleep(POOL_POLL_S)
        drain()
    return results, failures, sorted(broken)


def run_ray(config: GenerateConfig, payload: str, todo: list[int], advance: Advance) -> list[dict]:
    """Trajectories as Ray tasks (one CPU each) on ``config.ray_address`` ('local': a cluster
    started here with ``workers`` CPUs, shut down afterwards)."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError("the Ray path needs Ray: pip install 'radarsim-radarhd[ray]' (or pip install ray)") from exc
    started_here = not ray.is_initialized()
    if started_here:
        if config.ray_address == "local":
            ray.init(num_cpus=config.workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=config.ray_address, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(generate_trajectory)
        pending = {remote.remote(payload, k): k for k in todo}
        results = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                result = ray.get(ref)
                results.append(result)
                advance(result["frames"])
                pending.pop(ref)
        return results
    finally:
        if started_here:
            ray.shutdown()
