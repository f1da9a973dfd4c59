"""Cross-check of specular path lengths against Sionna RT (an independent tracer).

A box room (concrete) with a metal plate; the radar is monostatic (TX = RX). Depth-1 and depth-2
specular paths: Sionna's image-method lengths against the power-weighted length of each cluster
of our tracer's contributions (materials made mirror-smooth, 0.05° lobes, so a cluster sits on
its specular point). Sionna runs in its own virtual environment, never as a test dependency:

    python3 -m venv runs/sionna-venv && runs/sionna-venv/bin/pip install sionna-rt==2.2.0
    .venv/bin/python benchmarks/crosscheck_sionna.py --sionna-python runs/sionna-venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, environment, write_result  # noqa: E402

RADAR = (1.3, 0.7, 1.1)
ROOM = ((0.0, -2.0, 0.0), (6.0, 3.0, 3.0))  # min, max corner [m]
PLATE = ((4.0, -1.0, 0.5), (4.0, 0.2, 1.7))  # a vertical metal plate at x = 4 facing the radar

SIONNA_SCRIPT = r"""
import json, sys
import numpy as np
import mitsuba as mi
mi.set_variant("llvm_ad_mono_polarized")
import sionna.rt as rt
scene = rt.load_scene(sys.argv[1], merge_shapes=False)
scene.frequency = 77e9
scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
scene.rx_array = scene.tx_array
radar = json.loads(sys.argv[2])
scene.add(rt.Transmitter("tx", position=radar))
scene.add(rt.Receiver("rx", position=radar))
paths = rt.PathSolver()(scene, max_depth=2, los=False, specular_reflection=True, diffuse_reflection=False,
                        refraction=False, synthetic_array=True, samples_per_src=10**6)
tau = np.array(paths.tau).reshape(-1)
inter = np.array(paths.interactions).reshape(np.array(paths.interactions).shape[0], -1)
valid = np.array(paths.valid).reshape(-1)
out = []
for k in np.nonzero(valid)[0]:
    depth = int(np.sum(inter[:, k] != 0))
    out.append({"length_m": float(tau[k] * 299792458.0), "depth": depth})
print(json.dumps({"version": rt.__version__ if hasattr(rt, "__version__") else "?", "paths": out}))
"""


def write_scene(folder: Path) -> Path:
    """The scene as Mitsuba XML with Sionna's ITU material names, meshes as PLY."""
    import trimesh

    from radarsim.scene import quad_mesh

    folder.mkdir(parents=True, exist_ok=True)
    (lo, hi) = (np.array(ROOM[0]), np.array(ROOM[1]))
    room = trimesh.creation.box(extents=hi - lo)
    room.apply_translation((hi + lo) / 2)
    room.invert()  # normals into the room
    room.export(folder / "room.ply")
    p0, p1 = np.array(PLATE[0]), np.array(PLATE[1])
    v, f = quad_mesh(p0, [0, p1[1] - p0[1], 0], [0, 0, p1[2] - p0[2]])
    trimesh.Trimesh(v, np.concatenate([f, f[:, ::-1]]), process=False).export(folder / "plate.ply")
    (folder / "scene.xml").write_text("""<scene version="2.1.0">
  <bsdf type="itu-radio-material" id="mat-itu_concrete"><string name="type" value="concrete"/>
    <float name="thickness" value="0.2"/></bsdf>
  <bsdf type="itu-radio-material" id="mat-itu_metal"><string name="type" value="metal"/>
    <float name="thickness" value="0.01"/></bsdf>
  <shape type="ply" id="room"><string name="filename" value="room.ply"/><ref id="mat-itu_concrete" name="bsdf"/></shape>
  <shape type="ply" id="plate"><string name="filename" value="plate.ply"/><ref id="mat-itu_metal" name="bsdf"/></shape>
</scene>
""")
    return folder / "scene.xml"


def our_specular_lengths(xml: Path, rays: int) -> list[dict]:
    """Clusters (by depth and length) of our tracer's contributions with mirror-smooth materials."""
    from radarsim.scene import load_scene
    from radarsim.tracing import RadarPose, TracerSettings, trace

    scene = load_scene(xml)
    scene.materials = [replace(m, roughness_deg=0.05, diffuse_fraction=0.0) for m in scene.materials]
    wavelength = 299_792_458.0 / 77e9
    settings = TracerSettings(rays=rays, max_depth=2, azimuth_fov_deg=180, elevation_fov_deg=90, seed=1)
    paths = trace(scene, RadarPose.looking(RADAR), wavelength, settings).paths
    power = np.abs(paths.amplitude) ** 2
    clusters = []
    for depth in (1, 2):
        sel = (paths.bounces == depth) & (power > 0)
        lengths, weights = paths.length_m[sel], power[sel]
        order = np.argsort(lengths)
        lengths, weights = lengths[order], weights[order]
        if len(lengths) == 0:
            continue
        breaks = np.nonzero(np.diff(lengths) > 0.005)[0] + 1  # specular clusters are sub-millimetre
        for group in np.split(np.arange(len(lengths)), breaks):
            w = weights[group]
            if w.sum() < 1e-6 * weights.sum():
                continue
            clusters.append({"depth": depth, "length_m": float(np.average(lengths[group], weights=w)),
                             "power": float(w.sum()), "contributions": int(len(group))})
    return clusters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sionna-python", type=Path, default=ROOT / "runs" / "sionna-venv" / "bin" / "python")
    parser.add_argument("--rays", type=int, default=2_000_000)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "sionna_crosscheck.json")
    args = parser.parse_args()
    if not args.sionna_python.exists():
        sys.exit(f"{args.sionna_python} not found; create it as the module docstring says")
    xml = write_scene(ROOT / "runs" / "sionna_check")
    proc = subprocess.run([str(args.sionna_python), "-c", SIONNA_SCRIPT, str(xml), json.dumps(list(RADAR))],
                          capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"Sionna failed:\n{proc.stderr[-3000:]}")
    sionna = json.loads(proc.stdout.strip().splitlines()[-1])
    ours = our_specular_lengths(xml, args.rays)
    rows = []
    for path in sorted(sionna["paths"], key=lambda p: (p["depth"], p["length_m"])):
        candidates = [c for c in ours if c["depth"] == path["depth"]]
        best = min(candidates, key=lambda c: abs(c["length_m"] - path["length_m"]), default=None)
        rows.append({"depth": path["depth"], "sionna_length_m": path["length_m"],
                     "ours_length_m": None if best is None else best["length_m"],
                     "difference_mm": None if best is None else 1e3 * (best["length_m"] - path["length_m"]),
                     "ours_contributions": None if best is None else best["contributions"]})
    print(f"{'depth':>5} {'Sionna RT [m]':>14} {'radarsim [m]':>13} {'diff [mm]':>10} {'rays':>6}")
    for r in rows:
        ours_txt = "—" if r["ours_length_m"] is None else f"{r['ours_length_m']:.4f}"
        diff_txt = "—" if r["difference_mm"] is None else f"{r['difference_mm']:+.3f}"
        print(f"{r['depth']:>5} {r['sionna_length_m']:>14.4f} {ours_txt:>13} {diff_txt:>10} "
              f"{r['ours_contributions'] or 0:>6}")
    matched = [abs(r["difference_mm"]) for r in rows if r["difference_mm"] is not None]
    result = {"benchmark": "sionna_crosscheck", "environment": environment(), "sionna": sionna.get("version"),
              "radar_m": RADAR, "rays": args.rays, "rows": rows, "unmatched_ours": len(ours) - len(matched),
              "max_abs_difference_mm": max(matched) if matched else None}
    print(f"max |difference| {result['max_abs_difference_mm']} mm over {len(matched)} Sionna paths")
    write_result(result, args.out)


if __name__ == "__main__":
    main()
