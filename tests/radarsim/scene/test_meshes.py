import numpy as np
import pytest
import trimesh

from radarsim.scene.materials import default_library, itu_material, load_library
from radarsim.scene.meshes import SceneError, box_mesh, build_scene, load_scene


def _two_box_scene() -> trimesh.Scene:
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box(extents=[1, 1, 1]), node_name="wall_north", geom_name="wall_north")
    desk = trimesh.creation.box(extents=[1.2, 0.6, 0.75])
    desk.apply_translation([3, 0, 0])
    scene.add_geometry(desk, node_name="desk_1", geom_name="desk_1")
    return scene


@pytest.mark.parametrize("suffix", [".glb", ".ply", ".obj", ".stl"])
def test_mesh_files_with_a_material_map(tmp_path, suffix):
    scene = _two_box_scene()
    path = tmp_path / f"office{suffix}"
    if suffix in (".glb",):
        scene.export(path)
        mapping = '"wall_*" = "concrete"\n"desk_*" = "wood"\n'
    else:  # single-mesh formats: one node named after the file
        scene.to_mesh().export(path) if hasattr(scene, "to_mesh") else scene.dump(concatenate=True).export(path)
        mapping = '"*" = "metal"\n'
    toml = tmp_path / "materials.toml"
    toml.write_text("[materials]\n" + mapping)
    loaded = load_scene(path, toml)
    assert loaded.n_faces == 24
    assert set(loaded.material_names()) <= {"concrete", "wood", "metal"}
    if suffix == ".glb":
        names = dict(zip(loaded.mesh_names, range(len(loaded.mesh_names)), strict=True))
        wall_faces = loaded.face_material[loaded.face_mesh == names["wall_north"]]
        assert {loaded.materials[i].name for i in wall_faces} == {"concrete"}


def test_unmapped_meshes_are_listed(tmp_path):
    path = tmp_path / "office.glb"
    _two_box_scene().export(path)
    toml = tmp_path / "m.toml"
    toml.write_text('[materials]\n"wall_*" = "concrete"\n')
    with pytest.raises(SceneError, match=r"no radar material for 1 mesh\(es\): desk_1"):
        load_scene(path, toml)


def test_unknown_material_names_the_mesh():
    v, f = box_mesh([0, 0, 0], [1, 1, 1])
    with pytest.raises(SceneError, match="mesh 'crate': unknown radar material 'unobtainium'"):
        build_scene([("crate", v, f, "unobtainium")], default_library())


def test_sionna_style_xml(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=[2, 2, 2]).export(tmp_path / "meshes" / "walls.ply")
    trimesh.creation.box(extents=[0.5, 0.5, 0.5]).export(tmp_path / "meshes" / "plate.ply")
    (tmp_path / "scene.xml").write_text("""<scene version="2.1.0">
  <bsdf type="itu-radio-material" id="mat-itu_concrete"><string name="type" value="concrete"/></bsdf>
  <bsdf type="itu-radio-material" id="mat-itu_metal"><string name="type" value="metal"/></bsdf>
  <shape type="ply" id="mesh-walls"><string name="filename" value="meshes/walls.ply"/>
    <ref id="mat-itu_concrete" name="bsdf"/></shape>
  <shape type="ply" id="mesh-plate"><string name="filename" value="meshes/plate.ply"/>
    <transform name="to_world"><translate x="3" y="0" z="0"/></transform>
    <ref id="mat-itu_metal" name="bsdf"/></shape>
</scene>""")
    scene = load_scene(tmp_path / "scene.xml")
    assert scene.mesh_names == ["mesh-walls", "mesh-plate"]
    assert scene.material_names() == ["itu_concrete", "itu_metal"]
    plate = scene.vertices_m[scene.faces[scene.face_mesh == 1]].reshape(-1, 3)
    assert plate[:, 0].min() == pytest.approx(2.75)


def test_itu_materials_and_toml_overrides(tmp_path):
    concrete = itu_material("concrete")
    # ITU-R P.2040-3: ε' = 5.24, σ = 0.0462 · 77^0.7822 S/m
    assert concrete.relative_permittivity == pytest.approx(5.24)
    assert concrete.conductivity_s_per_m == pytest.approx(0.0462 * 77**0.7822)
    assert 0.1 < concrete.reflectance(np.array([1.0]), 77e9)[0] < 0.2
    assert itu_material("metal").reflectance(np.array([1.0]), 77e9)[0] > 0.99
    toml = tmp_path / "m.toml"
    toml.write_text('[materials.panel]\nitu = "wood"\nroughness_deg = 12.0\n'
                    '[materials.metal]\ndiffuse_fraction = 0.3\n')
    lib = load_library(toml)
    assert lib["panel"].roughness_deg == 12.0 and lib["panel"].relative_permittivity == pytest.approx(1.99)
    assert lib["metal"].diffuse_fraction == 0.3
    toml.write_text('[materials.panel]\nroughnes = 1.0\n')
    with pytest.raises(ValueError, match=r"unknown keys \['roughnes'\]"):
        load_library(toml)


# A unit tetrahedron's corners; the wall gets two faces, the desk one.
_OBJ_VERTICES = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"


def _obj_file(tmp_path, directive: str, *, desk_name: str = "desk"):
    path = tmp_path / "office.obj"
    path.write_text(f"{_OBJ_VERTICES}{directive} wall\nf 1 2 3\nf 1 3 4\n{directive} {desk_name}\nf 1 2 4\n")
    return path


def _map(tmp_path, text: str):
    toml = tmp_path / "materials.toml"
    toml.write_text("[materials]\n" + text)
    return toml


@pytest.mark.parametrize("directive", ["o", "g"])
def test_obj_objects_and_groups_keep_their_own_materials(tmp_path, directive):
    path = _obj_file(tmp_path, directive)
    scene = load_scene(path, _map(tmp_path, '"wall" = "concrete"\n"desk" = "wood"\n'))
    assert sorted(scene.mesh_names) == ["desk", "wall"]
    assert scene.n_faces == 3
    by_mesh = {name: {scene.materials[i].name for i in scene.face_material[scene.face_mesh == k]}
               for k, name in enumerate(scene.mesh_names)}
    assert by_mesh == {"wall": {"concrete"}, "desk": {"wood"}}
    # the desk is the face (1, 2, 4): its vertices span x and z, not y
    desk = scene.vertices_m[scene.faces[scene.face_mesh == scene.mesh_names.index("desk")]].reshape(-1, 3)
    assert desk[:, 1].max() == 0.0 and desk[:, 0].max() == 1.0 and desk[:, 2].max() == 1.0


@pytest.mark.parametrize("directive", ["o", "g"])
def test_obj_unmapped_object_is_named(tmp_path, directive):
    path = _obj_file(tmp_path, directive, desk_name="desk_7")
    with pytest.raises(SceneError, match=r"no radar material for 1 mesh\(es\): desk_7; map them"):
        load_scene(path, _map(tmp_path, '"wall" = "concrete"\n'))


def test_obj_object_mapped_to_an_unknown_material_is_named(tmp_path):
    path = _obj_file(tmp_path, "o")
    with pytest.raises(SceneError, match="mesh 'desk': unknown radar material 'oak'"):
        load_scene(path, _map(tmp_path, '"wall" = "concrete"\n"desk" = "oak"\n'))


def test_obj_group_inside_an_object_is_named_as_written(tmp_path):
    """``g desk`` after ``o wall_east``: the desk is ``desk`` (trimesh would name it
    ``wall_east_desk``, which ``"wall_*"`` made plasterboard while the ``desk`` entry went unused)."""
    path = tmp_path / "office.obj"
    path.write_text(f"{_OBJ_VERTICES}o wall_east\nf 1 2 3\nf 1 3 4\ng desk\nf 1 2 4\n")
    scene = load_scene(path, _map(tmp_path, '"desk" = "metal"\n"wall_*" = "plasterboard"\n'))
    by_mesh = {name: {scene.materials[i].name for i in scene.face_material[scene.face_mesh == k]}
               for k, name in enumerate(scene.mesh_names)}
    assert by_mesh == {"wall_east": {"plasterboard"}, "desk": {"metal"}}


def test_obj_group_name_in_two_objects_stays_two_meshes(tmp_path):
    """The same ``g`` name in two objects: two meshes of that name (two obstacles for the walker),
    a bare ``g`` returns to the object's name."""
    path = tmp_path / "office.obj"
    path.write_text(f"{_OBJ_VERTICES}o chair_1\ng seat\nf 1 2 3\no chair_2\ng seat\nf 1 2 4\ng\nf 1 3 4\n")
    scene = load_scene(path, _map(tmp_path, '"seat" = "fabric"\n"chair_*" = "metal"\n'))
    assert sorted(scene.mesh_names) == ["chair_2", "seat", "seat"]


def test_material_map_entries_that_decide_no_mesh_are_refused(tmp_path):
    path = _obj_file(tmp_path, "o")
    with pytest.raises(SceneError) as error:
        load_scene(path, _map(tmp_path, '"wall" = "concrete"\n"desk" = "wood"\n"chiar" = "fabric"\n'))
    assert str(error.value) == (f"{tmp_path / 'materials.toml'}: material map entry that decides no mesh's material: "
                                "'chiar' matches no mesh. The meshes are named: desk, wall; fix or remove the entry")
    with pytest.raises(SceneError, match=r"'desk' matches only meshes an earlier entry maps \('\*' takes desk\); "
                                         r"move it before '\*'"):
        load_scene(path, _map(tmp_path, '"*" = "concrete"\n"desk" = "wood"\n'))
    # an unmapped mesh and a typo for it: both in one message
    with pytest.raises(SceneError, match=r"no radar material for 1 mesh\(es\): desk; .*'dsk' matches no mesh"):
        load_scene(path, _map(tmp_path, '"wall" = "concrete"\n"dsk" = "wood"\n'))


def test_non_finite_vertices_are_refused_where_the_mesh_is_read(tmp_path):
    """A NaN in an OBJ ``v`` line names the file's line and vertex; an infinite vertex in a GLB
    names the mesh and its vertex; neither becomes a silently different scene."""
    path = tmp_path / "office.obj"
    path.write_text(f"{_OBJ_VERTICES}v 2 nan 0.8\no wall\nf 1 2 3\n")
    with pytest.raises(SceneError) as error:
        load_scene(path, _map(tmp_path, '"wall" = "concrete"\n'))
    assert str(error.value) == (f"{path}:5: vertex 5 is 'v 2 nan 0.8', not a finite position; fix or remove it "
                                "(faces count vertices from 1 in file order)")
    from radarsim.scene.meshes import write_meshes

    v, f = box_mesh([0, 0, 1], [2, 2, 2])
    v = v.copy()
    v[5, 2] = np.inf
    glb = write_meshes(tmp_path / "room.glb", [("shell", v, f, "concrete")])
    with pytest.raises(SceneError) as error:
        load_scene(glb)
    assert str(error.value) == (f"{glb}: mesh 'shell': vertex 5 is [1.0, -1.0, inf], not a finite position (1 such "
                                "vertices in all); fix or remove them in the mesh file")
    with pytest.raises(SceneError, match=r"mesh 'crate': face 0 refers to vertices \[0, 1, 8\], but the mesh has 8"):
        build_scene([("crate", np.zeros((8, 3)), np.array([[0, 1, 8]]), "concrete")], default_library())
