"""A robot's visual geometry as meshcat objects: mesh files embedded, primitives as shapes.

Every object of a ``pinocchio.GeometryModel`` becomes one meshcat object whose data travels
with the scene, so a self-contained HTML page holds the meshes themselves:

- STL, DAE and OBJ files are embedded from their contents (meshcat's ``_meshfile`` types,
  parsed by three.js in the browser). A DAE keeps its own materials and its textures (as
  data URLs) unless the URDF gave the visual a colour, which then replaces them; an OBJ with
  an ``mtllib`` likewise keeps its material library. STL files take the URDF colour.
- Boxes, spheres, cylinders and capsules are drawn as shapes of their size.
- Any other geometry that Coal loaded as triangles (e.g. a mesh format meshcat cannot parse)
  is sent as those triangles.

``meshScale`` is baked into each object's own matrix, so the scene transforms (and the
animation tracks, which carry position and quaternion only) stay rigid: each object is placed
at its world pose ``oMg`` from ``pinocchio.updateGeometryPlacements``.
"""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import ModelError

__all__ = ["MESH_FORMATS", "VisualPart", "visual_parts", "visual_placements"]

#: Mesh file suffixes embedded as files (others fall back to Coal's triangles).
MESH_FORMATS = (".stl", ".dae", ".obj")
#: Objects of a mounted model that the viewer draws itself (the satellite box).
SKIPPED = ("satellite_body",)

_IMAGE_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}


@dataclass(frozen=True)
class VisualPart:
    """One visual object, ready for meshcat.

    Attributes:
        name: Its name below the viewer's ``visuals`` group (the geometry object's name,
            '/' replaced by '_').
        geometry_id: Index of the object in the ``GeometryModel``.
        objects: Its meshcat objects (for ``SetObject``), each with the scale in its own
            matrix: one, or one per piece of a DAE file that had to be split (see
            :func:`_dae_pieces`), drawn at ``<name>/<i>`` below the part's node.
        source: The mesh file embedded, or the primitive's kind (e.g. ``"box"``).
    """

    name: str
    geometry_id: int
    objects: tuple[Any, ...]
    source: str


def _mg() -> Any:
    import meshcat.geometry as mg

    return mg


def _column_major(matrix: np.ndarray) -> list[float]:
    """three.js reads a Matrix4 from a column-major array."""
    return [float(x) for x in np.asarray(matrix, float).T.flatten()]


def _material(rgba: np.ndarray) -> Any:
    mg = _mg()
    rgb = np.clip(np.asarray(rgba, float)[:3], 0.0, 1.0)
    r, g, b = np.rint(rgb * 255).astype(int).tolist()
    color = r << 16 | g << 8 | b
    alpha = float(np.clip(rgba[3], 0.0, 1.0))
    return mg.MeshPhongMaterial(color=color, opacity=alpha, transparent=alpha < 1.0)


def _mesh_classes() -> tuple[type, type, type]:
    """meshcat classes built lazily (meshcat is an optional dependency)."""
    mg = _mg()

    class PlacedMesh(mg.Mesh):
        """A geometry and material with an intrinsic matrix (scale, axis convention)."""

        def __init__(self, geometry: Any, material: Any, matrix: np.ndarray):
            super().__init__(geometry, material)
            self.matrix = np.asarray(matrix, float)

        def lower(self) -> dict[str, Any]:
            data = super().lower()
            data["object"]["matrix"] = _column_major(self.matrix)
            return data

    class FileGeometry(mg.Geometry):
        """A mesh file's geometry only (its materials dropped: the URDF colour is used)."""

        def __init__(self, contents: Any, mesh_format: str):
            super().__init__()
            self.contents = contents
            self.mesh_format = mesh_format

        def lower(self, object_data: Any) -> dict[str, Any]:
            return {
                "type": "_meshfile_geometry",
                "uuid": self.uuid,
                "format": self.mesh_format,
                "data": self.contents,
            }

    class FileObject(mg.Object):
        """A mesh file with its own materials (and textures as data URLs)."""

        def __init__(
            self,
            contents: str,
            mesh_format: str,
            matrix: np.ndarray,
            resources: dict[str, str],
            mtl_library: str | None = None,
        ):
            mg.SceneElement.__init__(self)
            self.contents = contents
            self.mesh_format = mesh_format
            self.matrix = np.asarray(matrix, float)
            self.resources = resources
            self.mtl_library = mtl_library

        def lower(self) -> dict[str, Any]:
            obj: dict[str, Any] = {
                "uuid": self.uuid,
                "type": "_meshfile_object",
                "format": self.mesh_format,
                "data": self.contents,
                "resources": self.resources,
                "matrix": _column_major(self.matrix),
            }
            if self.mtl_library is not None:
                obj["mtl_library"] = self.mtl_library
            return {
                "metadata": {"version": 4.5, "type": "Object"},
                "geometries": [],
                "materials": [],
                "object": obj,
            }

    return PlacedMesh, FileGeometry, FileObject


# ---------------------------------------------------------------------- mesh files
def _stl_triangles(raw: bytes, name: str, path: Path) -> np.ndarray:
    """The triangles (m, 3, 3) [file units] of a binary or ASCII STL file."""
    if len(raw) >= 84:
        count = int(np.frombuffer(raw, dtype="<u4", count=1, offset=80)[0])
        if len(raw) == 84 + 50 * count:
            record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            return np.frombuffer(raw, dtype=record, count=count, offset=84)["v"].astype(float)
    if raw.lstrip()[:5].lower() == b"solid":
        text = raw.decode("ascii", errors="replace")
        number = r"([-+0-9.eE]+)"
        found = re.findall(rf"vertex\s+{number}\s+{number}\s+{number}", text)
        if found and len(found) % 3 == 0:
            return np.array(found, dtype=float).reshape(-1, 3, 3)
    raise ModelError(f"visual '{name}': {path} is not a readable STL file (binary or ASCII)")


def _stl_with_normals(triangles: np.ndarray) -> bytes:
    """A binary STL of ``triangles`` (m, 3, 3) with their face normals.

    Many exported STL files carry zero normals, which three.js would use as they are (and
    light the mesh black): the normals are recomputed from the counter-clockwise vertices.
    """
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0.0)
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    out = np.zeros(len(triangles), dtype=record)
    out["n"] = normal
    out["v"] = triangles
    header = b"ovf_pin".ljust(80, b" ") + np.uint32(len(triangles)).tobytes()
    return header + out.tobytes()


def _read_text(path: Path, name: str) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ModelError(
            f"visual '{name}': cannot read its mesh file {path} ({exc.strerror}); "
            "check the URDF's filename or the package_dirs"
        ) from None


def _data_url(path: Path) -> str:
    mime = _IMAGE_MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _dae_textures(text: str, folder: Path) -> dict[str, str]:
    """The images a DAE file references, as data URLs keyed by the reference (none: {})."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return {}
    out = {}
    for elem in root.iter():
        if not elem.tag.endswith("library_images"):
            continue
        for init in elem.iter():
            if init.tag.endswith("init_from") and init.text and init.text.strip():
                ref = init.text.strip()
                file = Path(ref.removeprefix("file://"))
                file = file if file.is_absolute() else folder / file
                if file.is_file():
                    out[ref] = _data_url(file)
    return out


def _obj_material_library(text: str, folder: Path) -> tuple[str | None, dict[str, str]]:
    """An OBJ file's ``mtllib`` text and the textures that library names (none: None)."""
    match = re.search(r"^\s*mtllib\s+(.+?)\s*$", text, flags=re.M)
    if match is None or not (folder / match.group(1)).is_file():
        return None, {}
    mtl = (folder / match.group(1)).read_text(encoding="utf-8", errors="replace")
    resources = {}
    for ref in re.findall(r"^\s*map_\w+\s+(?:-\S+\s+\S+\s+)*(\S+)\s*$", mtl, flags=re.M):
        if (folder / ref).is_file():
            resources[ref] = _data_url(folder / ref)
    return mtl, resources


_PRIMITIVES = ("triangles", "polylist", "polygons", "trifans", "tristrips", "lines", "linestrips")
_INSTANCES = ("instance_geometry", "instance_node", "instance_camera", "instance_light")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _dae_pieces(text: str) -> list[str]:
    """The DAE file as DAE texts that meshcat draws with all their materials.

    meshcat merges all meshes of a DAE into one geometry with one material per mesh; a mesh
    with several materials (one geometry, several ``<triangles material=...>``) then loses
    its faces. Such a file is split into one file per ``<instance_geometry>`` (each keeping
    the nodes above it and their transforms, and only its own geometry), which meshcat draws
    with its material groups intact. Files that need no split (or that use
    ``<instance_node>``) come back whole.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return [text]
    ns = root.tag[1:].split("}")[0] if root.tag.startswith("{") else ""
    for elem in root.iter():
        elem.tag = _local(elem.tag)
    geometries = {g.get("id"): g for g in root.iter("geometry")}
    multi = {
        gid
        for gid, g in geometries.items()
        if sum(_local(c.tag) in _PRIMITIVES for m in g.iter("mesh") for c in m) > 1
    }
    scene_ref = root.find("scene/instance_visual_scene")
    scenes = {v.get("id"): v for v in root.iter("visual_scene")}
    scene = scenes.get((scene_ref.get("url") or "#")[1:]) if scene_ref is not None else None
    if scene is None or not multi or any(True for _ in root.iter("instance_node")):
        return [text]
    # Paths (child indices from the visual scene) to every instance_geometry.
    paths: list[tuple[int, ...]] = []

    def walk(elem: ET.Element, path: tuple[int, ...]) -> None:
        for i, child in enumerate(elem):
            if child.tag == "instance_geometry":
                paths.append((*path, i))
            elif child.tag == "node":
                walk(child, (*path, i))

    walk(scene, ())
    if len(paths) < 2:
        return [text]
    libraries = root.find("library_geometries")
    pieces = []
    for path in paths:
        keep = _follow(scene, path).get("url", "#")[1:]
        piece = _dae_piece(root, scene, libraries, path, keep)
        if ns:
            piece.set("xmlns", ns)
        pieces.append(ET.tostring(piece, encoding="unicode"))
    return pieces


def _follow(elem: ET.Element, path: tuple[int, ...]) -> ET.Element:
    for i in path:
        elem = elem[i]
    return elem


def _dae_piece(
    root: ET.Element,
    scene: ET.Element,
    libraries: ET.Element | None,
    path: tuple[int, ...],
    geometry_id: str,
) -> ET.Element:
    """A copy of ``root`` with only the geometry at ``path`` in ``scene`` and its nodes."""
    import copy

    # Copy everything but the geometry library and the scene, then add back only what
    # this piece needs (deep-copying every geometry for every piece would be slow).
    saved_geometries = list(libraries) if libraries is not None else []
    saved_scene = list(scene)
    if libraries is not None:
        for g in saved_geometries:
            libraries.remove(g)
    for c in saved_scene:
        scene.remove(c)
    try:
        piece = copy.deepcopy(root)
    finally:
        if libraries is not None:
            libraries.extend(saved_geometries)
        scene.extend(saved_scene)
    if libraries is not None:
        target = piece.find("library_geometries")
        target.extend(g for g in saved_geometries if g.get("id") == geometry_id)
    piece_scene = next(v for v in piece.iter("visual_scene") if v.get("id") == scene.get("id"))
    src, dst = scene, piece_scene
    for depth, index in enumerate(path):
        leaf = depth == len(path) - 1
        for i, child in enumerate(src):
            if child.tag in _INSTANCES or child.tag == "node":
                if i == index:
                    if leaf:
                        dst.append(child)  # shared, not copied: serialized once
                    else:
                        node = ET.SubElement(dst, "node", child.attrib)
                        next_src, next_dst = child, node
                continue
            if src is not scene:
                dst.append(child)  # transforms (<matrix>, <translate>, ...) of this node
        if not leaf:
            src, dst = next_src, next_dst
    return piece


def _mesh_file_objects(obj: pin.GeometryObject) -> tuple[Any, ...] | None:
    """The meshcat objects of a visual given by a mesh file, or None for other formats."""
    path = Path(obj.meshPath)
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        return None
    placed, file_geometry, file_object = _mesh_classes()
    scale = np.diag([*np.asarray(obj.meshScale, float), 1.0])
    own_materials = not obj.overrideMaterial
    if suffix == ".stl":
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ModelError(
                f"visual '{obj.name}': cannot read its mesh file {path} ({exc.strerror}); "
                "check the URDF's filename or the package_dirs"
            ) from None
        import umsgpack

        stl = _stl_with_normals(_stl_triangles(raw, obj.name, path))
        contents = umsgpack.Ext(0x12, stl)  # a Uint8Array in the browser
        return (placed(file_geometry(contents, "stl"), _material(obj.meshColor), scale),)
    text = _read_text(path, obj.name)
    if suffix == ".dae" and own_materials:
        textures = _dae_textures(text, path.parent)
        return tuple(file_object(t, "dae", scale, textures) for t in _dae_pieces(text))
    if suffix == ".obj" and own_materials:
        mtl, resources = _obj_material_library(text, path.parent)
        if mtl is not None:
            return (file_object(text, "obj", scale, resources, mtl_library=mtl),)
    return (placed(file_geometry(text, suffix[1:]), _material(obj.meshColor), scale),)


# ---------------------------------------------------------------------- primitives
def _capsule(radius: float, half_length: float, n: int = 24, rings: int = 6) -> Any:
    """A capsule along z (half_length [m] is the cylinder part's) as a triangle mesh."""
    mg = _mg()
    # Profile from the bottom pole to the top pole: (radial distance, z).
    bottom = [
        (radius * np.sin(a), -half_length - radius * np.cos(a))
        for a in np.linspace(0.0, 0.5 * np.pi, rings + 1)
    ]
    top = [(r, -z) for r, z in reversed(bottom)]
    profile = np.array(bottom + top)  # (2 rings + 2, 2)
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring_xyz = [
        np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full(n, z)]) for r, z in profile
    ]
    vertices = np.vstack(ring_xyz)
    faces = []
    for k in range(len(profile) - 1):
        for j in range(n):
            a, b = k * n + j, k * n + (j + 1) % n
            c, d = a + n, b + n
            faces += [(a, b, d), (a, d, c)]
    return mg.TriangularMeshGeometry(vertices, np.array(faces, dtype=np.int32))


def _primitive(obj: pin.GeometryObject) -> tuple[Any, np.ndarray, str] | None:
    """(meshcat geometry, intrinsic matrix, kind) of a primitive shape, or None."""
    import coal

    mg = _mg()
    g = obj.geometry
    eye = np.eye(4)
    if isinstance(g, coal.Box):
        return mg.Box((2.0 * np.asarray(g.halfSide, float)).tolist()), eye, "box"
    if isinstance(g, coal.Sphere):
        return mg.Sphere(float(g.radius)), eye, "sphere"
    if isinstance(g, coal.Cylinder):
        # three.js cylinders run along y, Coal's along z: rotate y onto z.
        y_to_z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
        return mg.Cylinder(2.0 * float(g.halfLength), float(g.radius)), y_to_z, "cylinder"
    if isinstance(g, coal.Capsule):
        return _capsule(float(g.radius), float(g.halfLength)), eye, "capsule"
    return None


def _triangles(obj: pin.GeometryObject) -> Any | None:
    """Coal's own triangles of a mesh (already scaled at load time), or None."""
    import coal

    mg = _mg()
    g = obj.geometry
    if isinstance(g, coal.BVHModelBase) and g.num_tris > 0:
        faces = np.array([[g.tri_indices(k)[i] for i in range(3)] for k in range(g.num_tris)])
        vertices = np.asarray(g.vertices(), dtype=np.float32)
    elif isinstance(g, coal.Convex) and g.num_polygons > 0:
        faces = np.array([[g.polygons(k)[i] for i in range(3)] for k in range(g.num_polygons)])
        vertices = np.asarray(g.points(), dtype=np.float32)
    else:
        return None
    return mg.TriangularMeshGeometry(vertices, faces.astype(np.int32))


# ---------------------------------------------------------------------- public
def visual_parts(
    visual_model: pin.GeometryModel, skip: Sequence[str] = SKIPPED
) -> list[VisualPart]:
    """meshcat objects for every object of ``visual_model`` (except those named in ``skip``).

    Args:
        visual_model: Visual geometry of a robot (``robot.visual_model``).
        skip: Names of objects not to draw (by default the mounted satellite's box, which
            the viewer draws itself).

    Returns:
        One part per drawn object, in the model's order.

    Raises:
        ModelError: A mesh file cannot be read, or an object has a geometry the viewer
            cannot draw (the message names it).
    """
    placed, _, _ = _mesh_classes()
    parts = []
    for gid, obj in enumerate(visual_model.geometryObjects):
        if obj.name in skip:
            continue
        name = obj.name.replace("/", "_")
        meshes = _mesh_file_objects(obj) if obj.meshPath else None
        if meshes is not None:
            parts.append(VisualPart(name, gid, meshes, str(obj.meshPath)))
            continue
        prim = _primitive(obj)
        if prim is not None:
            geometry, intrinsic, kind = prim
            parts.append(
                VisualPart(
                    name, gid, (placed(geometry, _material(obj.meshColor), intrinsic),), kind
                )
            )
            continue
        tris = _triangles(obj)
        if tris is None:
            raise ModelError(
                f"visual '{obj.name}': the viewer cannot draw a "
                f"{type(obj.geometry).__name__} (use a box, sphere, cylinder, capsule or an "
                f"STL/DAE/OBJ mesh); draw the robot as segments instead"
            )
        parts.append(
            VisualPart(
                name,
                gid,
                (placed(tris, _material(obj.meshColor), np.eye(4)),),
                f"triangles of {obj.meshPath or type(obj.geometry).__name__}",
            )
        )
    return parts


def visual_placements(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    parts: Sequence[VisualPart],
    states: Sequence[np.ndarray],
) -> list[list[np.ndarray]]:
    """World poses oMg (4 x 4, rigid) of each part at each configuration.

    Args:
        model: The robot's Pinocchio model (``robot.model``).
        visual_model: The geometry model ``parts`` were built from.
        parts: Parts from :func:`visual_parts`.
        states: Configurations (nq,) each.

    Returns:
        ``out[k][i]``: the pose of ``parts[k]`` in the world frame at ``states[i]``.
    """
    data = model.createData()  # our own: the robot's Data stays untouched
    geom_data = visual_model.createData()
    out: list[list[np.ndarray]] = [[] for _ in parts]
    for q in states:
        pin.forwardKinematics(model, data, np.asarray(q, float))
        pin.updateGeometryPlacements(model, data, visual_model, geom_data)
        for k, part in enumerate(parts):
            out[k].append(geom_data.oMg[part.geometry_id].homogeneous.copy())
    return out
