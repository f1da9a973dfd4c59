"""Radar tracer throughput beside plain Mitsuba ``ray_intersect`` on the same scene and machine,
paths and time per frame at the default settings, and peak memory.

    .venv/bin/python benchmarks/bench_tracer.py [--rays 200000,1000000] [--rounds 3] [--out runs/bench/tracer.json]

The room is exported as a Sionna RT scene (XML + PLY, ``radarsim.scene.office.write_sionna_xml``)
and read back, so both tracers see the same triangles and materials. Each ray count is timed at a
fixed pose and at a new pose every frame (what ``radarsim generate`` pays), and, when Sionna RT's
venv exists (``runs/sionna-venv``, as ``crosscheck_sionna.py`` makes it), Sionna RT 2.2's
PathSolver on the same scene, pose and depth, specular + diffuse and specular only, with its
valid and diffuse path counts: the ratio ours / Sionna is printed per case. The export writes
every material as a Sionna radio-material, so Sionna keeps its scattering coefficient (printed
after loading beside the file's) and "specular + diffuse" scatters as our materials do. "Rays
cast" counts every ray the tracer casts (primary, continuation and shadow rays), so the ratio to
plain ``ray_intersect`` compares like with like.

This VM's speed drifts (up to 2× over minutes), so the measurements run in ``--rounds`` rounds,
each timing plain ``ray_intersect``, our tracer and Sionna RT one after the other; every ratio is
formed within its round, and the summary gives the median and range of the rounds' ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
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


SIONNA_TIMING_SCRIPT = r"""
import json, statistics, sys, time
import mitsuba as mi
mi.set_variant("llvm_ad_mono_polarized")
import drjit as dr
import numpy as np
import sionna.rt as rt
request = json.loads(sys.argv[2])
scene = rt.load_scene(sys.argv[1], merge_shapes=False)
scene.frequency = 77e9
scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
scene.rx_array = scene.tx_array
scene.add(rt.Transmitter("tx", position=request["positions"][0]))
scene.add(rt.Receiver("rx", position=request["positions"][0]))
solver = rt.PathSolver()
out = {"version": getattr(rt, "__version__", "?"), "runs": [],
       "scattering_coefficients": {name: float(m.scattering_coefficient[0])
                                   for name, m in sorted(scene.radio_materials.items())}}
DIFFUSE = int(rt.constants.InteractionType.DIFFUSE)
for rays in request["rays"]:
    for diffuse in (True, False):
        for moving in (False, True):
            def call(k):
                position = request["positions"][k % len(request["positions"]) if moving else 0]
                scene.get("tx").position = position
                scene.get("rx").position = position
                paths = solver(scene, max_depth=request["depth"], los=False, specular_reflection=True,
                               diffuse_reflection=diffuse, refraction=False, synthetic_array=True,
                               samples_per_src=rays, seed=k)
                dr.eval(paths.a, paths.tau)
                dr.sync_thread()
                return paths
            paths = call(0)
            valid = np.array(paths.valid).reshape(-1)
            inter = np.array(paths.interactions)
            inter = inter.reshape(inter.shape[0], -1)
            counts = {"valid_paths": int(valid.sum()),
                      "diffuse_paths": int((valid & np.any((inter & DIFFUSE) != 0, axis=0)).sum())}
            times = []
            for k in range(1, request["repeats"] + 1):
                start = time.perf_counter()
                call(k)
                times.append(time.perf_counter() - start)
            out["runs"].append({"rays": rays, "diffuse": diffuse, "moving": moving,
                                "median_s": statistics.median(times), "times_s": times, **counts})
print(json.dumps(out))
"""


def sionna_timings(sionna_python: Path, xml: Path, rays: list[int], depth: int, repeats: int,
                   positions: list[list[float]]) -> dict | None:
    """Sionna RT's PathSolver on the same exported scene (its own venv, as the cross-check runs it):
    per-call times and path counts for each ray count, with and without diffuse reflection, at a
    fixed and at a moving transmitter/receiver, and the scattering coefficients Sionna holds after
    loading beside the file's (the export writes radio-materials, which Sionna keeps whole; an
    ``itu_`` material id would leave them 0, and "diffuse" would add next to nothing); None when the
    venv is missing."""
    if not sionna_python.exists():
        print(f"{sionna_python} not found: no Sionna RT timing (benchmarks/crosscheck_sionna.py says how to make it)")
        return None
    request = {"rays": rays, "depth": depth, "repeats": repeats, "positions": positions}
    proc = subprocess.run([str(sionna_python), "-c", SIONNA_TIMING_SCRIPT, str(xml), json.dumps(request)],
                          capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"Sionna RT failed:\n{proc.stderr[-3000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    import xml.etree.ElementTree as ET

    in_file = {b.get("id").removeprefix("mat-"): float(b.find("float[@name='scattering_coefficient']").get("value"))
               for b in ET.parse(xml).getroot().iter("bsdf")}
    held = result["scattering_coefficients"]
    result["scattering_coefficients_in_file"] = in_file
    result["scattering_max_abs_difference"] = max(abs(held[name] - in_file[name]) for name in in_file)
    print("Sionna RT scattering coefficients after loading (file): " + ", ".join(
        f"{name} {held[name]:.4f} ({in_file[name]:.4f})" for name in sorted(in_file)))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rays", default="200000,1000000", help="primary rays per frame, comma-separated")
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3, help="timed calls per case and round (median)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of ours, plain and Sionna RT")
    parser.add_argument("--sionna-python", type=Path, default=ROOT / "runs" / "sionna-venv" / "bin" / "python")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "tracer.json")
    args = parser.parse_args()
    ray_counts = [int(v) for v in args.rays.split(",")]

    from radarsim.backend import mitsuba
    from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
    from radarsim.propagation.tracing import RadarPose, TracerSettings, trace
    from radarsim.scene.meshes import load_scene
    from radarsim.scene.office import scene_by_material, write_sionna_xml

    mi = mitsuba()
    import drjit as dr

    # both tracers read the same exported scene
    xml = write_sionna_xml(ROOT / "runs" / "bench" / "tracer_room.xml", scene_by_material(benchmark_room()))
    scene = load_scene(xml)
    mi_scene = scene.mitsuba_scene()
    positions = [[0.5 + 0.05 * k, 0.02 * k, 1.0] for k in range(args.repeats + 1)]  # a walk at 1 m/s, 20 Hz
    wavelength = SPEED_OF_LIGHT_M_PER_S / 77e9

    # plain ray_intersect: as many random rays from the radar as the first ray count, evaluated
    n = ray_counts[0]
    rng = np.random.default_rng(1)
    d = rng.normal(size=(n, 3)) * [1.0, 0.8, 0.4] + [1.0, 0, 0]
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
    origins = rng.uniform([0.5, -3.5, 0.2], [9.5, 3.5, 2.8], (n, 3)).astype(np.float32)
    scattered = rng.normal(size=(n, 3))
    scattered = (scattered / np.linalg.norm(scattered, axis=1, keepdims=True)).astype(np.float32)

    def incoherent():
        ray = mi.Ray3f(mi.Point3f(*origins.T), mi.Vector3f(*scattered.T))
        si = mi_scene.ray_intersect(ray)
        dr.eval(si.t, si.p, si.n, si.prim_index)
        dr.sync_thread()

    def measure_ours() -> list[dict]:
        rows = []
        for rays in ray_counts:
            settings = TracerSettings(rays=rays, max_depth=args.depth)
            traced = trace(scene, RadarPose.looking(positions[0]), wavelength, settings)
            fixed = time_repeated(lambda s=settings: trace(scene, RadarPose.looking(positions[0]), wavelength, s),
                                  args.repeats)
            step = iter(range(10**6))

            def moving(s=settings, step=step):
                k = next(step)
                return trace(scene, RadarPose.looking(positions[k % len(positions)], 0.5 * k, [1.0, 0.0, 0.0]),
                             wavelength, TracerSettings(rays=s.rays, max_depth=s.max_depth, seed=k))

            rows.append({"rays": rays, "fixed_pose": fixed, "moving_pose": time_repeated(moving, args.repeats),
                         "rays_cast_per_frame": traced.rays_cast, "paths_per_frame": len(traced.paths),
                         "rays_cast_per_s": traced.rays_cast / fixed["median_s"]})
        return rows

    rounds = []
    for r in range(args.rounds):
        plain_t = time_repeated(plain, args.repeats)
        preliminary_t = time_repeated(preliminary, args.repeats)
        incoherent_t = time_repeated(incoherent, args.repeats)
        ours = measure_ours()
        sionna = sionna_timings(args.sionna_python, xml, ray_counts, args.depth, args.repeats, positions)
        plain_rate = n / plain_t["median_s"]
        ratios = []
        for row in ours:
            row["share_of_plain_ray_intersect"] = row["rays_cast_per_s"] / plain_rate
            for run in (sionna or {}).get("runs", []):
                if run["rays"] == row["rays"]:
                    ours_s = row["moving_pose"]["median_s"] if run["moving"] else row["fixed_pose"]["median_s"]
                    ratios.append({"rays": row["rays"], "diffuse": run["diffuse"], "moving": run["moving"],
                                   "ours_s": ours_s, "sionna_s": run["median_s"],
                                   "sionna_valid_paths": run["valid_paths"],
                                   "sionna_diffuse_paths": run["diffuse_paths"],
                                   "ours_over_sionna": ours_s / run["median_s"]})
        rounds.append({"plain_ray_intersect": {**plain_t, "rays": n, "rays_per_s": plain_rate},
                       "ray_intersect_preliminary": {**preliminary_t, "rays_per_s": n / preliminary_t["median_s"]},
                       "plain_ray_intersect_incoherent": {**incoherent_t, "rays_per_s": n / incoherent_t["median_s"]},
                       "tracer": ours, "sionna": sionna, "ratios": ratios})
        print(f"round {r + 1}: {scene.n_faces} triangles ({xml.name}), {mi.variant()}, depth {args.depth}: plain "
              f"ray_intersect {plain_rate / 1e6:.2f} M rays/s (incoherent {n / incoherent_t['median_s'] / 1e6:.2f}, "
              f"preliminary {n / preliminary_t['median_s'] / 1e6:.2f})")
        for row in ours:
            print(f"  {row['rays']:>8d} rays: ours {row['fixed_pose']['median_s']:.3f} s per frame at a fixed pose, "
                  f"{row['moving_pose']['median_s']:.3f} s moving; {row['paths_per_frame']} paths; "
                  f"{row['rays_cast_per_s'] / 1e6:.2f} M rays cast/s "
                  f"({row['share_of_plain_ray_intersect'] * 100:.0f} % of plain ray_intersect)")
            for q in ratios:
                if q["rays"] == row["rays"]:
                    kind = "specular + diffuse" if q["diffuse"] else "specular only"
                    print(f"      Sionna RT {sionna['version']} {kind}, {'moving' if q['moving'] else 'fixed'}: "
                          f"{q['sionna_s']:.3f} s, {q['sionna_valid_paths']} valid paths "
                          f"({q['sionna_diffuse_paths']} diffuse) (ours / Sionna {q['ours_over_sionna']:.2f})")
    summary = []
    for k, row in enumerate(rounds[0]["tracer"]):
        shares = [rnd["tracer"][k]["share_of_plain_ray_intersect"] for rnd in rounds]
        line = (f"{row['rays']:>8d} rays over {len(rounds)} rounds: rays cast {np.median(shares) * 100:.0f} % of plain "
                f"ray_intersect (median; {min(shares) * 100:.0f}–{max(shares) * 100:.0f} %)")
        entry = {"rays": row["rays"], "share_of_plain_median": float(np.median(shares)), "share_of_plain_range":
                 [min(shares), max(shares)], "ours_over_sionna": []}
        for j, q in enumerate(r for r in rounds[0]["ratios"] if r["rays"] == row["rays"]):
            values = [[x for x in rnd["ratios"] if x["rays"] == row["rays"]][j]["ours_over_sionna"] for rnd in rounds]
            kind = ("diffuse" if q["diffuse"] else "specular") + (", moving" if q["moving"] else ", fixed")
            line += f"; ours / Sionna ({kind}) {np.median(values):.2f} ({min(values):.2f}–{max(values):.2f})"
            entry["ours_over_sionna"].append({"diffuse": q["diffuse"], "moving": q["moving"],
                                              "median": float(np.median(values)), "range": [min(values), max(values)]})
        summary.append(entry)
        print(line)
    result = {
        "benchmark": "tracer", "environment": environment(), "variant": mi.variant(), "scene": str(xml),
        "scene_triangles": scene.n_faces, "max_depth": args.depth, "rounds": rounds, "summary": summary,
        "peak_rss_mib": peak_rss_mib(),
    }
    write_result(result, args.out)


if __name__ == "__main__":
    main()
