"""Scenes: meshes with a radar material per face, as one Mitsuba mesh.

Every source — trimesh-readable files (OBJ, PLY, GLB/glTF, STL), Mitsuba 3 XML scenes (including
scene files written for Sionna RT, whose BSDF ids name ITU materials: ``mat-itu_concrete``), or
meshes built in code — becomes one triangle soup: vertices ``[v, 3]`` [m], faces ``[f, 3]`` and a
material index per face. The tracer looks materials up by ``prim_index``; one BVH serves the
radar and the lidar.
"""

from __future__ import annotations

import fnmatch
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from radarsim.backend import mitsuba
from radarsim.scene.materials import RadarMaterial, load_library


class SceneError(ValueError):
    """A scene could not be built; the message names the mesh or file and the fix."""


@dataclass
class Scene:
    """Triangle soup with materials; ``mitsuba_scene()`` builds (once) the Mitsuba scene."""

    vertices_m: np.ndarray  #: [v, 3] float
    faces: np.ndarray  #: [f, 3] int
    face_material: np.ndarray  #: [f] int, index into ``materials``
    materials: list[RadarMaterial]
    mesh_names: list[str] = field(default_factory=list)  #: source mesh of each group
    face_mesh: np.ndarray | None = None  #: [f] int, index into ``mesh_names``
    _mi_scene: object = field(default=None, repr=False)
    _mirrors: dict = field(default_factory=dict, repr=False)
    #: the tracer's per-scene arrays (``tracing._SceneTables``), kept for the materials they were made of
    _tracer_arrays: dict = field(default_factory=dict, repr=False)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def mitsuba_scene(self):
        if self._mi_scene is None:

            mi = mitsuba()
            mesh = mi.Mesh("radarsim_scene", len(self.vertices_m), len(self.faces), has_vertex_normals=False)
            params = mi.traverse(mesh)
            params["vertex_positions"] = mi.Float(np.ascontiguousarray(self.vertices_m, dtype=np.float32).ravel())
            params["faces"] = mi.UInt32(np.ascontiguousarray(self.faces, dtype=np.uint32).ravel())
            params.update()
            self._mi_scene = mi.load_dict({"type": "scene", "mesh": mesh})
        return self._mi_scene

    def face_normals(self) -> np.ndarray:
        v = self.vertices_m[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)

    def mirror_planes(self, max_planes: int = 32, min_area_m2: float = 2.0,
                      min_specular_share: float = 0.5) -> MirrorPlanes:
        """Up to ``max_planes`` of the largest planar surfaces that reflect mostly specularly, the
        candidates the tracer's image method chooses from per frame: coplanar faces of one material
        (normals within 0.06°, offsets within 1 cm) whose material sends at least
        ``min_specular_share`` of its scattered power into the glossy lobe, at least
        ``min_area_m2`` in all, and facing into the scene (a plane whose front lies outside the
        scene's bounding box, such as a floor slab's underside, is left out). In an office: the
        floor (unless carpeted), walls, partitions and glass fronts."""
        key = (max_planes, min_area_m2, min_specular_share)
        if key not in self._mirrors:
            self._mirrors[key] = _find_mirror_planes(self, *key)
        return self._mirrors[key]

    def trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices_m, self.faces, process=False)

    def material_names(self) -> list[str]:
        return [m.name for m in self.materials]


@dataclass(frozen=True)
class MirrorPlanes:
    """Planes n·x = d (n the faces' normal), their material, extent and each face's plane."""

    normals: np.ndarray  #: [k, 3] unit normals
    offsets_m: np.ndarray  #: [k] d [m]
    material: np.ndarray  #: [k] int, index into ``Scene.materials``
    lower_m: np.ndarray  #: [k, 3] bounding box of the plane's faces
    upper_m: np.ndarray  #: [k, 3]
    face_plane: np.ndarray  #: [f] int, the plane a face lies in, −1 for none

    def __len__(self) -> int:
        return len(self.offsets_m)

    def nearest(self, position_m: np.ndarray, count: int) -> np.ndarray:
        """Indices of the ``count`` planes nearest to ``position_m`` (distance to their faces'
        bounding box) that it lies in front of; fewer where fewer qualify."""
        position = np.asarray(position_m, dtype=np.float64)
        in_front = self.normals @ position - self.offsets_m > 1e-3
        gap = np.maximum(np.maximum(self.lower_m - position, position - self.upper_m), 0.0)
        distance = np.where(in_front, np.linalg.norm(gap, axis=1), np.inf)
        order = np.argsort(distance, kind="stable")[:count]
        return order[np.isfinite(distance[order])]


def _find_mirror_planes(scene: Scene, max_planes: int, min_area_m2: float, min_specular: float) -> MirrorPlanes:
    v = scene.vertices_m[scene.faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    normals = scene.face_normals()
    offsets = np.einsum("ij,ij->i", normals, v[:, 0])
    # the farthest the scene reaches along each face's normal: a face there faces out of the scene
    lo, hi = scene.vertices_m.min(axis=0), scene.vertices_m.max(axis=0)
    support = np.where(normals > 0, normals * hi, normals * lo).sum(axis=1)
    specular = np.array([1 - m.diffuse_fraction >= min_specular for m in scene.materials])[scene.face_material]
    candidate = np.flatnonzero(specular & (area > 0) & (offsets < support - 1e-6))
    keys = np.column_stack([np.round(normals * 1e3), np.round(offsets * 100), scene.face_material])[candidate]
    groups, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    group_area = np.bincount(inverse, weights=area[candidate], minlength=len(groups))
    chosen = [g for g in np.argsort(-group_area, kind="stable")[:max_planes] if group_area[g] >= min_area_m2]
    face_plane = np.full(scene.n_faces, -1, dtype=np.int64)
    plane_normals, plane_offsets, plane_material = np.zeros((len(chosen), 3)), np.zeros(len(chosen)), []
    lower, upper = np.zeros((len(chosen), 3)), np.zeros((len(chosen), 3))
    for k, g in enumerate(chosen):
        members = candidate[inverse == g]
        face_plane[members] = k
        n = normals[members].mean(axis=0)
        plane_normals[k] = n / np.linalg.norm(n)
        plane_offsets[k] = np.average(offsets[members], weights=area[members])
        plane_material.append(int(scene.face_material[members[0]]))
        corners = v[members].reshape(-1, 3)
        lower[k], upper[k] = corners.min(axis=0), corners.max(axis=0)
    return MirrorPlanes(plane_normals, plane_offsets, np.array(plane_material, dtype=np.int64), lower, upper,
                        face_plane)


def build_scene(meshes: list[tuple[str, np.ndarray, np.ndarray, str]], library: dict[str, RadarMaterial]) -> Scene:
    """Scene from ``(mesh name, vertices [v, 3], faces [f, 3], material name)`` groups."""
    if not meshes:
        raise SceneError("the scene has no meshes")
    vertices, faces, face_material, face_mesh, materials, names = [], [], [], [], [], []
    index: dict[str, int] = {}
    offset = 0
    for k, (name, v, f, material) in enumerate(meshes):
        if material not in library:
            raise SceneError(f"mesh {name!r}: unknown radar material {material!r}; known: "
                             f"{', '.join(sorted(library))} (or add it in a materials TOML)")
        if material not in index:
            index[material] = len(materials)
            materials.append(library[material])
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        _check_mesh(name, v, f)
        vertices.append(v)
        faces.append(f + offset)
        face_material.append(np.full(len(f), index[material]))
        face_mesh.append(np.full(len(f), k))
        names.append(name)
        offset += len(v)
    return Scene(np.concatenate(vertices), np.concatenate(faces), np.concatenate(face_material), materials,
                 names, np.concatenate(face_mesh))


def _check_mesh(name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Refuse a mesh with a NaN or infinite vertex (it would trace as a different scene, not fail)
    or a face that refers to a vertex it does not have; the message names the mesh and the vertex
    (0-based, in the mesh's own order)."""
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if len(bad):
        raise SceneError(f"mesh {name!r}: vertex {bad[0]} is {vertices[bad[0]].tolist()}, not a finite position "
                         f"({len(bad)} such vertices in all); fix or remove them in the mesh file")
    outside = np.flatnonzero(((faces < 0) | (faces >= len(vertices))).any(axis=1))
    if len(outside):
        raise SceneError(f"mesh {name!r}: face {outside[0]} refers to vertices {faces[outside[0]].tolist()}, but the "
                         f"mesh has {len(vertices)} vertices")


def write_meshes(path: str | Path, meshes: list[tuple[str, np.ndarray, np.ndarray, str]]) -> Path:
    """Write ``(name, vertices [v, 3] m, faces [f, 3], material)`` groups as a GLB / glTF / OBJ file
    (trimesh; one node per group, a PBR material named after its radar material), so that
    ``load_scene`` reads the materials back without a map."""
    import trimesh

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # trimesh's OBJ writer merges materials whose properties are equal whatever their names: a
    # distinct colour per material keeps every name
    colours = {name: [40 + (97 * k) % 180, 40 + (53 * k) % 180, 40 + (29 * k) % 180, 255]  # 29k mod 180: distinct
               for k, name in enumerate(sorted({material for *_, material in meshes}))}
    scene = trimesh.Scene()
    for name, vertices, faces, material in meshes:
        mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)
        pbr = trimesh.visual.material.PBRMaterial(name=material, baseColorFactor=colours[material])
        mesh.visual = trimesh.visual.TextureVisuals(material=pbr)
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    scene.export(path)
    return path


def read_material_map(path: str | Path | None) -> dict[str, str]:
    """``[materials]`` entries of a TOML whose values are strings: mesh/node name glob → material."""
    if path is None:
        return {}
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SceneError(f"{path}: cannot read ({exc})") from exc
    return {k: v for k, v in data.get("materials", {}).items() if isinstance(v, str)}


#: BSDF id prefix (after ``mat-``) of the radio materials radarsim writes with its own ε' and σ
#: (``mat-radarsim_carpet``): Sionna RT refuses a custom material named like an ITU type.
OWN_RADIO_MATERIAL_PREFIX = "radarsim_"


def map_entry(name: str, mapping: dict[str, str]) -> str | None:
    """The glob of ``mapping`` that decides mesh ``name``'s material: the first that matches it."""
    return next((pattern for pattern in mapping if fnmatch.fnmatchcase(name, pattern)), None)


def resolve_material(name: str, own_material: str | None, mapping: dict[str, str],
                     library: dict[str, RadarMaterial]) -> str | None:
    """The radar material of a mesh: the first matching glob of the map, else its own material
    name when the library knows it (``mat-`` prefixes, as Sionna writes them, and radarsim's
    ``radarsim_`` prefix stripped)."""
    pattern = map_entry(name, mapping)
    if pattern is not None:
        return mapping[pattern]
    if own_material:
        own = own_material.removeprefix("mat-").removeprefix(OWN_RADIO_MATERIAL_PREFIX)
        if own in library:
            return own
    return None


def load_scene(path: str | Path, materials_toml: str | Path | None = None, frequency_hz: float = 77e9) -> Scene:
    """Read a mesh file (trimesh) or a Mitsuba XML scene and give every mesh a radar material.

    Unmapped meshes are an error that lists them all; so is an entry of the map that decides no
    mesh's material (a typo, or a glob an earlier one shadows), listing the meshes' names.
    """
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: no such file")
    library = load_library(materials_toml, frequency_hz) if materials_toml else load_library(None, frequency_hz)
    mapping = read_material_map(materials_toml)
    groups = _read_xml(path) if path.suffix.lower() == ".xml" else _read_trimesh(path)
    meshes, unmapped = [], []
    for name, v, f, own in groups:
        material = resolve_material(name, own, mapping, library)
        if material is None:
            unmapped.append(f"{name} (material {own!r})" if own else name)
        else:
            meshes.append((name, v, f, material))
    unused = _unused_entries(mapping, [name for name, *_ in groups])
    if unmapped:
        raise SceneError(f"{path}: no radar material for {len(unmapped)} mesh(es): {', '.join(unmapped)}; map them in "
                         "the [materials] table of a TOML file (glob patterns allowed), e.g. "
                         f"\"{unmapped[0].split()[0]}\" "
                         "= \"concrete\"" + (f"; {materials_toml}: {unused}" if unused else ""))
    if unused:
        raise SceneError(f"{materials_toml}: {unused}")
    try:
        return build_scene(meshes, library)
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None


def scene_files(path: str | Path) -> list[Path]:
    """The files ``load_scene`` reads a scene from: ``path`` and those it refers to that exist (a
    Mitsuba XML scene's mesh files, an OBJ's MTL libraries, a glTF's buffers), e.g. to tell whether
    any of them changed."""
    import json
    import xml.etree.ElementTree as ET

    path = Path(path)
    referred: list[str] = []
    try:
        suffix = path.suffix.lower()
        if suffix == ".xml":
            referred = [e.get("value") for shape in ET.parse(path).getroot().iter("shape")
                        for e in shape.findall("string") if e.get("name") == "filename" and e.get("value")]
        elif suffix == ".obj":
            referred = [line.split(None, 1)[1].strip() for line in path.read_text(errors="replace").splitlines()
                        if line.startswith("mtllib ")]
        elif suffix == ".gltf":
            referred = [b["uri"] for b in json.loads(path.read_text()).get("buffers", [])
                        if isinstance(b.get("uri"), str) and not b["uri"].startswith("data:")]
    except (OSError, ValueError, ET.ParseError, AttributeError, TypeError):
        pass  # load_scene says what is wrong with the file
    return [path] + [p for p in dict.fromkeys((path.parent / r).resolve() for r in referred) if p.is_file()]


#: how many mesh names an error about the material map lists
LISTED_NAMES = 20


def _unused_entries(mapping: dict[str, str], names: list[str]) -> str:
    """What is wrong with the entries of ``mapping`` that decide no mesh's material (empty when
    every entry does): those that match no name, those whose meshes an earlier glob takes; with
    the meshes' names, since such an entry is almost always a typo."""
    deciding = {map_entry(name, mapping) for name in names}
    problems = []
    for pattern in mapping:
        if pattern in deciding:
            continue
        matched = [name for name in names if fnmatch.fnmatchcase(name, pattern)]
        if matched:
            first = map_entry(matched[0], mapping)
            problems.append(f"{pattern!r} matches only meshes an earlier entry maps ({first!r} takes "
                            f"{matched[0]}); move it before {first!r}")
        else:
            problems.append(f"{pattern!r} matches no mesh")
    if not problems:
        return ""
    names = list(dict.fromkeys(names))
    shown = ", ".join(names[:LISTED_NAMES]) + (f", … ({len(names)} in all)" if len(names) > LISTED_NAMES else "")
    entries, decide = ("entries", "decide") if len(problems) > 1 else ("entry", "decides")
    return (f"material map {entries} that {decide} no mesh's material: {'; '.join(problems)}. The meshes are "
            f"named: {shown}; fix or remove the {entries}")


#: trimesh OBJ options: every ``o`` object and ``g`` group (and, within one, every ``usemtl``) its
#: own mesh, plus ``_<usemtl>`` in its name when the MTL file defines several materials (a glob such
#: as ``"wall*"`` maps them all). trimesh's default merges them into one mesh named after the first
#: object, so the map could give only one material. ``_obj_parts`` turns every ``o`` and ``g``
#: line into an object of its own first, so that trimesh's ``object_group`` names
#: (``wall_east_desk`` for ``g desk`` inside ``o wall_east``) never reach the map.
OBJ_SPLIT_OPTIONS = {"split_objects": True, "split_groups": False, "group_material": True}
#: the object name ``_obj_parts`` gives the n-th part of an OBJ file, and how trimesh's node names
#: of it read (trimesh appends ``_<usemtl>``, or ``_1`` to keep names apart)
_OBJ_PART = "radarsim-part-{:06d}-"
_OBJ_PART_NODE = re.compile(r"radarsim-part-(\d{6})-(.*)", re.DOTALL)


def _obj_parts(path: Path, text: str) -> tuple[str, list[str]]:
    """An OBJ file's ``text`` with every ``o`` and ``g`` line turned into an ``o`` line naming a
    placeholder (``_OBJ_PART``), and the name each placeholder stands for, as the file writes it: a
    group's own name (``g desk`` inside ``o wall_east`` is ``desk``), else its object's (a bare
    ``g`` returns to the object). Faces of one object and group are one part wherever they lie; the
    same group name in two objects is two parts (two meshes of that name, apart for the walker). A
    ``v`` line with a NaN or infinite coordinate is refused here, by line and vertex number."""
    lines = text.splitlines()
    parts: dict[tuple[str | None, str | None], int] = {}
    names: list[str] = []
    current_object, vertex = None, 0
    for number, line in enumerate(lines, 1):
        words = line.split(None, 1)
        if not words:
            continue
        if words[0] == "v":
            vertex += 1
            try:
                xyz = [float(x) for x in (words[1].split()[:3] if len(words) > 1 else [])]
            except ValueError:
                continue  # not a number: trimesh says what it cannot read
            if not np.isfinite(xyz).all():
                raise SceneError(f"{path}:{number}: vertex {vertex} is {line.strip()!r}, not a finite position; fix "
                                 "or remove it (faces count vertices from 1 in file order)")
        elif words[0] in ("o", "g"):
            name = words[1].split("#", 1)[0].strip() if len(words) > 1 else ""
            if words[0] == "o":
                current_object, group = name or None, None
            else:
                group = name or None
            key = (current_object, group)
            if key not in parts:
                parts[key] = len(names)
                names.append(group or current_object or path.stem)
            lines[number - 1] = "o " + _OBJ_PART.format(parts[key])
    return "\n".join(lines) + "\n", names


def _part_name(node: str, names: list[str]) -> str:
    """The name of a trimesh node read from ``_obj_parts``' text: its part's name, with what trimesh
    appended (``_<usemtl>``, a ``_1`` that keeps names apart); other nodes keep theirs."""
    match = _OBJ_PART_NODE.fullmatch(node)
    return names[int(match[1])] + match[2] if match and int(match[1]) < len(names) else node


def _read_trimesh(path: Path) -> list[tuple[str, np.ndarray, np.ndarray, str | None]]:
    """Nodes of a trimesh-readable file (OBJ objects and groups kept apart, named as the file
    writes them) with their world transform and own material name."""
    import trimesh

    names: list[str] = []
    try:
        if path.suffix.lower() == ".obj":
            text, names = _obj_parts(path, trimesh.util.decode_text(path.read_bytes()))
            loaded = trimesh.load(trimesh.util.wrap_as_stream(text.encode()), file_type="obj", force="scene",
                                  process=False, resolver=trimesh.resolvers.FilePathResolver(str(path)),
                                  **OBJ_SPLIT_OPTIONS)
        else:
            loaded = trimesh.load(path, force="scene", process=False)
    except SceneError:
        raise
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        raise SceneError(f"{path}: trimesh cannot read it ({exc})") from exc
    groups = []
    for node in loaded.graph.nodes_geometry:
        transform, geometry_name = loaded.graph[node]
        mesh = loaded.geometry[geometry_name]
        if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            continue
        vertices = trimesh.transform_points(mesh.vertices, transform)
        material = getattr(getattr(mesh.visual, "material", None), "name", None)
        groups.append((_part_name(str(node), names), vertices, np.asarray(mesh.faces), material))
    if not groups:
        raise SceneError(f"{path}: no triangle meshes in the file")
    return groups


def _read_xml(path: Path) -> list[tuple[str, np.ndarray, np.ndarray, str | None]]:
    """Shapes of a Mitsuba 3 XML scene: file-based meshes (``ply``, ``obj``, ``stl``) with their
    ``to_world`` transform and BSDF id. Parsed directly, so scenes written for Sionna RT (whose
    ``itu-radio-material`` BSDFs are not Mitsuba plugins) load without Sionna."""
    import xml.etree.ElementTree as ET

    import trimesh

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise SceneError(f"{path}: not a readable XML scene ({exc})") from exc
    bsdf_ids = {b.get("id") for b in root.iter("bsdf") if b.get("id")}
    groups = []
    for k, shape in enumerate(root.iter("shape")):
        kind, name = shape.get("type"), shape.get("id") or f"shape_{k}"
        if kind not in ("ply", "obj", "stl"):
            raise SceneError(f"{path}: shape {name!r} has type {kind!r}; only ply, obj and stl meshes are supported "
                             "(convert it to a mesh file)")
        filename = next((e.get("value") for e in shape.findall("string") if e.get("name") == "filename"), None)
        if filename is None:
            raise SceneError(f"{path}: shape {name!r} has no filename")
        mesh_path = (path.parent / filename).resolve()
        try:
            mesh = trimesh.load(mesh_path, force="mesh", process=False)
        except Exception as exc:  # noqa: BLE001
            raise SceneError(f"{path}: shape {name!r}: cannot read {mesh_path} ({exc})") from exc
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        transform = shape.find("transform")
        if transform is not None:
            vertices = trimesh.transform_points(vertices, _xml_transform(transform, path, name))
        ref = shape.find("ref")
        bsdf = ref.get("id") if ref is not None else None
        inline = shape.find("bsdf")
        if bsdf is None and inline is not None:
            bsdf = inline.get("id") or next((e.get("value") for e in inline.iter("string") if e.get("name") == "type"),
                                            None)
        if bsdf is not None and ref is not None and bsdf not in bsdf_ids:
            raise SceneError(f"{path}: shape {name!r} refers to BSDF {bsdf!r}, which the file does not define")
        groups.append((name, vertices, np.asarray(mesh.faces), bsdf))
    if not groups:
        raise SceneError(f"{path}: no <shape> elements")
    return groups


def _xml_transform(element, path: Path, name: str) -> np.ndarray:
    """4 × 4 matrix of a Mitsuba ``<transform>`` (matrix, translate, scale; applied in order)."""
    total = np.eye(4)
    for op in element:
        m = np.eye(4)
        if op.tag == "matrix":
            m = np.array([float(v) for v in op.get("value").replace(",", " ").split()]).reshape(4, 4)
        elif op.tag == "translate":
            m[:3, 3] = [float(op.get(a, 0)) for a in "xyz"]
        elif op.tag == "scale":
            if op.get("value") is not None:
                m[:3, :3] *= float(op.get("value"))
            else:
                m[:3, :3] = np.diag([float(op.get(a, 1)) for a in "xyz"])
        else:
            raise SceneError(f"{path}: shape {name!r}: transform <{op.tag}> is not supported (use matrix, "
                             "translate or scale)")
        total = m @ total
    return total


def box_mesh(center_m, size_m) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box as (vertices [8, 3], faces [12, 3]) with outward normals."""
    import trimesh

    box = trimesh.creation.box(extents=size_m)
    box.apply_translation(center_m)
    return np.asarray(box.vertices), np.asarray(box.faces)


def quad_mesh(corner_m, edge_u_m, edge_v_m) -> tuple[np.ndarray, np.ndarray]:
    """A planar quad (two triangles), normal along edge_u × edge_v."""
    c, u, v = (np.asarray(a, dtype=np.float64) for a in (corner_m, edge_u_m, edge_v_m))
    return np.array([c, c + u, c + u + v, c + v]), np.array([[0, 1, 2], [0, 2, 3]])


def sphere_mesh(center_m, radius_m: float, subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere (outward normals)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_m)
    sphere.apply_translation(center_m)
    return np.asarray(sphere.vertices), np.asarray(sphere.faces)


def trihedral_mesh(apex_m, opening_direction, edge_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A square trihedral corner reflector: three mutually perpendicular square plates of side
    ``edge_m`` meeting at ``apex_m``, its symmetry axis along ``opening_direction``."""
    a = edge_m
    plates = [quad_mesh([0, 0, 0], [a, 0, 0], [0, a, 0]), quad_mesh([0, 0, 0], [0, a, 0], [0, 0, a]),
              quad_mesh([0, 0, 0], [0, 0, a], [a, 0, 0])]
    vertices = np.concatenate([p[0] for p in plates])
    faces = np.concatenate([p[1] + 4 * k for k, p in enumerate(plates)])
    # rotate (1, 1, 1)/√3 onto the opening direction
    source = np.ones(3) / np.sqrt(3)
    target = np.asarray(opening_direction, dtype=np.float64)
    target = target / np.linalg.norm(target)
    v = np.cross(source, target)
    c = float(source @ target)
    if np.linalg.norm(v) < 1e-12:
        rotation = np.eye(3) if c > 0 else -np.eye(3)
    else:
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        rotation = np.eye(3) + vx + vx @ vx * (1 / (1 + c))
    return vertices @ rotation.T + np.asarray(apex_m, dtype=np.float64), faces
