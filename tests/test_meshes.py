"""Mesh files of a URDF: resolution as Pinocchio does it, reading STL/OBJ, the hull checks."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from ovf_pin.errors import ModelError
from ovf_pin.meshes import (
    check_hull_points,
    check_mesh_files,
    mesh_references,
    read_mesh_vertices,
    resolve_mesh,
)

TETRAHEDRON = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])


def binary_stl(triangles: np.ndarray) -> bytes:
    """A binary STL of ``triangles`` (n, 3, 3)."""
    data = bytearray(80) + struct.pack("<I", len(triangles))
    for tri in triangles:
        data += struct.pack("<3f", 0.0, 0.0, 0.0) + struct.pack("<9f", *np.ravel(tri)) + b"\0\0"
    return bytes(data)


def test_resolve_mesh_searches_like_pinocchio(tmp_path, monkeypatch):
    """package:// and relative paths: package_dirs in order, then ROS_PACKAGE_PATH."""
    first, second, ros = tmp_path / "a", tmp_path / "b", tmp_path / "ros"
    for folder in (first, second, ros):
        (folder / "pkg").mkdir(parents=True)
    (second / "pkg" / "m.stl").write_bytes(b"x")
    (first / "pkg" / "m.stl").write_bytes(b"x")
    (ros / "pkg" / "r.stl").write_bytes(b"x")
    dirs = [str(first), str(second)]
    assert resolve_mesh("package://pkg/m.stl", dirs) == first / "pkg" / "m.stl"
    assert resolve_mesh("pkg/m.stl", dirs[::-1]) == second / "pkg" / "m.stl"
    absolute = str(first / "pkg" / "m.stl")
    assert resolve_mesh(absolute, []) == first / "pkg" / "m.stl"
    assert resolve_mesh("file://" + absolute, []) == first / "pkg" / "m.stl"
    assert resolve_mesh("package://pkg/r.stl", dirs) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(ros))
    assert resolve_mesh("package://pkg/r.stl", dirs) == ros / "pkg" / "r.stl"
    assert resolve_mesh("http://host/m.stl", dirs) is None


def test_mesh_references_name_link_and_kind(tmp_path):
    """Every <mesh> under <collision> or <visual>, with its link; a missing file is named."""
    (tmp_path / "c.stl").write_bytes(binary_stl(TETRAHEDRON[[[0, 1, 2], [0, 1, 3]]]))
    text = (
        "<robot name='r'><link name='a'>"
        "<collision><geometry><mesh filename='c.stl'/></geometry></collision>"
        "<visual><geometry><mesh filename='v.dae'/></geometry></visual></link></robot>"
    )
    refs = mesh_references(text, [str(tmp_path)])
    assert [(r.link, r.kind, r.filename) for r in refs] == [
        ("a", "collision", "c.stl"),
        ("a", "visual", "v.dae"),
    ]
    assert refs[0].path == tmp_path / "c.stl" and refs[1].path is None
    check_mesh_files(refs[:1], [tmp_path])
    with pytest.raises(ModelError, match=r"visual mesh 'v\.dae' of link 'a' not found"):
        check_mesh_files(refs, [tmp_path])
    assert mesh_references(text, [], kinds=["visual"])[0].kind == "visual"
    assert mesh_references("<robot", []) == []


def test_read_mesh_vertices_binary_ascii_obj(tmp_path):
    """STL (binary, ASCII) and OBJ vertices are read; other formats are left to Coal."""
    tris = TETRAHEDRON[[[0, 1, 2], [0, 1, 3]]]
    (tmp_path / "b.stl").write_bytes(binary_stl(tris))
    ascii_text = "solid s\n" + "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri)
        + "endloop\nendfacet\n"
        for tri in tris
    )
    (tmp_path / "a.stl").write_text(ascii_text + "endsolid s\n")
    (tmp_path / "m.obj").write_text("# part\nv 0 0 0\nv 1 0 0\nvn 0 0 1\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "x.dae").write_text("<COLLADA/>")
    np.testing.assert_array_equal(read_mesh_vertices(tmp_path / "b.stl"), tris.reshape(-1, 3))
    np.testing.assert_array_equal(read_mesh_vertices(tmp_path / "a.stl"), tris.reshape(-1, 3))
    np.testing.assert_array_equal(read_mesh_vertices(tmp_path / "m.obj"), TETRAHEDRON[:3])
    assert read_mesh_vertices(tmp_path / "x.dae") is None
    (tmp_path / "bad.stl").write_bytes(b"\x00" * 90)
    with pytest.raises(ModelError, match=r"bad\.stl is damaged"):
        read_mesh_vertices(tmp_path / "bad.stl")


@pytest.mark.parametrize(
    ("points", "says"),
    [
        (np.zeros((5, 3)), "single point"),
        (np.array([[0.0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]]), "one line"),
        (np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]), "one plane"),
        (np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1e-6]]), "one plane"),
        (np.array([[0.0, 0, 0], [np.nan, 0, 0], [0, 1, 0], [0, 0, 1]]), "not finite"),
        (np.zeros((0, 3)), "no vertices"),
    ],
)
def test_hull_points_without_volume_are_refused(points, says):
    """Points, lines, planes (also 1e-6 thin), NaN and empty meshes: refused by name."""
    with pytest.raises(ModelError, match=f"^the part.*{says}"):
        check_hull_points(points, "the part")


def test_hull_points_with_volume_pass():
    """A tetrahedron, at any scale and orientation, has a hull."""
    rotation, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    for scale in (1e-3, 1.0, 1e3):
        check_hull_points(TETRAHEDRON @ rotation.T * scale, "the part")
