"""Mesh files of a URDF: where they are, and whether Coal can use them.

Coal trusts its meshes: qhull (the convex hull of a collision mesh) crashes the process on a
flat or collinear mesh, on NaN or inf vertices and on a mesh scaled by 0; a NaN vertex also
makes the bounding-volume fit print "too many iterations" and build garbage. The checks here
run before Coal sees a mesh and raise :class:`~ovf_pin.errors.ModelError` naming the mesh file
and its link:

* :func:`mesh_references`: every ``<mesh filename>`` of a URDF, resolved the way Pinocchio
  resolves it (``package://`` and relative paths searched in the package folders in order).
* :func:`check_mesh_files`: the files exist and their vertices are finite (STL, binary or
  ASCII, and OBJ are read here; other formats are checked after loading, from Coal's
  vertices, by :func:`check_vertices`).
* :func:`check_hull_points`: the points of a collision mesh span a volume, so its convex hull
  exists. A flat plate is refused, not thickened: a planner cannot tell how thick the real
  part is, so the fix (a thickness in the mesh, or a ``<box>``) is left to the URDF's author.
"""

from __future__ import annotations

import os
import re
import struct
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovf_pin.errors import ModelError

__all__ = [
    "MeshReference",
    "check_hull_points",
    "check_mesh_files",
    "check_vertices",
    "mesh_references",
    "read_mesh_vertices",
    "resolve_mesh",
]

#: Smallest extent of a hull relative to its largest [-] (0.1 mm on a 1 m part): below it the
#: points are taken as flat (or collinear). Coal's qhull crashed the process on tetrahedra
#: 1e-5 of their length thin and on 60-point slabs 1e-7 thin (and not above 3e-5).
_FLAT_RTOL = 1e-4

#: Largest mesh file read here [bytes]; bigger files are checked after loading.
_MAX_READ = 256 * 2**20

_ASCII_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", re.IGNORECASE)


@dataclass(frozen=True)
class MeshReference:
    """One ``<mesh>`` of a URDF.

    Attributes:
        link: Name of the link that carries it.
        kind: ``"collision"`` or ``"visual"``.
        filename: The ``filename`` attribute as written.
        path: The file Pinocchio loads for it, or ``None`` when none is found.
    """

    link: str
    kind: str
    filename: str
    path: Path | None

    def describe(self) -> str:
        """``"mesh 'FILE' (kind) of link 'LINK'"``, for messages."""
        shown = self.path if self.path is not None else self.filename
        return f"{self.kind} mesh '{shown}' of link '{self.link}'"


def _ros_package_path() -> list[str]:
    """The folders of ``$ROS_PACKAGE_PATH``, which Pinocchio searches after package_dirs."""
    return [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]


def resolve_mesh(filename: str, package_dirs: Sequence[str | Path]) -> Path | None:
    """The file a URDF mesh ``filename`` names, searched as Pinocchio searches it.

    ``package://pkg/x.stl`` and a relative ``x.stl`` are looked for in each of
    ``package_dirs`` in order, then in ``$ROS_PACKAGE_PATH``; ``file:///abs`` and absolute
    paths are taken as they are.

    Returns:
        The path, or ``None`` when no such file exists.
    """
    package_dirs = [*package_dirs, *_ros_package_path()]
    if "://" in filename:
        scheme, rest = filename.split("://", 1)
        if scheme == "file":
            candidates = [Path(rest)]
        elif scheme in ("package", "model"):
            candidates = [Path(f"{d}/{rest}") for d in package_dirs]
        else:
            return None
    elif Path(filename).is_absolute():
        candidates = [Path(filename)]
    else:
        candidates = [Path(f"{d}/{filename}") for d in package_dirs]
    for candidate in candidates:
        try:
            if candidate.is_file():
                return candidate
        except OSError:  # a symlink loop, a name too long: not a usable file
            continue
    return None


def mesh_references(
    text: str, package_dirs: Sequence[str | Path], kinds: Iterable[str] = ("collision", "visual")
) -> list[MeshReference]:
    """Every ``<mesh>`` of the URDF ``text`` under ``<collision>`` or ``<visual>`` (``kinds``).

    Args:
        text: The URDF document.
        package_dirs: Folders searched, in order, for ``package://`` and relative paths.
        kinds: Which geometry to list.

    Returns:
        The references in document order (an unparsable document has none: the URDF checks
        of :mod:`ovf_pin.model_check` report it).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return []
    wanted = set(kinds)
    out = []
    for link in root.iter("link"):
        for kind in ("collision", "visual"):
            if kind not in wanted:
                continue
            for elem in link.findall(kind):
                for mesh in elem.iter("mesh"):
                    filename = mesh.get("filename")
                    if filename:
                        path = resolve_mesh(filename, package_dirs)
                        out.append(MeshReference(link.get("name", "?"), kind, filename, path))
    return out


def _read_stl(data: bytes) -> np.ndarray:
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * count:  # binary: 50 bytes per triangle
            record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tris = np.frombuffer(data, dtype=record, count=count, offset=84)
            return tris["v"].reshape(-1, 3).astype(float)
    if data.lstrip()[:5].lower() != b"solid":
        raise ValueError(
            "neither a binary STL (its size does not match its triangle count) nor an ASCII "
            "STL (it does not start with 'solid')"
        )
    rows = []
    for match in _ASCII_VERTEX.finditer(data):
        try:
            rows.append([float(x) for x in match.groups()])
        except ValueError:
            raise ValueError(
                f"'{match.group(0).decode(errors='replace')}' is not 3 numbers"
            ) from None
    return np.array(rows, dtype=float).reshape(-1, 3)


def _read_obj(data: bytes) -> np.ndarray:
    rows = []
    for line in data.splitlines():
        parts = line.split()
        if parts[:1] == [b"v"]:
            try:
                rows.append([float(x) for x in parts[1:4]])
            except ValueError:
                raise ValueError(f"'{line.decode(errors='replace')}' is not a vertex") from None
    return np.array(rows, dtype=float).reshape(-1, 3)


def read_mesh_vertices(path: str | Path) -> np.ndarray | None:
    """Vertices (k, 3) of an STL (binary or ASCII) or OBJ file, in the file's units.

    Returns:
        The vertices, or ``None`` for another format (or a file too big to read here).

    Raises:
        ModelError: The file cannot be read or is not a valid STL / OBJ.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".stl", ".obj"):
        return None
    try:
        if path.stat().st_size > _MAX_READ:
            return None
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read mesh {path}: {exc}") from None
    try:
        return _read_stl(data) if suffix == ".stl" else _read_obj(data)
    except ValueError as exc:
        raise ModelError(f"mesh {path} is damaged: {exc}; export it again") from None


def check_vertices(vertices: np.ndarray, what: str) -> None:
    """Refuse vertices that are not finite, or a mesh without any.

    Args:
        vertices: (k, 3) [m] or in the file's units.
        what: The mesh, for the message (e.g. :meth:`MeshReference.describe`).

    Raises:
        ModelError: Naming ``what`` and the first bad vertex.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if len(vertices) == 0:
        raise ModelError(f"{what} has no vertices; export the mesh again or remove it")
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if len(bad):
        raise ModelError(
            f"{what}: vertex {int(bad[0])} is {vertices[bad[0]].tolist()}, not finite "
            f"({len(bad)} such vertices); the file is damaged: export the mesh again"
        )


def check_mesh_files(refs: Iterable[MeshReference], searched: Sequence[str | Path]) -> None:
    """The referenced mesh files exist and their vertices are finite.

    Args:
        refs: From :func:`mesh_references`.
        searched: The folders that were searched (for the message of a missing file).

    Raises:
        ModelError: A missing, unreadable or damaged file, or non-finite vertices.
    """
    for ref in refs:
        if ref.path is None:
            raise ModelError(
                f"{ref.describe()} not found; searched {[str(d) for d in searched]}. Give "
                "package_dirs (the folder that holds the package folders) or fix the path"
            )
        vertices = read_mesh_vertices(ref.path)
        if vertices is not None:
            check_vertices(vertices, ref.describe())


def check_hull_points(points: np.ndarray, what: str) -> None:
    """Refuse points whose convex hull has no volume (what qhull cannot hull).

    Args:
        points: (k, 3) [m], e.g. the vertices of a collision mesh after scaling.
        what: The mesh, for the message.

    Raises:
        ModelError: Non-finite points, fewer than 4, or all of them on a plane or a line.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    check_vertices(points, what)
    centred = points - points.mean(axis=0)
    widths = np.zeros(3)  # the extents [m] along the principal axes, largest first
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    found = np.ptp(centred @ axes.T, axis=0)
    widths[: len(found)] = found
    largest = float(widths[0])
    if largest == 0.0:
        shape = "a single point (a mesh scale of 0?)"
    elif widths[1] <= _FLAT_RTOL * largest:
        shape = "flat: its vertices lie on one line"
    elif widths[2] <= _FLAT_RTOL * largest:
        shape = (
            f"flat: all its vertices lie within {widths[2]:.3g} m of one plane "
            f"({widths[2] / largest:.2g} of its length {largest:.3g} m)"
        )
    else:
        return
    raise ModelError(
        f"{what} is {shape}, so it has no convex hull (no volume) for collision checks; give "
        "the part a thickness in the mesh, replace it by a <box> (a thin one is fine), or use "
        "collision = 'capsules'"
    )
