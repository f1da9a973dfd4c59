"""Office exports: the XML loads in Sionna RT 2.2 (checked here against Sionna's rules, without
Sionna; ``benchmarks/crosscheck_sionna.py`` loads it in Sionna itself) and OBJ keeps materials."""

import re
import xml.etree.ElementTree as ET
from dataclasses import replace

import pytest

from radarsim.scene.materials import default_library
from radarsim.scene.meshes import load_scene
from radarsim.scene.office import OPAQUE_EXPORT_THICKNESS_M, generate_office, load_preset

#: Sionna RT 2.2.0 ``ITU_MATERIALS_PROPERTIES`` (radio_materials/itu.py): frequency rows [GHz]
SIONNA_ITU_ROWS_GHZ = {
    "vacuum": [(0.001, 100)], "concrete": [(1, 100), (110, 330)], "brick": [(1, 40), (110, 330)],
    "plasterboard": [(1, 100), (110, 330), (100, 400)], "wood": [(0.001, 100), (110, 330), (100, 400)],
    "glass": [(0.1, 100), (220, 450), (100, 400)], "clear_acrylic": [(110, 330)],
    "ceiling_board": [(1, 100), (220, 450), (100, 400)], "chipboard": [(1, 100), (100, 200)],
    "plywood": [(1, 40), (110, 330), (100, 400)], "marble": [(1, 60), (110, 330), (100, 400)],
    "floorboard": [(50, 100), (220, 300), (300, 400), (400, 450), (100, 400)], "vinyl_tile": [(1, 40)],
    "carpet_tile": [(1, 40)], "asphalt_concrete": [(1, 40)], "metal": [(1, 100)], "very_dry_ground": [(1, 10)],
    "medium_dry_ground": [(1, 10)], "wet_ground": [(1, 10)],
}
SIONNA_LOAD_FREQUENCY_GHZ = 3.5  #: Sionna's default frequency, where load_scene evaluates ITU types
RADAR_FREQUENCY_GHZ = 77.0
#: every material the office generator uses (seed 0 has a carpet floor, seed 1 floorboards)
OFFICE_MATERIALS = {"carpet", "ceiling_board", "chipboard", "concrete", "fabric", "floorboard", "glass", "metal",
                    "plasterboard", "wood"}
#: radarsim's 77 GHz values of the non-ITU materials (materials.py) and ITU-R P.2040-3 floorboard
CUSTOM_PERMITTIVITY = {"carpet": (2.5, 0.1), "fabric": (2.0, 0.05), "floorboard": (3.66, 0.0044 * 77**1.3515)}
REL_TOL = 1e-12
LIBRARY = default_library()


def _covers(itu_type: str, f_ghz: float) -> bool:
    return any(lo <= f_ghz <= hi for lo, hi in SIONNA_ITU_ROWS_GHZ[itu_type])


@pytest.fixture(scope="module")
def office_xmls(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    return [generate_office(replace(load_preset("office_floor"), seed=seed)).export(folder / f"office{seed}.xml")
            for seed in (0, 1)]


def test_office_xml_uses_only_materials_sionna_loads(office_xmls):
    seen = {}
    for xml in office_xmls:
        text = xml.read_text()
        root = ET.fromstring(text)
        material_names = set()
        for bsdf in root.iter("bsdf"):
            name = bsdf.get("id").removeprefix("mat-")
            material_names.add(name)
            ours = LIBRARY[name.removeprefix("itu_").removeprefix("radarsim_")]
            params = {f.get("name"): float(f.get("value")) for f in bsdf.iter("float")}
            # Sionna's slab and scattering: our layer (opaque ones as 0.1 m) and |S|² = k_d
            assert params["thickness"] == (ours.thickness_m or OPAQUE_EXPORT_THICKNESS_M)
            assert params["scattering_coefficient"] ** 2 == pytest.approx(ours.diffuse_fraction, rel=1e-12)
            if bsdf.get("type") == "itu-radio-material":
                itu_type = bsdf.find("string[@name='type']").get("value")
                assert name == f"itu_{itu_type}"
                assert _covers(itu_type, SIONNA_LOAD_FREQUENCY_GHZ) and _covers(itu_type, RADAR_FREQUENCY_GHZ)
                seen[itu_type] = "itu"
            else:
                # Sionna turns ids "itu_*" into ITU materials and refuses custom ones named like a type
                assert bsdf.get("type") == "radio-material"
                assert not name.startswith(("itu_", "itu-")) and name not in SIONNA_ITU_ROWS_GHZ
                material = name.removeprefix("radarsim_")
                eps_r, sigma = CUSTOM_PERMITTIVITY[material]
                assert {k: params[k] for k in ("relative_permittivity", "conductivity")} == {
                    "relative_permittivity": pytest.approx(eps_r, rel=REL_TOL),
                    "conductivity": pytest.approx(sigma, rel=REL_TOL)}
                assert re.search(rf"<!-- radarsim: [a-z_, ]*\b{material}\b[^>]*radio-material", text)
                seen[material] = "custom"
        # Sionna names objects (shape ids less "mesh-") and materials from one namespace
        objects = {s.get("id").removeprefix("mesh-") for s in root.iter("shape")}
        assert not objects & material_names
    assert set(seen) == OFFICE_MATERIALS
    assert {m for m, kind in seen.items() if kind == "custom"} == set(CUSTOM_PERMITTIVITY)


def test_office_xml_reads_back_with_the_library_values(office_xmls):
    library = default_library()
    for xml in office_xmls:
        scene = load_scene(xml)
        for material in scene.materials:
            ours = library[material.name.removeprefix("itu_")]
            assert (material.relative_permittivity, material.conductivity_s_per_m) == (
                ours.relative_permittivity, ours.conductivity_s_per_m)
        assert {m.name.removeprefix("itu_") for m in scene.materials} <= OFFICE_MATERIALS


def test_office_obj_export_keeps_every_box_material(tmp_path):
    office = generate_office(load_preset("single_room"))
    scene = load_scene(office.export(tmp_path / "office.obj"))
    # one OBJ object per box; trimesh appends the usemtl name when the MTL holds several
    by_mesh = {name: {scene.materials[i].name for i in scene.face_material[scene.face_mesh == k]}
               for k, name in enumerate(scene.mesh_names)}
    assert by_mesh == {f"{name}_{material}": {material} for name, _, _, material in office.boxes}
    assert scene.n_faces == 12 * len(office.boxes)
