"""Cross-check of specular path lengths against Sionna RT (an independent tracer).

A box room (concrete) with a metal plate; the radar is monostatic (TX = RX). Depth-1 and depth-2
specular paths: Sionna's image-method lengths against the power-weighted length of each cluster
of our tracer's contributions (materials made mirror-smooth, 0.05° lobes, so a cluster sits on
its specular point). First, the office export (``radarsim office --export office.xml``) of two
procedural offices (carpet and floorboard floors: every material the generator uses) is loaded
by Sionna RT at 77 GHz, and the ε' and σ it sees are compared with ``radarsim.scene.materials``,
its thickness and scattering coefficient with the file's (Sionna's loader rebuilds materials whose
id names an ITU type and drops their scattering coefficient: the export writes none such). Then
Sionna's path counts from each office's most open point, specular only, diffuse on, and diffuse on
with every scattering coefficient set to 0 (what a dropped coefficient leaves). Sionna runs in its
own virtual environment, never as a test dependency:

    python3 -m venv runs/sionna-venv && runs/sionna-venv/bin/pip install sionna-rt==2.2.0
    .venv/bin/python benchmarks/crosscheck_sionna.py --sionna-python runs/sionna-venv/bin/python
    .venv/bin/python benchmarks/crosscheck_sionna.py --office-only   # the export check alone
    .venv/bin/python benchmarks/crosscheck_sionna.py --slab-only     # thin-layer coefficients alone

Thin layers: the slab reflection and transmission coefficients (TE, TM, complex) of every material
with a thickness, from ``RadarMaterial.slab`` and from Sionna RT's
``itu_coefficients_single_layer_slab`` at the same ε, thickness, wavelength and incidence angles.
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

SIONNA_SLAB_SCRIPT = r"""
import json, sys
import numpy as np
import mitsuba as mi
mi.set_variant("llvm_ad_mono_polarized")
from sionna.rt.utils import itu_coefficients_single_layer_slab
request = json.loads(sys.argv[1])
out = {}
for name, m in request["materials"].items():
    cos = mi.Float(request["cos"])
    eta = mi.Complex2f(m["eps_real"], m["eps_imag"])
    coefficients = itu_coefficients_single_layer_slab(cos, eta, mi.Float(m["thickness_m"]),
                                                      mi.Float(request["wavelength_m"]))
    out[name] = [[[float(v) for v in np.array(c.real)], [float(v) for v in np.array(c.imag)]] for c in coefficients]
print(json.dumps(out))
"""

#: incidence angles of the slab check [cos θ]
SLAB_COS = (1.0, 0.9, 0.7, 0.5, 0.3, 0.1)


def check_slab(sionna_python: Path, frequency_hz: float = 77e9) -> dict:
    """Largest |ours − Sionna| over R_TE, R_TM, T_TE, T_TM of every thin-layer material."""
    from radarsim.scene.materials import default_library

    materials = {n: m for n, m in default_library(frequency_hz).items() if m.transmits and not n.startswith("itu_")}
    wavelength = 299_792_458.0 / frequency_hz
    request = {"cos": list(SLAB_COS), "wavelength_m": wavelength,
               "materials": {n: {"eps_real": m.permittivity(frequency_hz).real,
                                 "eps_imag": m.permittivity(frequency_hz).imag, "thickness_m": m.thickness_m}
                             for n, m in materials.items()}}
    proc = subprocess.run([str(sionna_python), "-c", SIONNA_SLAB_SCRIPT, json.dumps(request)], capture_output=True,
                          text=True)
    if proc.returncode:
        sys.exit(f"Sionna slab check failed:\n{proc.stderr[-3000:]}")
    sionna = json.loads(proc.stdout.strip().splitlines()[-1])
    rows = {}
    for name, m in materials.items():
        ours = m.slab(np.array(SLAB_COS), frequency_hz)
        theirs = [np.array(re) + 1j * np.array(im) for re, im in sionna[name]]
        diffs = [float(np.max(np.abs(o - t))) for o, t in zip(ours, theirs, strict=True)]
        loss_db = float(-10 * np.log10(m.transmittance(np.array([1.0]), frequency_hz)[0]))
        rows[name] = {"thickness_mm": 1e3 * m.thickness_m, "one_way_loss_db_normal": loss_db,
                      "max_abs_difference": dict(zip(("r_te", "r_tm", "t_te", "t_tm"), diffs, strict=True))}
        print(f"{name:14s} {1e3 * m.thickness_m:5.1f} mm  one-way {loss_db:5.2f} dB  max |ours − Sionna| "
              + " ".join(f"{k} {v:.1e}" for k, v in rows[name]["max_abs_difference"].items()))
    worst = max(v for r in rows.values() for v in r["max_abs_difference"].values())
    return {"frequency_hz": frequency_hz, "cos_theta": list(SLAB_COS), "materials": rows, "max_abs_difference": worst}


#: two seeds of the office_floor preset: one with a carpet floor, one with floorboards
OFFICE_SEEDS = (0, 1)
#: Sionna keeps ε', σ, thickness and the scattering coefficient in float32; radarsim's are float64
MATERIAL_REL_TOL = 1e-6
#: the office path counts: PathSolver depth and samples per source (``--office-samples``)
OFFICE_DEPTH = 2
OFFICE_SAMPLES = 100_000
#: the radar's height above the floor in the office runs [m] (a walking sensor's)
OFFICE_RADAR_HEIGHT_M = 1.0

SIONNA_OFFICE_SCRIPT = r"""
import json, sys
import numpy as np
import mitsuba as mi
mi.set_variant("llvm_ad_mono_polarized")
import sionna.rt as rt
request = json.loads(sys.argv[1])
out = []
for xml, radar in zip(request["xmls"], request["positions"]):
    scene = rt.load_scene(xml, merge_shapes=False)
    scene.frequency = 77e9  # ITU materials evaluate Sionna's own table here (an error outside its rows)
    materials = {}
    for name, m in sorted(scene.radio_materials.items()):
        materials[name] = {"sionna_class": type(m).__name__, "itu_type": getattr(m, "itu_type", None),
                           "relative_permittivity": float(m.relative_permittivity[0]),
                           "conductivity_s_per_m": float(m.conductivity[0]),
                           "thickness_m": float(m.thickness[0]),
                           "scattering_coefficient": float(m.scattering_coefficient[0]),
                           "objects": sum(o.radio_material is m for o in scene.objects.values())}
    scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    scene.rx_array = scene.tx_array
    scene.add(rt.Transmitter("tx", position=radar))
    scene.add(rt.Receiver("rx", position=radar))
    solver = rt.PathSolver()
    def count(diffuse):
        paths = solver(scene, max_depth=request["depth"], los=False, specular_reflection=True,
                       diffuse_reflection=diffuse, refraction=False, synthetic_array=True,
                       samples_per_src=request["samples"],
                       max_num_paths_per_src=request["samples"] * (request["depth"] + 1), seed=1)
        inter = np.array(paths.interactions)
        inter = inter.reshape(inter.shape[0], -1)
        valid = np.array(paths.valid).reshape(-1)
        diffuse_paths = valid & np.any((inter & int(rt.constants.InteractionType.DIFFUSE)) != 0, axis=0)
        return {"valid_paths": int(valid.sum()), "diffuse_paths": int(diffuse_paths.sum())}
    runs = {"specular_only": count(False), "diffuse_on": count(True)}
    for m in scene.radio_materials.values():  # what a file whose coefficients are dropped gives
        m.scattering_coefficient = 0.0
    runs["diffuse_on_no_scattering"] = count(True)
    out.append({"xml": xml, "radar_m": radar, "objects": len(scene.objects), "materials": materials, "paths": runs})
print(json.dumps({"version": rt.__version__, "scenes": out}))
"""


def xml_materials(xml: Path) -> dict[str, dict[str, float]]:
    """The ``<float>`` properties of each BSDF of a scene file, by Sionna's material name (the id
    less ``mat-``)."""
    import xml.etree.ElementTree as ET

    return {b.get("id").removeprefix("mat-"): {f.get("name"): float(f.get("value")) for f in b.iter("float")}
            for b in ET.parse(xml).getroot().iter("bsdf")}


def _rel_diff(value: float, reference: float) -> float:
    """|value − reference| / |reference| (0 when both are 0)."""
    return abs(value - reference) / abs(reference) if reference else (0.0 if value == 0 else float("inf"))


def open_position(office) -> list[float]:
    """The office's most open point (farthest from every obstacle in the walking band) at
    ``OFFICE_RADAR_HEIGHT_M``: where the radar stands for the path counts."""
    from radarsim.scene.trajectory import GRID_M, obstacle_distance

    distance = obstacle_distance(office.obstacles_2d(), (office.config.width_m, office.config.depth_m))
    i, j = np.unravel_index(np.argmax(distance), distance.shape)
    return [round(float((i + 0.5) * GRID_M), 3), round(float((j + 0.5) * GRID_M), 3), OFFICE_RADAR_HEIGHT_M]


def check_office_export(sionna_python: Path, folder: Path, samples: int = OFFICE_SAMPLES) -> dict:
    """Export offices as ``radarsim office --export`` does, load them in Sionna RT at 77 GHz and
    compare each material's ε' and σ [S/m] with radarsim's library, and the thickness and
    scattering coefficient Sionna holds after loading with the file's (relative differences). Then
    Sionna's valid and diffuse path counts from the office's most open point: specular only,
    diffuse on, and diffuse on with every scattering coefficient set to 0 (what a loader that drops
    them leaves)."""
    from radarsim.scene.materials import default_library
    from radarsim.scene.meshes import OWN_RADIO_MATERIAL_PREFIX
    from radarsim.scene.office import EXPORT_FREQUENCY_HZ, generate_office, load_preset

    xmls, positions = [], []
    for seed in OFFICE_SEEDS:
        office = generate_office(replace(load_preset("office_floor"), seed=seed))
        xmls.append(str(office.export(folder / f"office_floor_seed{seed}.xml")))
        positions.append(open_position(office))
    request = {"xmls": xmls, "positions": positions, "depth": OFFICE_DEPTH, "samples": samples}
    proc = subprocess.run([str(sionna_python), "-c", SIONNA_OFFICE_SCRIPT, json.dumps(request)], capture_output=True,
                          text=True)
    if proc.returncode:
        sys.exit(f"Sionna RT could not load the office export:\n{proc.stderr[-3000:]}")
    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    library = default_library(EXPORT_FREQUENCY_HZ)
    materials: dict[str, dict] = {}
    for scene in loaded["scenes"]:
        in_file = xml_materials(Path(scene["xml"]))
        for name, seen in scene["materials"].items():
            ours = library[name.removeprefix("itu_").removeprefix(OWN_RADIO_MATERIAL_PREFIX)]
            written = in_file[name]
            objects = materials[name]["objects"] if name in materials else 0
            materials[name] = dict(seen, objects=objects + seen["objects"],
                                   file_thickness_m=written["thickness"],
                                   file_scattering_coefficient=written["scattering_coefficient"],
                                   permittivity_rel_diff=_rel_diff(seen["relative_permittivity"],
                                                                   ours.relative_permittivity),
                                   conductivity_rel_diff=_rel_diff(seen["conductivity_s_per_m"],
                                                                   ours.conductivity_s_per_m),
                                   thickness_rel_diff=_rel_diff(seen["thickness_m"], written["thickness"]),
                                   scattering_rel_diff=_rel_diff(seen["scattering_coefficient"],
                                                                 written["scattering_coefficient"]))
    print(f"Sionna RT {loaded['version']} loaded {len(xmls)} office exports "
          f"({', '.join(str(s['objects']) for s in loaded['scenes'])} objects) at 77 GHz:")
    print(f"{'Sionna material':<22} {'type':<33} {'eps_r':>6} {'sigma [S/m]':>11} {'d [m]':>6} "
          f"{'S file':>7} {'S Sionna':>8} {'objects':>7} {'rel. diff':>9}")
    keys = ("permittivity_rel_diff", "conductivity_rel_diff", "thickness_rel_diff", "scattering_rel_diff")
    for name, m in sorted(materials.items()):
        kind = f"itu-radio-material {m['itu_type']}" if m["itu_type"] else "radio-material"
        print(f"{name:<22} {kind:<33} {m['relative_permittivity']:>6.3f} {m['conductivity_s_per_m']:>11.4g} "
              f"{m['thickness_m']:>6.4g} {m['file_scattering_coefficient']:>7.4f} "
              f"{m['scattering_coefficient']:>8.4f} {m['objects']:>7} {max(m[k] for k in keys):>9.1e}")
    for scene in loaded["scenes"]:
        runs = scene["paths"]
        print(f"{Path(scene['xml']).name}, radar at {scene['radar_m']}, depth {OFFICE_DEPTH}, {samples} samples: "
              + "; ".join(f"{kind.replace('_', ' ')} {r['valid_paths']} valid paths ({r['diffuse_paths']} diffuse)"
                          for kind, r in runs.items()))
    worst = max(max(m[k] for k in keys) for m in materials.values())
    result = {"sionna": loaded["version"], "xml": xmls, "materials": materials, "max_rel_difference": worst,
              "paths": {Path(s["xml"]).name: {"radar_m": s["radar_m"], **s["paths"]} for s in loaded["scenes"]},
              "depth": OFFICE_DEPTH, "samples_per_src": samples}
    if worst > MATERIAL_REL_TOL:
        sys.exit(f"Sionna's ε', σ, thickness or scattering coefficient differs from radarsim's or the file's by "
                 f"{worst:.1e} (tolerance {MATERIAL_REL_TOL:.0e})")
    return result


def write_scene(folder: Path) -> Path:
    """The scene as Mitsuba XML with Sionna's ITU material names, meshes as PLY."""
    import trimesh

    from radarsim.scene.meshes import quad_mesh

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
    from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
    from radarsim.propagation.tracing import RadarPose, TracerSettings, trace
    from radarsim.scene.meshes import load_scene

    scene = load_scene(xml)
    scene.materials = [replace(m, roughness_deg=0.05, diffuse_fraction=0.0) for m in scene.materials]
    wavelength = SPEED_OF_LIGHT_M_PER_S / 77e9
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
    parser.add_argument("--office-only", action="store_true", help="only load the office export in Sionna")
    parser.add_argument("--office-samples", type=int, default=OFFICE_SAMPLES,
                        help="Sionna PathSolver samples per source of the office path counts")
    parser.add_argument("--slab-only", action="store_true", help="only compare the thin-layer coefficients")
    args = parser.parse_args()
    if not args.sionna_python.exists():
        sys.exit(f"{args.sionna_python} not found; create it as the module docstring says")
    slab = check_slab(args.sionna_python)
    if args.slab_only:
        write_result({"benchmark": "sionna_crosscheck", "environment": environment(), "slab": slab}, args.out)
        return
    office_export = check_office_export(args.sionna_python, ROOT / "runs" / "sionna_check" / "office",
                                        args.office_samples)
    if args.office_only:
        write_result({"benchmark": "sionna_crosscheck", "environment": environment(), "office_export": office_export,
                      "slab": slab}, args.out)
        return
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
              "max_abs_difference_mm": max(matched) if matched else None, "office_export": office_export,
              "slab": slab}
    print(f"max |difference| {result['max_abs_difference_mm']} mm over {len(matched)} Sionna paths")
    write_result(result, args.out)


if __name__ == "__main__":
    main()
