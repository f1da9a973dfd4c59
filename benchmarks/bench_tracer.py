"""Radar tracer throughput beside plain Mitsuba ``ray_intersect`` on the same scene and machine,
paths and time per frame at the default settings, and peak memory.

    .venv/bin/python benchmarks/bench_tracer.py [--rays 200000] [--out runs/bench/tracer.json]

"Rays" counts every ray the tracer casts (primary, continuation and shadow rays), so the ratio
compares like with like.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, peak_rss_mib, time_repeated, write_result  # noqa: E402


def benchmark_room():
    """A furnished box room of about 4k triangles (until the procedural offices exist)."""
    from radarsim.scene.materials import default_library
    from radarsim.scene.meshes import box_mesh, build_scene, sphere_mesh

    rng = np.random.default_rng(0)
    groups = [("room", *box_mesh([5.0, 0.0, 1.5], [10.0, 8.0, 3.0]), "concrete")]
    for k in range(24):
        center = [rng.uniform(1, 9), rng.uniform(-3.5, 3.5), 0.375]
        groups.append((f"desk{k}", *box_mesh(center, [1.2, 0.6, 0.75]), "wood"))
    for k in range(6):
        groups.append((f"cabinet{k}", *box_mesh([rng.uniform(1, 9), rng.choice([-3.7, 3.7]), 0.7],
                                                 [0.5, 0.5, 1.4]), "metal"))
    for k in range(3):
        center = [rng.uniform(2, 8), rng.uniform(-3, 3), 1.0]
        groups.append((f"sphere{k}", *sphere_mesh(center, 0.3, 3), "plasterboard"))
    return build_scene(groups, default_library())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rays", type=int, default=200_000, help="primary rays per frame (tracer default)")
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "tracer.json")
    args = parser.parse_args()

    from radarsim.backend import mitsuba
    from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
    from radarsim.propagation.tracing import RadarPose, TracerSettings, trace

    mi = mitsuba()
    import drjit as dr

    scene = benchmark_room()
    mi_scene = scene.mitsuba_scene()
    pose = RadarPose.looking([0.5, 0.0, 1.0])
    settings = TracerSettings(rays=args.rays, max_depth=args.depth)
    wavelength = SPEED_OF_LIGHT_M_PER_S / 77e9

    # plain ray_intersect: the same number of random rays from the radar, evaluated
    rng = np.random.default_rng(1)
    d = rng.normal(size=(args.rays, 3)) * [1.0, 0.8, 0.4] + [1.0, 0, 0]
    d /= np.linalg.norm(d, axis=1, keepdims=True)

    def plain():
        ray = mi.Ray3f(mi.Point3f(0.5, 0.0, 1.0), mi.Vector3f(*d.T.astype(np.float32)))
        si = mi_scene.ray_intersect(ray)
        dr.eval(si.t, si.p, si.n, si.prim_index)
        dr.sync_thread()  # LLVM kernels run asynchronously: wait for them

    def preliminary():
        ray = mi.Ray3f(mi.Point3f(0.5, 0.0, 1.0), mi.Vector3f(*d.T.astype(np.float32)))
        hit = mi_scene.ray_intersect_preliminary(ray)
        dr.eval(hit.t, hit.prim_index)
        dr.sync_thread()

    # the same, incoherent: random origins inside the room, random directions (what bounces and
    # shadow rays look like)
    origins = rng.uniform([0.5, -3.5, 0.2], [9.5, 3.5, 2.8], (args.rays, 3)).astype(np.float32)
    scattered = rng.normal(size=(args.rays, 3))
    scattered = (scattered / np.linalg.norm(scattered, axis=1, keepdims=True)).astype(np.float32)

    def incoherent():
        ray = mi.Ray3f(mi.Point3f(*origins.T), mi.Vector3f(*scattered.T))
        si = mi_scene.ray_intersect(ray)
        dr.eval(si.t, si.p, si.n, si.prim_index)
        dr.sync_thread()

    plain_t = time_repeated(plain, args.repeats)
    preliminary_t = time_repeated(preliminary, args.repeats)
    incoherent_t = time_repeated(incoherent, args.repeats)
    traced = trace(scene, pose, wavelength, settings)
    rays_cast = traced.rays_cast
    tracer_t = time_repeated(lambda: trace(scene, pose, wavelength, settings), args.repeats)
    plain_rate = args.rays / plain_t["median_s"]
    tracer_rate = rays_cast / tracer_t["median_s"]
    result = {
        "benchmark": "tracer", "environment": environment(), "variant": mi.variant(),
        "scene_triangles": scene.n_faces, "primary_rays": args.rays, "max_depth": args.depth,
        "plain_ray_intersect": {**plain_t, "rays_per_s": plain_rate},
        "ray_intersect_preliminary": {**preliminary_t, "rays_per_s": args.rays / preliminary_t["median_s"]},
        "plain_ray_intersect_incoherent": {**incoherent_t, "rays_per_s": args.rays / incoherent_t["median_s"]},
        "tracer": {**tracer_t, "rays_cast_per_frame": rays_cast, "rays_per_s": tracer_rate,
                   "paths_per_frame": len(traced.paths)},
        "tracer_over_plain": tracer_rate / plain_rate,
        "tracer_over_incoherent_plain": tracer_rate / (args.rays / incoherent_t["median_s"]),
        "peak_rss_mib": peak_rss_mib(),
    }
    print(f"{scene.n_faces} triangles, {mi.variant()}: plain ray_intersect {plain_rate / 1e6:.2f} M rays/s "
          f"(incoherent {args.rays / incoherent_t['median_s'] / 1e6:.2f}); tracer "
          f"{tracer_rate / 1e6:.2f} M rays/s ({result['tracer_over_plain'] * 100:.0f} %, "
          f"{result['tracer_over_incoherent_plain'] * 100:.0f} % of incoherent), "
          f"{len(traced.paths)} paths in {tracer_t['median_s']:.2f} s per frame, peak RSS {peak_rss_mib():.0f} MiB")
    write_result(result, args.out)


if __name__ == "__main__":
    main()
