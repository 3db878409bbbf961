"""The satellite body: its world box (FreeFloatingRobot.satellite_box) and box overlap tests.

``boxes_overlap`` (separating axes) is checked against Coal's box-box distance, an
independent GJK/EPA computation; ``satellite_box`` against the corners written by hand from
the URDF's 0.433 m square and the base pose.
"""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from ovf_pin import FreeFloatingRobot
from ovf_pin._overlap import boxes_overlap
from ovf_pin.obstacles import Box

URDF = Path(__file__).resolve().parent.parent / "urdf"
PLANAR = FreeFloatingRobot(URDF / "planar_2dof.urdf")
SPATIAL = FreeFloatingRobot(URDF / "spatial_3dof.urdf", base="free_flyer", ee_frame="tool")


def coal_distance(a: Box, b: Box) -> float:
    """Distance between two boxes by Coal (planar ones extruded 1 m along z)."""

    def shape(box: Box) -> tuple[coal.Box, coal.Transform3s]:
        if box.dim == 2:
            rot = np.eye(3)
            rot[:2, :2] = box.rotation
            return coal.Box(*box.size, 1.0), coal.Transform3s(rot, np.r_[box.center, 0.0])
        return coal.Box(*box.size), coal.Transform3s(box.rotation, box.center)

    (ga, ta), (gb, tb) = shape(a), shape(b)
    result = coal.DistanceResult()
    return coal.distance(ga, ta, gb, tb, coal.DistanceRequest(), result)


coords = st.floats(-1.0, 1.0)
sizes = st.floats(0.05, 1.0)
angles = st.floats(-math.pi, math.pi)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(coords, coords, sizes, sizes, angles, coords, coords, sizes, sizes, angles)
def test_planar_overlap_agrees_with_coal(x1, y1, w1, h1, a1, x2, y2, w2, h2, a2):
    """Rectangles overlap exactly when Coal finds zero distance (away from touching)."""
    a = Box.planar([x1, y1], w1, h1, a1)
    b = Box.planar([x2, y2], w2, h2, a2)
    d = coal_distance(a, b)
    if abs(d) > 1e-6:
        assert boxes_overlap(a, b) == (d <= 0.0)


rotations = st.tuples(angles, angles, angles).map(lambda r: pin.rpy.rpyToMatrix(*r))


@settings(max_examples=300, derandomize=True, deadline=None)
@given(
    st.tuples(coords, coords, coords),
    st.tuples(sizes, sizes, sizes),
    rotations,
    st.tuples(coords, coords, coords),
    st.tuples(sizes, sizes, sizes),
    rotations,
)
def test_spatial_overlap_agrees_with_coal(c1, s1, r1, c2, s2, r2):
    """Boxes overlap exactly when Coal finds zero distance (edge-edge cases included)."""
    a, b = Box.spatial(c1, s1, r1), Box.spatial(c2, s2, r2)
    d = coal_distance(a, b)
    if abs(d) > 1e-6:
        assert boxes_overlap(a, b) == (d <= 0.0)


def test_planar_satellite_box_follows_the_base_pose():
    """The 0.433 m square of the URDF, centred at (x, y) and turned by the yaw."""
    x, y, yaw = 0.3, -0.2, 0.7
    box = PLANAR.satellite_box(PLANAR.configuration([x, y, yaw], [0.1, 0.2]))
    h = 0.433 / 2
    c, s = math.cos(yaw), math.sin(yaw)
    expected = [
        (x + c * u - s * v, y + s * u + c * v) for u, v in ((-h, -h), (h, -h), (h, h), (-h, h))
    ]
    np.testing.assert_allclose(box.corners(), expected, atol=1e-12)


def test_spatial_satellite_box_follows_the_base_pose():
    """The 0.8 x 0.6 x 0.5 m box of spatial_3dof.urdf at a turned base."""
    rot = pin.rpy.rpyToMatrix(0.3, -0.2, 1.1)
    quat = pin.Quaternion(rot).coeffs()
    q = SPATIAL.configuration(np.r_[0.1, 0.2, 0.3, quat], [0.0, 0.0, 0.0])
    box = SPATIAL.satellite_box(q)
    np.testing.assert_allclose(box.size, [0.8, 0.6, 0.5])
    np.testing.assert_allclose(box.center, [0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(box.rotation, rot, atol=1e-12)


def test_satellite_without_box_geometry(tmp_path):
    """A root link without a box (no visual): satellite_box is None, nothing is refused."""
    text = (URDF / "planar_2dof.urdf").read_text(encoding="utf-8")
    start = text.index("    <visual>")
    path = tmp_path / "bare.urdf"
    path.write_text(text[:start] + text[text.index("</visual>") + len("</visual>") :])
    robot = FreeFloatingRobot(path)
    assert robot.satellite_shape() is None
    assert robot.satellite_box(robot.configuration([0, 0, 0], [0, 0])) is None
