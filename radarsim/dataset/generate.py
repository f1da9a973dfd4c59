"""``radarsim generate``: synthetic RadarHD datasets, one trajectory per job.

Per frame: pose → ray tracing (paths) → FMCW synthesis of the single- and multi-bounce paths
(summed, then the receiver: leakage, noise, ADC) → DSP → radar image, multipath label; lidar scan
→ lidar image. Output (the radarhd reader takes it unchanged)::

    OUT/radar/R_<traj>_<i>.png   OUT/lidar/L_<traj>_<i>.png   OUT/multipath/M_<traj>_<i>.png
    OUT/meta/<traj>/poses.tum, config.json (resolved, with seeds), timings.json, done.json
    OUT/raw/<traj>.bin (DCA1000, with --write-bin)

A trajectory is written to ``OUT/.staging/<traj>`` and moved into place only when complete, then
marked ``done.json``: an interrupted run never leaves a trajectory that looks finished, and a rerun
skips finished ones. Trajectories run in parallel on local processes, or on a Ray cluster.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

STAGES = ("tracing", "synthesis", "lidar", "dsp", "writing")
#: receiver impairments a dataset may override or randomise (``receiver.<name>``)
RECEIVER_KNOBS = ("leakage_db", "leakage_length_m", "phase_noise_rad_rms", "channel_gain_rms_db",
                  "channel_phase_rms_deg")


#: Knob values that make synthetic radar frames look like real RadarHD captures (chosen by
#: ``benchmarks/realism_sweep.py`` against the real training set, see docs/architecture.md):
#: on by default, ``realism_defaults=False`` (``--no-realism-defaults``) gives the datasheet physics.
#: Best of 30 candidates over four rounds (realism distance 2.24 → 1.27). The noise figure is an
#: effective one: 10 dB above the AWR1843 datasheet's 15 dB, standing for the noise sources the
#: model lacks (LO phase noise skirts, spurs, interference).
REALISM_DEFAULTS: dict[str, float] = {
    "office.roughness_scale": 3.0,
    "office.diffuse_scale": 2.0,
    "receiver.channel_phase_rms_deg": 60.0,
    "receiver.channel_gain_rms_db": 3.0,
    "radar.noise_figure_db": 25.0,
}


def _knob_groups() -> dict[str, set[str]]:
    from dataclasses import fields

    from radarsim.radar.config import RadarConfig
    from radarsim.scene.office import OfficeConfig

    return {"office": {f.name for f in fields(OfficeConfig)} - {"seed"}, "receiver": set(RECEIVER_KNOBS),
            "radar": set(RadarConfig.model_fields)}


def _check_knobs(values: dict) -> dict:
    groups = _knob_groups()
    for key in values:
        group, _, name = key.partition(".")
        if group not in groups or name not in groups[group]:
            known = ", ".join(f"{g}.{n}" for g in ("office", "receiver") for n in sorted(groups[g]))
            receiver = "|".join(RECEIVER_KNOBS)
            raise ValueError(f"unknown knob {key!r}: use office.<OfficeConfig field>, receiver.<{receiver}> or "
                             f"radar.<RadarConfig field> (e.g. {known}, radar.noise_figure_db)")
    return values


class GenerateConfig(BaseModel):
    """Everything that decides a generated dataset; written (resolved) next to every trajectory."""

    model_config = ConfigDict(extra="forbid")

    out: str
    preset: str = Field("office_default", description="office preset name or TOML (ignored with mesh)")
    realism_defaults: bool = Field(True, description="start from REALISM_DEFAULTS (tuned to real captures)")
    overrides: dict[str, float] | None = Field(None, description="knobs replacing the defaults, by dotted name: "
                                                                "office.diffuse_scale, receiver.leakage_db, "
                                                                "radar.noise_figure_db …")
    randomise: dict[str, tuple[float, float]] | None = Field(
        None, description="domain randomisation: knob → (low, high), drawn uniformly per trajectory (after overrides)")
    mesh: str | None = Field(None, description="user mesh or Mitsuba XML scene instead of a procedural office")
    materials: str | None = Field(None, description="TOML mapping mesh names to radar materials")
    trajectories: int = Field(2, ge=1)
    frames: int = Field(200, ge=1, description="frames per trajectory (one per radar frame period)")
    first_name: int = Field(900, ge=0, description="trajectory names count up from here")
    seed: int = 0
    rays: int = Field(100_000, ge=1000)
    max_depth: int = Field(3, ge=1, le=6)
    sensor_height_m: float = 1.0
    static: bool = Field(False, description="static viewpoints instead of walks")
    poses: list[str] | None = Field(None, description="TUM files, one per trajectory, replacing generated walks")
    radar_cfg: str | None = Field(None, description="TI mmWave SDK .cfg (default: RadarHD's AWR1843 profile)")
    write_bin: bool = False
    workers: int = Field(2, ge=1)
    ray_address: str | None = Field(None, description="Ray cluster address ('auto', 'ray://…' or 'local')")

    @field_validator("overrides")
    @classmethod
    def _overrides(cls, v):
        return _check_knobs(v) if v else v

    @field_validator("randomise")
    @classmethod
    def _randomise(cls, v):
        if v:
            _check_knobs(v)
            for key, (low, high) in v.items():
                if not low <= high:
                    raise ValueError(f"randomise {key}: low {low} > high {high}")
        return v

    def trajectory_names(self) -> list[str]:
        return [str(self.first_name + k) for k in range(self.trajectories)]

    def knobs(self, k: int) -> dict[str, dict[str, float]]:
        """The knob values of trajectory ``k`` grouped by ``office`` / ``receiver`` / ``radar``:
        realism defaults, overrides, then this trajectory's draw of the randomised ones (seeded, so
        reruns agree)."""
        values = {**(REALISM_DEFAULTS if self.realism_defaults else {}), **(self.overrides or {})}
        if self.randomise:
            rng = np.random.default_rng(_seed(self.seed, k, 6))
            for key in sorted(self.randomise):
                low, high = self.randomise[key]
                values[key] = float(rng.uniform(low, high))
        grouped: dict[str, dict[str, float]] = {"office": {}, "receiver": {}, "radar": {}}
        for key, value in values.items():
            group, _, name = key.partition(".")
            grouped[group][name] = value
        return grouped


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([p & 0xFFFFFFFF for p in parts]).generate_state(1)[0])


def office_seed(config: GenerateConfig, k: int) -> int | None:
    """The seed of trajectory ``k``'s procedural office: preset seed + 1000 · seed + k (None for a mesh)."""
    if config.mesh:
        return None
    from radarsim.scene.office import load_preset

    return load_preset(config.preset).seed + config.seed * 1000 + k


def radar_config(config: GenerateConfig, k: int):
    """The radar profile of trajectory ``k``: the ``.cfg`` (or RadarHD's), then its ``radar.*`` knobs."""
    from radarsim.radar.config import RadarConfig

    radar = RadarConfig.from_ti_cfg(config.radar_cfg) if config.radar_cfg else RadarConfig()
    knobs = config.knobs(k)["radar"]
    return RadarConfig.model_validate({**radar.model_dump(), **knobs}) if knobs else radar


def build_world(config: GenerateConfig, k: int):
    """(scene, obstacles for walking, floor extent, description) of trajectory ``k``."""
    from radarsim.scene.meshes import load_scene
    from radarsim.scene.office import generate_office, load_preset

    if config.mesh:
        scene = load_scene(config.mesh, config.materials)
        lo, hi = scene.vertices_m.min(axis=0), scene.vertices_m.max(axis=0)
        obstacles = []
        for m in range(len(scene.mesh_names)):
            v = scene.vertices_m[scene.faces[scene.face_mesh == m]].reshape(-1, 3)
            obstacles.append((v[:, :2].min(0) - lo[:2], v[:, :2].max(0) - lo[:2], v[:, 2].min(), v[:, 2].max()))
        band = [(a, b) for a, b, z0, z1 in obstacles if z1 > lo[2] + 0.2 and z0 < lo[2] + 2.0 and
                (b - a).min() < 0.9 * (hi[:2] - lo[:2]).min()]
        return scene, band, tuple(hi[:2] - lo[:2]), lo
    from dataclasses import replace

    office_config = replace(load_preset(config.preset), **config.knobs(k)["office"])
    office = generate_office(replace(office_config, seed=office_seed(config, k)))
    return office.scene(), office.obstacles_2d(), (office.config.width_m, office.config.depth_m), np.zeros(3)


def read_poses(config: GenerateConfig, k: int):
    """Trajectory ``k``'s TUM pose file, checked (finite, increasing times, unit quaternions) and
    cut to ``frames``; a shorter file is an error, not a shorter trajectory."""
    from radarsim.scene.trajectory import Trajectory

    if len(config.poses) != config.trajectories:
        raise ValueError(f"--poses gives {len(config.poses)} files for {config.trajectories} trajectories; give one "
                         f"pose file per trajectory (or --trajectories {len(config.poses)})")
    trajectory = Trajectory.read_tum(config.poses[k])
    if len(trajectory) < config.frames:
        raise ValueError(f"{config.poses[k]}: {len(trajectory)} poses for {config.frames} frames; pass --frames "
                         f"{len(trajectory)} or a longer pose file")
    return Trajectory(trajectory.times_s[: config.frames], trajectory.positions_m[: config.frames],
                      trajectory.yaw_rad[: config.frames])


def trajectory_for(config: GenerateConfig, k: int, obstacles, extent, origin, frame_period_s: float = 0.05):
    """Trajectory ``k``: its pose file, or a seeded walk (or static viewpoint) with one pose per
    radar frame (``frame_period_s``, the profile's frame period)."""
    from radarsim.scene.trajectory import WalkConfig, static_trajectory, walk

    if config.poses:
        return read_poses(config, k)
    walk_config = WalkConfig(duration_s=config.frames * frame_period_s, rate_hz=1.0 / frame_period_s,
                             sensor_height_m=config.sensor_height_m, seed=_seed(config.seed, k, 1))
    trajectory = walk(obstacles, extent, walk_config)
    trajectory.positions_m[:, :2] += origin[:2]
    trajectory.positions_m[:, 2] += origin[2]
    if config.static:
        rng = np.random.default_rng(_seed(config.seed, k, 2))
        i = rng.integers(len(trajectory))
        return static_trajectory(trajectory.positions_m[i], np.degrees(trajectory.yaw_rad[i]), config.frames,
                                 rate_hz=1.0 / frame_period_s)
    return trajectory


def generate_trajectory(config_json: str, k: int, progress=None) -> dict:
    """Generate trajectory ``k`` of the dataset into place; returns its stage timings [s]."""
    from radarhd.data import write_png
    from radarsim.propagation.lidar import LidarConfig, lidar_image, scan
    from radarsim.propagation.tracing import RadarPose, TracerSettings, trace
    from radarsim.radar.dca1000 import write_bin
    from radarsim.radar.dsp import radarhd_radar_image, range_azimuth_heatmap
    from radarsim.radar.labels import multipath_label_image, share_from_signals, split_signals
    from radarsim.radar.synthesis import ReceiverOptions, Synthesizer

    config = GenerateConfig.model_validate_json(config_json)
    name = config.trajectory_names()[k]
    out = Path(config.out)
    stage = out / ".staging" / name
    shutil.rmtree(stage, ignore_errors=True)
    for sub in ("radar", "lidar", "multipath", "meta"):
        (stage / sub).mkdir(parents=True, exist_ok=True)
    timings = dict.fromkeys(STAGES, 0.0)
    clock = time.perf_counter

    t0 = clock()
    radar = radar_config(config, k)
    scene, obstacles, extent, origin = build_world(config, k)
    trajectory = trajectory_for(config, k, obstacles, extent, origin, radar.frame_period_s)
    knobs = config.knobs(k)
    threads = 1 if config.workers > 1 else (os.cpu_count() or 1)
    synth = Synthesizer(radar, options=ReceiverOptions(seed=_seed(config.seed, k, 3), threads=threads,
                                                       **knobs["receiver"]))
    lidar_config = LidarConfig(seed=_seed(config.seed, k, 4))
    timings["setup"] = clock() - t0
    bin_path = stage / "raw.bin"
    for i in range(len(trajectory)):
        pose = RadarPose(trajectory.positions_m[i], trajectory.rotation(i), trajectory.velocity(i))
        frame_time = float(trajectory.times_s[i])
        t = clock()
        traced = trace(scene, pose, radar.wavelength_m, TracerSettings(rays=config.rays, max_depth=config.max_depth,
                                                                        seed=_seed(config.seed, k, 5, i)))
        timings["tracing"] += clock() - t
        t = clock()
        single, multi = split_signals(synth, traced.paths, frame_time)
        codes = synth.receive(single + multi, "first_loop", frame_time)
        timings["synthesis"] += clock() - t
        t = clock()
        points = scan(scene, pose, lidar_config, frame_index=i)
        lidar = lidar_image(points)
        timings["lidar"] += clock() - t
        t = clock()
        heatmap = range_azimuth_heatmap(codes, radar)
        radar_image = radarhd_radar_image(heatmap, radar)
        label = multipath_label_image(heatmap, share_from_signals(single, multi, radar), radar)
        timings["dsp"] += clock() - t
        t = clock()
        write_png(stage / "radar" / f"R_{name}_{i}.png", radar_image)
        write_png(stage / "lidar" / f"L_{name}_{i}.png", lidar)
        write_png(stage / "multipath" / f"M_{name}_{i}.png", label)
        if config.write_bin:
            write_bin(bin_path, codes[None], append=i > 0)
        timings["writing"] += clock() - t
        if progress is not None:
            progress.put(1)
    trajectory.write_tum(stage / "meta" / "poses.tum")
    capture = capture_profile(radar, len(trajectory))
    if config.write_bin:
        (stage / "raw.cfg").write_text(capture.to_ti_cfg())
    resolved = {"generate": json.loads(config_json), "trajectory": name, "index": k, "radar": radar.model_dump(),
                "seeds": {"office": office_seed(config, k), "walk": _seed(config.seed, k, 1),
                          "receiver": _seed(config.seed, k, 3), "lidar": _seed(config.seed, k, 4),
                          "tracer": f"seed_sequence({config.seed}, {k}, 5, frame)"},
                "knobs": knobs, "frames": len(trajectory), "scene_triangles": scene.n_faces,
                "materials": scene.material_names(), "dca1000_chirps_per_frame": capture.chirps_per_frame,
                "dca1000_cfg": f"raw/{name}.cfg" if config.write_bin else None}
    (stage / "meta" / "config.json").write_text(json.dumps(resolved, indent=1, default=str) + "\n")
    (stage / "meta" / "timings.json").write_text(json.dumps(timings, indent=1) + "\n")
    _publish(stage, out, name, config.write_bin)
    return {"trajectory": name, "frames": len(trajectory), **timings}


def capture_profile(radar, frames: int):
    """The profile of a ``--write-bin`` capture: the radar's, one TDM loop per frame (the chirps
    the images are made from), ``frames`` frames; written beside the ``.bin`` as ``<traj>.cfg``."""
    return radar.model_copy(update={"loops_per_frame": 1, "frames_per_capture": frames})


def _publish(stage: Path, out: Path, name: str, with_bin: bool) -> None:
    """Move a finished trajectory into place, then mark it done (the marker is written last)."""
    for sub in ("radar", "lidar", "multipath"):
        (out / sub).mkdir(parents=True, exist_ok=True)
        for f in (stage / sub).iterdir():
            f.replace(out / sub / f.name)
    meta = out / "meta" / name
    shutil.rmtree(meta, ignore_errors=True)
    meta.parent.mkdir(parents=True, exist_ok=True)
    (stage / "meta").replace(meta)
    if with_bin:
        (out / "raw").mkdir(exist_ok=True)
        (stage / "raw.cfg").replace(out / "raw" / f"{name}.cfg")
        (stage / "raw.bin").replace(out / "raw" / f"{name}.bin")
    (meta / "done.json").write_text(json.dumps({"finished": time.time()}) + "\n")
    shutil.rmtree(stage, ignore_errors=True)


def _remove_partial(out: Path, name: str) -> None:
    """Frames of a trajectory whose publishing was interrupted (moved into place, no done.json)."""
    for sub, prefix in (("radar", "R"), ("lidar", "L"), ("multipath", "M")):
        for f in (out / sub).glob(f"{prefix}_{name}_*.png") if (out / sub).exists() else []:
            f.unlink()


def pending_trajectories(config: GenerateConfig) -> list[int]:
    out = Path(config.out)
    return [k for k, name in enumerate(config.trajectory_names()) if not (out / "meta" / name / "done.json").exists()]


#: settings that do not change the data: a rerun may differ in these (``trajectories`` may grow)
RUN_SETTINGS = frozenset({"out", "workers", "ray_address", "trajectories"})


def check_inputs(config: GenerateConfig) -> None:
    """Everything that can be checked before any work: the radar profile of every trajectory, its
    array, and every pose file (an error names the file; no worker is started)."""
    from radarsim.radar.dsp import check_radarhd_array

    for k in range(config.trajectories):
        radar = radar_config(config, k)
        try:
            check_radarhd_array(radar)
        except ValueError as exc:
            raise ValueError(f"{config.radar_cfg or 'radar profile'}: {exc}") from None
        if config.poses:
            read_poses(config, k)


def check_existing(config: GenerateConfig) -> None:
    """Refuse to add to a dataset made with other settings (its generate.json would then lie)."""
    path = Path(config.out) / "generate.json"
    if not path.is_file():
        return
    try:
        before = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: unreadable ({exc}); remove it if the folder holds no finished trajectory") from None
    now = json.loads(config.model_dump_json())
    differ = sorted(k for k in set(before) | set(now) if k not in RUN_SETTINGS and before.get(k) != now.get(k))
    first = before.get("first_name", config.first_name)
    done = [str(first + k) for k in range(before.get("trajectories", 0))
            if (Path(config.out) / "meta" / str(first + k) / "done.json").exists()]
    if differ and done:
        changes = ", ".join(f"{key} {before.get(key)!r} → {now.get(key)!r}" for key in differ)
        raise ValueError(f"{config.out} already holds {len(done)} trajectories generated with other settings "
                         f"({changes}); rerun with the same settings to finish it, or choose another --out")


def generate(config: GenerateConfig, progress: bool = True) -> dict:
    """Generate (or finish) a dataset; returns throughput and per-stage timings.

    Raises ``ValueError`` before any work when an input is bad or the folder holds trajectories
    made with other settings. A trajectory that fails does not stop the others; the error names
    it after they finish (finished ones are kept)."""
    out = Path(config.out)
    check_existing(config)
    check_inputs(config)
    out.mkdir(parents=True, exist_ok=True)
    previous = out / "generate.json"
    recorded = config
    if previous.is_file():  # a rerun with more (or fewer) trajectories keeps the largest count on record
        before = json.loads(previous.read_text()).get("trajectories", 0)
        recorded = config.model_copy(update={"trajectories": max(before, config.trajectories)})
    (out / "generate.json").write_text(recorded.model_dump_json(indent=1) + "\n")
    todo = pending_trajectories(config)
    for k in todo:
        _remove_partial(out, config.trajectory_names()[k])
    started = time.perf_counter()
    results: list[dict] = []
    total_frames = config.frames * len(todo)
    bar = task = None
    if progress and todo:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        bar = Progress(TextColumn("generating frames"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        task = bar.add_task("frames", total=total_frames)
        bar.start()
    payload = config.model_dump_json()
    failures: dict[str, str] = {}
    try:
        if not todo:
            results = []
        elif config.ray_address:
            results = _run_ray(config, payload, todo, lambda n: bar and bar.update(task, advance=n))
        elif config.workers == 1 or len(todo) == 1:
            queue = _LocalQueue(lambda n: bar and bar.update(task, advance=n))
            for k in todo:
                try:
                    results.append(generate_trajectory(payload, k, queue))
                except (ValueError, RuntimeError, OSError) as exc:  # reported; the other trajectories go on
                    failures[config.trajectory_names()[k]] = f"{type(exc).__name__}: {exc}"
        else:
            results, failures = _run_processes(config, payload, todo, lambda n: bar and bar.update(task, advance=n))
    finally:
        if bar:
            bar.stop()
    elapsed = time.perf_counter() - started
    frames = sum(r["frames"] for r in results)
    stage_totals = {s: sum(r[s] for r in results) for s in STAGES}
    busy = sum(stage_totals.values()) or 1.0
    summary = {"trajectories_generated": len(results), "trajectories_skipped": config.trajectories - len(todo),
               "frames": frames, "elapsed_s": elapsed, "frame_pairs_per_s": frames / elapsed if elapsed else 0.0,
               "stage_seconds": stage_totals, "stage_share": {s: v / busy for s, v in stage_totals.items()},
               "workers": config.workers if not config.ray_address else "ray"}
    if results:
        (out / "throughput.json").write_text(json.dumps(summary, indent=1) + "\n")
    if failures:
        raise TrajectoryError(failures, len(results))
    return summary


class TrajectoryError(RuntimeError):
    """Some trajectories failed (the others finished and were kept)."""

    def __init__(self, failures: dict[str, str], finished: int):
        self.failures = failures
        lines = "; ".join(f"trajectory {name}: {error}" for name, error in failures.items())
        super().__init__(f"{len(failures)} trajectories failed ({finished} finished and kept): {lines}. Rerun the same "
                         f"command to retry them")


_PROGRESS = None  #: the progress queue of a worker process (set by _worker_init)


def _worker_init(queue, parent_pid: int) -> None:
    """In each worker: remember the progress queue, and exit as soon as the parent is gone (a
    killed ``radarsim generate`` must not leave its workers running)."""
    import threading

    global _PROGRESS
    _PROGRESS = queue

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _worker_trajectory(payload: str, k: int) -> dict:
    return generate_trajectory(payload, k, _PROGRESS)


def _run_processes(config: GenerateConfig, payload: str, todo: list[int], advance, job=None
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


def _pool_pass(config: GenerateConfig, payload: str, todo: list[int], advance, workers: int, job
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

    with ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx, initializer=_worker_init,
                             initargs=(queue, os.getpid())) as pool:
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
            time.sleep(0.2)
        drain()
    return results, failures, sorted(broken)


class _LocalQueue:
    def __init__(self, callback):
        self.callback = callback

    def put(self, n: int) -> None:
        self.callback(n)


def _run_ray(config: GenerateConfig, payload: str, todo: list[int], advance) -> list[dict]:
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
