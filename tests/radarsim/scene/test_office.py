"""Procedural offices: presets and knobs, exports that keep material names, and the obstacles the
walker avoids."""

from dataclasses import replace

import numpy as np
import pytest

from radarsim.scene.office import OfficeConfig, generate_office, load_preset
from radarsim.scene.trajectory import blocks_walking


def test_office_presets_and_knobs():
    default = load_preset("office_default")
    assert default == OfficeConfig(width_m=20.0, depth_m=14.0, clutter=0.8, metal_share=0.4, glass_share=0.4)
    floor = generate_office(load_preset("office_floor"))
    assert floor.config.area_m2 == 800 and len(floor.boxes) > 400
    metal = lambda o: sum(m == "metal" for *_, m in o.boxes)  # noqa: E731
    assert metal(generate_office(OfficeConfig(metal_share=1.0))) > metal(generate_office(OfficeConfig(metal_share=0.0)))
    with pytest.raises(ValueError, match="no office preset 'nope'"):
        load_preset("nope")


@pytest.mark.parametrize("suffix", [".glb", ".xml"])
def test_office_export_keeps_material_names(tmp_path, suffix):
    from radarsim.scene.meshes import load_scene

    office = generate_office(load_preset("single_room"))
    path = office.export(tmp_path / f"office{suffix}")
    scene = load_scene(path)  # no material map needed: the names travel with the file
    expected = {m for *_, m in office.boxes}
    names = {n.removeprefix("itu_") for n in scene.material_names()}
    assert names == expected and scene.n_faces == 12 * len(office.boxes)


def test_obstacles_are_the_boxes_in_the_walking_band():
    office = generate_office(load_preset("office_default"))
    obstacles = office.obstacles_2d()
    in_band = [(lo[:2], hi[:2]) for name, lo, hi, _ in office.boxes if blocks_walking(lo[2], hi[2])]
    assert len(obstacles) == len(in_band) and all(
        np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(obstacles, in_band, strict=True))
    names = {name.rsplit("_", 1)[0] for name, lo, hi, _ in office.boxes if blocks_walking(lo[2], hi[2])}
    assert {"floor", "ceiling", "door_lintel"}.isdisjoint(names) and {"wall_south", "desk"} <= names


def test_small_metal_parts_are_added_on_their_own_stream():
    """``details`` adds frames, legs, posts, radiators and lights without moving anything else: the
    office without them is a prefix of the office with them."""
    bare = generate_office(OfficeConfig(details=0.0))
    full = generate_office(OfficeConfig(details=1.0))
    assert [b[0] for b in full.boxes[:len(bare.boxes)]] == [b[0] for b in bare.boxes]
    kinds = [name.rsplit("_", 1)[0] for name, *_ in full.boxes[len(bare.boxes):]]
    doors = sum(name.startswith("door_lintel") for name, *_ in bare.boxes)
    desks = sum(name.rsplit("_", 1)[0] == "desk" for name, *_ in bare.boxes)
    assert kinds.count("door_frame") == 3 * doors and kinds.count("desk_leg") == 4 * desks
    assert {"ceiling_light", "radiator", "partition_post"} <= set(kinds)
    assert all(material == "metal" for *_, material in full.boxes[len(bare.boxes):])
    with pytest.raises(ValueError, match="details"):
        OfficeConfig(details=1.5)


def test_transmission_knob_makes_every_material_opaque():
    config = OfficeConfig(details=0.0)
    assert any(m.transmits for m in generate_office(config).scene().materials)
    assert not any(m.transmits for m in generate_office(replace(config, transmission=False)).scene().materials)


def test_floor_and_ceiling_materials_are_office_settings():
    from dataclasses import replace

    from radarsim.scene.materials import default_library

    office = generate_office(replace(load_preset("office_default"), floor_materials=["polished_concrete"],
                                     ceiling_material="metal"))
    materials = {name.rsplit("_", 1)[0]: material for name, _, _, material in office.boxes}
    assert materials["floor"] == "polished_concrete" and materials["ceiling"] == "metal"
    default = {name.rsplit("_", 1)[0]: material for name, _, _, material in generate_office(
        load_preset("office_default")).boxes}
    assert default["floor"] in ("floorboard", "carpet") and default["ceiling"] == "ceiling_board"
    lib = default_library()
    hard, concrete = lib["polished_concrete"], lib["concrete"]
    assert hard.relative_permittivity == concrete.relative_permittivity  # concrete, polished smooth
    assert hard.diffuse_fraction < 0.01 < concrete.diffuse_fraction
