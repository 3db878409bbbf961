"""Tests of :class:`ovf_pin.obstacles.Box`: validation, safe zone, containment, segments, corners.

Every expected value is computed here, by hand or by small reference routines written for
these tests (they share no code with the library): a point is inside a box when its
coordinates in the box frame are within the half sizes; a segment meets a rectangle when no
separating axis exists among the rectangle's two axes and the segment's normal; the distance
between a disjoint segment and rectangle is the minimum over the segment endpoints to the
rectangle and the rectangle corners to the segment.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovf_pin.errors import GeometryError
from ovf_pin.obstacles import Box

SQRT3 = math.sqrt(3.0)


# ---------------------------------------------------------------------------- reference code
def rot2(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about z, written out."""
    return np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])


def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` about x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` about y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by ``a`` about z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def local(p, center, rot) -> np.ndarray:
    """Coordinates of world point ``p`` in the frame (center, rot)."""
    return np.asarray(rot).T @ (np.asarray(p, float) - np.asarray(center, float))


def point_box_distance(p, center, half, rot) -> float:
    """Unsigned Euclidean distance from a point to a closed oriented box (0 inside)."""
    x = local(p, center, rot)
    return float(np.linalg.norm(np.maximum(np.abs(x) - half, 0.0)))


def point_segment_distance(p, a, b) -> float:
    """Distance from point ``p`` to the closed segment a-b."""
    p, a, b = (np.asarray(v, float) for v in (p, a, b))
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(max(float((p - a) @ d) / dd, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def local_corners(half) -> list[np.ndarray]:
    """The four corners of the rectangle [-h0, h0] x [-h1, h1]."""
    return [np.array([sx * half[0], sy * half[1]]) for sx in (-1, 1) for sy in (-1, 1)]


def segment_meets_rectangle_local(a, b, half) -> bool:
    """Separating-axis test of the closed segment a-b against the rectangle (box frame)."""
    for k in range(2):
        if max(a[k], b[k]) < -half[k] or min(a[k], b[k]) > half[k]:
            return False
    n = np.array([a[1] - b[1], b[0] - a[0]])  # normal of the segment's line
    proj = [float(n @ c) for c in local_corners(half)]
    s = float(n @ a)
    return min(proj) <= s <= max(proj)


def segment_rectangle_distance(p0, p1, center, half, rot) -> float:
    """Exact unsigned distance between the segment p0-p1 and a closed rectangle (0 if they meet)."""
    a = local(p0, center, rot)
    b = local(p1, center, rot)
    if segment_meets_rectangle_local(a, b, half):
        return 0.0
    zero = np.zeros(2)
    ends = [point_box_distance(e, zero, half, np.eye(2)) for e in (a, b)]
    corners = [point_segment_distance(c, a, b) for c in local_corners(half)]
    return min(ends + corners)


def segment_box_distance_3d(p0, p1, center, half, rot) -> float:
    """Distance between a segment and a 3D box: golden-section search of a convex function.

    t -> dist(p(t), box) is convex (distance to a convex set along a line), so the search
    converges to the true minimum.
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)

    def f(t: float) -> float:
        return point_box_distance(p0 + t * (p1 - p0), center, half, rot)

    lo, hi = 0.0, 1.0
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(120):
        m1 = hi - g * (hi - lo)
        m2 = lo + g * (hi - lo)
        if f(m1) <= f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.0), f(1.0), f(0.5 * (lo + hi)))


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("width", "height", "bad"),
    [(0.0, 1.0, "0.0"), (1.0, -0.5, "-0.5"), (-2.0, -1.0, "-2.0")],
)
def test_planar_rejects_non_positive_size(width, height, bad):
    """A rectangle with a zero or negative side raises GeometryError naming the sizes."""
    with pytest.raises(GeometryError, match="positive") as info:
        Box.planar([0.0, 0.0], width, height, name="rock")
    assert bad in str(info.value)
    assert "rock" in str(info.value)


def test_spatial_rejects_non_positive_size():
    """A 3D box with a zero side raises GeometryError saying sides must be positive."""
    with pytest.raises(GeometryError, match="positive"):
        Box.spatial([0.0, 0.0, 0.0], [1.0, 0.0, 1.0])


@pytest.mark.parametrize(
    "make",
    [
        lambda: Box.planar([math.nan, 0.0], 1.0, 1.0),
        lambda: Box.planar([0.0, math.inf], 1.0, 1.0),
        lambda: Box.spatial([0.0, math.nan, 0.0], [1.0, 1.0, 1.0]),
        lambda: Box(np.array([math.nan, 0.0]), np.array([1.0, 1.0]), np.eye(2)),
        lambda: Box.planar([0.0, 0.0], math.inf, 1.0),
        lambda: Box.planar([0.0, 0.0], math.nan, 1.0),
    ],
    ids=["nan-center", "inf-center", "nan-center-3d", "nan-center-raw", "inf-size", "nan-size"],
)
def test_rejects_non_finite_center_or_size(make):
    """A NaN/inf centre or size raises GeometryError with a message saying 'finite'."""
    with pytest.raises(GeometryError, match="finite"):
        make()


@pytest.mark.parametrize(
    ("make", "shown"),
    [
        (lambda: Box.planar([0.0, 0.0, 0.0], 1.0, 1.0), "(3,)"),
        (lambda: Box.planar([[0.0, 0.0]], 1.0, 1.0), "(1, 2)"),
        (lambda: Box.spatial([0.0, 0.0], [1.0, 1.0, 1.0]), "(2,)"),
        (lambda: Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0]), "(2,)"),
        (lambda: Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], rotation=np.eye(2)), "(2, 2)"),
        (lambda: Box(np.zeros(2), np.ones(3), np.eye(2)), "(3,)"),
        (lambda: Box(np.zeros(2), np.ones(2), np.eye(3)), "(3, 3)"),
        (lambda: Box(np.zeros(4), np.ones(4), np.eye(4)), "(4,)"),
        (lambda: Box(np.zeros((2, 1)), np.ones(2), np.eye(2)), "(2, 1)"),
    ],
    ids=[
        "planar-3-center",
        "planar-2d-center",
        "spatial-2-center",
        "spatial-2-size",
        "spatial-2x2-rot",
        "raw-size",
        "raw-rot",
        "raw-4d",
        "raw-column-center",
    ],
)
def test_rejects_wrong_shapes(make, shown):
    """Mismatched or unsupported shapes raise GeometryError whose message shows the bad shape."""
    with pytest.raises(GeometryError) as info:
        make()
    assert shown in str(info.value), str(info.value)


@pytest.mark.parametrize(
    "rotation",
    [
        np.array([[1.0, 0.1], [0.0, 1.0]]),
        2.0 * np.eye(2),
        np.array([[1.0, 0.0], [0.0, 1.0 + 1e-6]]),
        np.array([[math.nan, 0.0], [0.0, 1.0]]),
    ],
    ids=["shear", "scaled", "slightly-scaled", "nan"],
)
def test_rejects_non_orthonormal_rotation(rotation):
    """A 2D rotation that is not orthonormal raises GeometryError saying 'orthonormal'.

    The library's check is meant to hold R^T R = I to 1e-9; a column norm of 1 + 1e-6
    (R^T R off by 2e-6) is far outside that.
    """
    with pytest.raises(GeometryError, match="orthonormal"):
        Box(np.zeros(2), np.ones(2), rotation, name="bad")


def test_rejects_non_orthonormal_rotation_3d():
    """Box.spatial with a scaled rotation raises GeometryError saying 'orthonormal'."""
    with pytest.raises(GeometryError, match="orthonormal"):
        Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], rotation=1.5 * np.eye(3))


def test_rejects_reflection():
    """An orthonormal matrix with det -1 (a mirror) is not a rotation: GeometryError 'proper'."""
    with pytest.raises(GeometryError, match="proper"):
        Box(np.zeros(2), np.ones(2), np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(GeometryError, match="proper"):
        Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], rotation=np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize("angle", [math.nan, math.inf, "left", None])
def test_planar_rejects_bad_angle(angle):
    """A non-numeric or non-finite angle raises GeometryError mentioning the angle."""
    with pytest.raises(GeometryError, match="angle"):
        Box.planar([0.0, 0.0], 1.0, 1.0, angle)


def test_box_is_immutable_and_copies_its_input():
    """Box arrays are read-only copies: changing the caller's arrays later changes nothing."""
    center = np.array([1.0, 2.0])
    size = np.array([3.0, 4.0])
    rot = np.eye(2)
    box = Box(center, size, rot)
    center[0] = 100.0
    size[0] = 100.0
    rot[0, 0] = -1.0
    assert box.center.tolist() == [1.0, 2.0]
    assert box.size.tolist() == [3.0, 4.0]
    assert box.rotation.tolist() == [[1.0, 0.0], [0.0, 1.0]]
    assert box.half_size.tolist() == [1.5, 2.0]
    with pytest.raises(ValueError):
        box.center[0] = 5.0


def test_equal_boxes_compare_equal():
    """Two boxes built from the same data compare equal (==) and differing ones do not.

    Box is a frozen dataclass with the default generated ``__eq__``; the comparison must
    return a bool, not raise.
    """
    a = Box.planar([1.0, 2.0], 0.5, 0.25, 0.3, name="a")
    b = Box.planar([1.0, 2.0], 0.5, 0.25, 0.3, name="a")
    c = Box.planar([1.0, 2.0], 0.5, 0.5, 0.3, name="a")
    assert a == b
    assert a != c


# ---------------------------------------------------------------------------- basic properties
def test_dim_and_half_size():
    """dim is 2 for a rectangle, 3 for a box; half_size is half of each side."""
    r = Box.planar([0.0, 0.0], 3.0, 1.0)
    b = Box.spatial([0.0, 0.0, 0.0], [2.0, 4.0, 6.0])
    assert r.dim == 2
    assert b.dim == 3
    assert r.half_size.tolist() == [1.5, 0.5]
    assert b.half_size.tolist() == [1.0, 2.0, 3.0]
    assert np.array_equal(b.rotation, np.eye(3))


@pytest.mark.parametrize(
    "angle", [0.0, 0.3, -0.3, 1.0, math.pi / 2, -math.pi / 2, 2.5, -2.5, math.pi - 1e-9, -3.1]
)
def test_angle_round_trip(angle):
    """Box.planar(angle=a).angle returns a for a in (-pi, pi]."""
    assert Box.planar([0.0, 0.0], 1.0, 2.0, angle).angle == pytest.approx(angle, abs=1e-12)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (4.0, 4.0 - 2 * math.pi),
        (-4.0, 2 * math.pi - 4.0),
        (2 * math.pi + 0.5, 0.5),
        (7 * math.pi / 2, -math.pi / 2),
    ],
)
def test_angle_is_wrapped(angle, wrapped):
    """An angle outside (-pi, pi] comes back as the same direction wrapped into that range."""
    got = Box.planar([0.0, 0.0], 1.0, 2.0, angle).angle
    assert -math.pi < got <= math.pi
    assert got == pytest.approx(wrapped, abs=1e-12)


def test_angle_of_pi_is_same_orientation():
    """Angle pi comes back as +-pi (the same orientation), and the rotation is R(pi)."""
    box = Box.planar([0.0, 0.0], 1.0, 2.0, math.pi)
    assert abs(box.angle) == pytest.approx(math.pi, abs=1e-12)
    assert np.allclose(box.rotation, [[-1.0, 0.0], [0.0, -1.0]], atol=1e-15)


def test_angle_of_spatial_box_raises():
    """Asking a 3D box for its planar angle raises GeometryError pointing to .rotation."""
    with pytest.raises(GeometryError, match="rotation"):
        _ = Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]).angle


def test_planar_rotation_matrix():
    """Box.planar's rotation is [[cos a, -sin a], [sin a, cos a]] (local x axis at angle a)."""
    box = Box.planar([0.0, 0.0], 1.0, 1.0, math.pi / 6)
    expected = np.array([[SQRT3 / 2, -0.5], [0.5, SQRT3 / 2]])
    assert np.allclose(box.rotation, expected, atol=1e-15)


# ---------------------------------------------------------------------------- corners
def test_corners_axis_aligned():
    """Corners of an axis-aligned rectangle, counter-clockwise from (-w/2, -h/2)."""
    box = Box.planar([1.0, 2.0], 4.0, 2.0)
    expected = [[-1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [-1.0, 3.0]]
    assert np.array_equal(box.corners(), np.array(expected))


def test_corners_rotated_by_hand():
    """Corners of a 2 x 1 rectangle at (1, 2) turned by 30 degrees, worked out by hand.

    Corner = c + R (sx w/2, sy h/2) with cos 30 = sqrt(3)/2, sin 30 = 1/2; the order is
    counter-clockwise starting from local (-w/2, -h/2).
    """
    box = Box.planar([1.0, 2.0], 2.0, 1.0, math.radians(30.0))
    c30, s30 = SQRT3 / 2, 0.5
    expected = np.array(
        [
            [1.0 - c30 + 0.5 * s30, 2.0 - s30 - 0.5 * c30],  # local (-1, -0.5)
            [1.0 + c30 + 0.5 * s30, 2.0 + s30 - 0.5 * c30],  # local (+1, -0.5)
            [1.0 + c30 - 0.5 * s30, 2.0 + s30 + 0.5 * c30],  # local (+1, +0.5)
            [1.0 - c30 - 0.5 * s30, 2.0 - s30 + 0.5 * c30],  # local (-1, +0.5)
        ]
    )
    got = box.corners()
    assert got.shape == (4, 2)
    assert np.allclose(got, expected, atol=1e-14)
    # Counter-clockwise: positive shoelace area equal to w * h.
    x, y = got[:, 0], got[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert area == pytest.approx(2.0, rel=1e-12)


def test_corners_square_at_45_degrees():
    """A unit-diagonal square turned by 45 degrees has its corners on the axes."""
    side = math.sqrt(2.0)  # half diagonal 1
    box = Box.planar([0.0, 0.0], side, side, math.pi / 4)
    expected = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    assert np.allclose(box.corners(), expected, atol=1e-15)


def test_corners_3d():
    """The 8 corners of a rotated 3D box are c + R (+-hx, +-hy, +-hz), each exactly once."""
    rot = rot_z(0.4) @ rot_x(-0.7)
    half = np.array([0.5, 1.0, 1.5])
    center = np.array([1.0, -2.0, 3.0])
    box = Box.spatial(center, 2 * half, rot)
    got = box.corners()
    assert got.shape == (8, 3)
    expected = [
        center + rot @ (np.array([sx, sy, sz]) * half)
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    for e in expected:
        matches = np.sum(np.all(np.abs(got - e) < 1e-12, axis=1))
        assert matches == 1


# ---------------------------------------------------------------------------- safe zone
@pytest.mark.parametrize("z", [0.0, 0.05, 0.3, 2.0])
def test_enlarged_adds_z_to_each_side(z):
    """enlarged(z) keeps centre, rotation and name and adds z to every side length."""
    box = Box.planar([0.5, -1.0], 0.8, 0.3, 0.7, name="debris")
    big = box.enlarged(z)
    assert np.allclose(big.size, [0.8 + z, 0.3 + z], atol=1e-15)
    assert np.allclose(big.half_size, [0.4 + z / 2, 0.15 + z / 2], atol=1e-15)
    assert np.array_equal(big.center, box.center)
    assert np.array_equal(big.rotation, box.rotation)
    assert big.name == "debris"
    assert box.size.tolist() == [0.8, 0.3]  # original untouched


@pytest.mark.parametrize("z", [0.05, 0.3])
def test_enlarged_corners_move_out_by_half_z_along_each_face_normal(z):
    """Each corner moves by z/2 along both face normals that meet at it (u, v: box axes)."""
    angle = 0.7
    box = Box.planar([0.5, -1.0], 0.8, 0.3, angle)
    u = np.array([math.cos(angle), math.sin(angle)])  # local x axis
    v = np.array([-math.sin(angle), math.cos(angle)])  # local y axis
    signs = [(-1, -1), (1, -1), (1, 1), (-1, 1)]  # the library's counter-clockwise order
    old, new = box.corners(), box.enlarged(z).corners()
    for k, (sx, sy) in enumerate(signs):
        assert np.allclose(new[k] - old[k], 0.5 * z * (sx * u + sy * v), atol=1e-14)
    # Face offsets: each face of the enlarged box lies z/2 beyond the real face.
    for axis, half in ((u, 0.4), (v, 0.15)):
        reach = (new - box.center) @ axis
        assert reach.max() == pytest.approx(half + z / 2, abs=1e-14)
        assert reach.min() == pytest.approx(-(half + z / 2), abs=1e-14)


def test_enlarged_3d():
    """A 3D box's enlarged copy adds z to all three sides and keeps its rotation."""
    rot = rot_y(0.3)
    box = Box.spatial([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], rot)
    big = box.enlarged(0.2)
    assert np.allclose(big.size, [1.2, 2.2, 3.2], atol=1e-15)
    assert np.array_equal(big.rotation, box.rotation)


@pytest.mark.parametrize("z", [-0.01, math.nan, math.inf, "wide"])
def test_enlarged_rejects_bad_safe_zone(z):
    """A negative, non-finite or non-numeric safe zone raises GeometryError ('safe zone')."""
    with pytest.raises(GeometryError, match="safe zone"):
        Box.planar([0.0, 0.0], 1.0, 1.0).enlarged(z)


# ---------------------------------------------------------------------------- contains
def test_contains_rotated_box_inside_outside():
    """Points at 0.99 / 1.01 of the half sizes along the box axes are inside / outside."""
    angle = 0.9
    center = np.array([2.0, -1.0])
    half = np.array([0.6, 0.2])
    box = Box.planar(center, 1.2, 0.4, angle)
    rot = rot2(angle)
    for sx, sy in [(1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (0, 1), (0, 0)]:
        loc = np.array([sx, sy]) * half
        assert box.contains(center + rot @ (0.99 * loc))
        if (sx, sy) != (0, 0):
            assert not box.contains(center + rot @ (1.01 * loc))
    # A point inside the world-aligned bounding box of the rotated box but outside the box
    # (bounding half extents 0.6|cos a| + 0.2|sin a| = 0.53 and 0.6|sin a| + 0.2|cos a| = 0.59).
    corner_aabb = np.array([center[0] + 0.5, center[1] - 0.5])
    assert point_box_distance(corner_aabb, center, half, rot) > 0.1
    assert not box.contains(corner_aabb)


@pytest.mark.parametrize("eps", [1e-9, 1e-7])
def test_contains_rotated_boundary_within_rounding(eps):
    """Points eps inside any face of a rotated box are contained; eps outside are not.

    The face points stay away from the corners (|t| <= 0.9), where two faces meet.
    """
    angle = -2.2
    center = np.array([0.3, 0.4])
    half = np.array([0.5, 0.25])
    box = Box.planar(center, 1.0, 0.5, angle)
    rot = rot2(angle)
    for t in np.linspace(-0.9, 0.9, 19):
        for loc, normal in (
            (np.array([half[0], t * half[1]]), np.array([1.0, 0.0])),
            (np.array([-half[0], t * half[1]]), np.array([-1.0, 0.0])),
            (np.array([t * half[0], half[1]]), np.array([0.0, 1.0])),
            (np.array([t * half[0], -half[1]]), np.array([0.0, -1.0])),
        ):
            assert box.contains(center + rot @ (loc - eps * normal))
            assert not box.contains(center + rot @ (loc + eps * normal))


def test_contains_exact_boundary_is_closed():
    """Boundary points, corners included, belong to the closed box.

    Uses an exactly representable quarter-turn rotation and dyadic numbers so that the
    boundary points are exact in floating point: width 4 runs along world y, height 2 along
    world x, so the box is [0, 2] x [0, 4].
    """
    box = Box(np.array([1.0, 2.0]), np.array([4.0, 2.0]), np.array([[0.0, -1.0], [1.0, 0.0]]))
    for p in (
        [0.0, 0.0],
        [2.0, 4.0],
        [0.0, 4.0],
        [2.0, 0.0],
        [0.0, 2.5],
        [1.25, 4.0],
        [2.0, 1.0],
        [0.5, 0.0],
    ):
        assert box.contains(np.array(p)), p
    for p in ([-0.0625, 2.0], [2.0625, 1.0], [1.0, 4.0625], [1.0, -0.0625], [3.0, 1.0]):
        assert not box.contains(np.array(p)), p
    # Axis-aligned, the classic closed-interval check.
    aligned = Box.planar([0.0, 0.0], 2.0, 1.0)
    assert aligned.contains(np.array([1.0, 0.5]))
    assert aligned.contains(np.array([-1.0, 0.0]))
    assert not aligned.contains(np.array([1.0, 0.5 + 2**-40]))


@given(
    cx=st.floats(-2, 2),
    cy=st.floats(-2, 2),
    w=st.floats(0.05, 2),
    h=st.floats(0.05, 2),
    angle=st.floats(-math.pi, math.pi),
    px=st.floats(-3, 3),
    py=st.floats(-3, 3),
)
@settings(max_examples=300, derandomize=True, deadline=None)
def test_contains_matches_local_coordinates(cx, cy, w, h, angle, px, py):
    """contains(p) agrees with |R^T (p - c)| <= half away from a 1e-9 band at the boundary."""
    box = Box.planar([cx, cy], w, h, angle)
    x = local([px, py], [cx, cy], rot2(angle))
    margin = float(np.max(np.abs(x) - [w / 2, h / 2]))
    if abs(margin) > 1e-9:
        assert box.contains(np.array([px, py])) == (margin < 0.0)


def test_contains_rejects_wrong_shape():
    """contains with a point of the wrong dimension raises GeometryError naming the shape."""
    with pytest.raises(GeometryError, match=r"\(2,\)"):
        Box.planar([0.0, 0.0], 1.0, 1.0).contains(np.zeros(3))
    with pytest.raises(GeometryError, match=r"\(3,\)"):
        Box.spatial([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]).contains(np.zeros(2))


def test_contains_nan_point_is_never_inside():
    """A NaN point is not reported inside a box (it either raises GeometryError or is False)."""
    box = Box.planar([0.0, 0.0], 1.0, 1.0)
    try:
        result = box.contains(np.array([math.nan, 0.0]))
    except GeometryError:
        return
    assert result is False


def test_contains_3d_rotated():
    """3D containment: points at 0.99 / 1.01 of the half sizes along rotated axes, corners."""
    rot = rot_z(0.5) @ rot_y(-0.4) @ rot_x(1.1)
    center = np.array([0.5, -0.5, 2.0])
    half = np.array([0.3, 0.6, 0.9])
    box = Box.spatial(center, 2 * half, rot)
    for sign in [(1, 1, 1), (-1, 1, -1), (1, 0, 0), (0, -1, 0), (0, 0, 1), (1, -1, 0)]:
        loc = np.array(sign) * half
        assert box.contains(center + rot @ (0.99 * loc))
        assert not box.contains(center + rot @ (1.01 * loc))
    assert box.contains(center)
    # Just beyond the +x face (half size 0.3).
    p = center + rot @ np.array([0.35, 0.0, 0.0])
    assert not box.contains(p)


# ---------------------------------------------------------------------------- segments
def test_reference_segment_distance_examples():
    """Sanity of the reference routine on cases worked out by hand (unit square at 0)."""
    half = np.array([0.5, 0.5])
    c, rot = np.zeros(2), np.eye(2)
    assert segment_rectangle_distance([2.0, -3.0], [2.0, 3.0], c, half, rot) == 1.5
    assert segment_rectangle_distance([-3.0, 0.0], [3.0, 0.0], c, half, rot) == 0.0
    # Diagonal line x + y = 2 passes the corner (0.5, 0.5) at distance 1 / sqrt(2).
    d = segment_rectangle_distance([2.0, 0.0], [0.0, 2.0], c, half, rot)
    assert d == pytest.approx(1.0 / math.sqrt(2.0), abs=1e-15)
    # Line x + y = 1 passes through the corner: touching.
    assert segment_rectangle_distance([1.0, 0.0], [0.0, 1.0], c, half, rot) == 0.0


def test_intersects_segment_cases_by_hand():
    """Crossing, missing, touching, degenerate and contained segments on a rotated rectangle.

    The rectangle is the unit square turned by 45 degrees (corners on the axes at distance
    sqrt(2)/2 from the centre at (1, 1)).
    """
    box = Box.planar([1.0, 1.0], 1.0, 1.0, math.pi / 4)
    r = math.sqrt(2.0) / 2.0
    hit = box.intersects_segment
    assert hit(np.array([-1.0, 1.0]), np.array([3.0, 1.0]))  # through the centre
    assert hit(np.array([1.0, 1.0]), np.array([1.1, 1.0]))  # entirely inside
    assert hit(np.array([1.0, 1.0]), np.array([1.0, 1.0]))  # inside point
    assert not hit(np.array([5.0, 5.0]), np.array([5.0, 5.0]))  # outside point
    # Horizontal line just above / below the top corner (1, 1 + r).
    assert not hit(np.array([0.0, 1.0 + r + 1e-6]), np.array([2.0, 1.0 + r + 1e-6]))
    assert hit(np.array([0.0, 1.0 + r - 1e-6]), np.array([2.0, 1.0 + r - 1e-6]))
    # Segment stopping short of the left corner (1 - r, 1) and one reaching past it.
    assert not hit(np.array([-1.0, 1.0]), np.array([1.0 - r - 1e-6, 1.0]))
    assert hit(np.array([-1.0, 1.0]), np.array([1.0 - r + 1e-6, 1.0]))
    # Inside the bounding square [1 - r, 1 + r]^2 but cutting only its empty corner region.
    assert not hit(np.array([1.0 + 0.6, 1.0 + r]), np.array([1.0 + r, 1.0 + 0.6]))


def test_intersects_segment_axis_aligned_touching_and_parallel():
    """Closed-set semantics: a segment lying on a face or ending on it meets the box."""
    box = Box.planar([0.0, 0.0], 2.0, 1.0)
    hit = box.intersects_segment
    assert hit(np.array([-3.0, 0.5]), np.array([3.0, 0.5]))  # along the top face
    assert hit(np.array([1.0, 3.0]), np.array([1.0, 0.5]))  # ends on the corner
    assert hit(np.array([2.0, 0.0]), np.array([1.0, 0.0]))  # ends on the right face
    assert not hit(np.array([-3.0, 0.5 + 2**-30]), np.array([3.0, 0.5 + 2**-30]))
    assert not hit(np.array([1.0 + 2**-30, -3.0]), np.array([1.0 + 2**-30, 3.0]))
    assert not hit(np.array([1.5, 0.0]), np.array([3.0, 0.0]))  # on the axis, beyond
    # Segment direction reversed gives the same answer.
    assert hit(np.array([3.0, 0.5]), np.array([-3.0, 0.5]))


@given(
    cx=st.floats(-1, 1),
    cy=st.floats(-1, 1),
    w=st.floats(0.05, 2),
    h=st.floats(0.05, 2),
    angle=st.floats(-math.pi, math.pi),
    x0=st.floats(-2.5, 2.5),
    y0=st.floats(-2.5, 2.5),
    x1=st.floats(-2.5, 2.5),
    y1=st.floats(-2.5, 2.5),
)
@settings(max_examples=400, derandomize=True, deadline=None)
def test_intersects_segment_vs_dense_sampling(cx, cy, w, h, angle, x0, y0, x1, y1):
    """intersects_segment vs 4001 samples of the segment and the exact reference distance.

    If any sampled point is inside the rectangle the answer must be True; if the answer is
    True the exact segment-rectangle distance must be 0 (within 1e-9); if that distance
    exceeds 1e-9 the answer must be False.
    """
    center = np.array([cx, cy])
    half = np.array([w / 2, h / 2])
    rot = rot2(angle)
    box = Box.planar(center, w, h, angle)
    p0, p1 = np.array([x0, y0]), np.array([x1, y1])
    reported = box.intersects_segment(p0, p1)
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    pts = p0 + t * (p1 - p0)
    loc = (pts - center) @ rot  # row-wise R^T (p - c)
    sampled_inside = bool(np.any(np.all(np.abs(loc) < half, axis=1)))
    exact = segment_rectangle_distance(p0, p1, center, half, rot)
    if sampled_inside:
        assert reported
    if reported:
        assert exact <= 1e-9
    if exact > 1e-9:
        assert not reported


def test_intersects_segment_nan_endpoint_is_not_a_hit():
    """A segment with a NaN endpoint is not reported as meeting the box.

    The query is ill-defined; an acceptable answer is GeometryError (the library's error for
    "a geometric query is ill-defined ... NaN") or False, never True.
    """
    box = Box.planar([0.0, 0.0], 1.0, 1.0)
    try:
        result = box.intersects_segment(np.array([math.nan, 0.0]), np.array([5.0, 5.0]))
    except GeometryError:
        return
    assert result is False


def test_intersects_segment_rejects_wrong_shape():
    """A segment endpoint of the wrong dimension raises GeometryError, as contains() does.

    A 1-element point must not be silently broadcast to both coordinates.
    """
    box = Box.planar([0.0, 0.0], 1.0, 1.0)
    with pytest.raises(GeometryError):
        box.intersects_segment(np.array([5.0]), np.array([5.0]))
    with pytest.raises(GeometryError):
        box.intersects_segment(np.zeros(3), np.ones(3))


def test_intersects_segment_3d_cases():
    """3D boxes: crossing, touching a face, missing beside an edge, parallel outside."""
    rot = rot_z(math.pi / 6) @ rot_x(math.pi / 5)
    center = np.array([1.0, 2.0, -1.0])
    half = np.array([0.5, 0.25, 1.0])
    box = Box.spatial(center, 2 * half, rot)

    def w(x, y, z):
        return center + rot @ np.array([x, y, z])

    hit = box.intersects_segment
    assert hit(w(-2.0, 0.0, 0.0), w(2.0, 0.0, 0.0))
    assert hit(w(0.1, 0.1, 0.1), w(-0.1, 0.0, 0.2))  # inside
    assert hit(w(0.5 - 1e-9, -1.0, 0.3), w(0.5 - 1e-9, 1.0, 0.3))  # grazing the +x face
    assert not hit(w(0.5 + 1e-6, -1.0, 0.3), w(0.5 + 1e-6, 1.0, 0.3))  # just outside it
    # Passing beside the (+x, +y) edge: the line x + y = 0.75 + 0.1 stays outside.
    assert not hit(w(0.85, 0.0, 0.0), w(0.0, 0.85, 0.0))
    assert hit(w(0.6, 0.0, 0.0), w(0.0, 0.6, 0.0))
    # Parallel to z, outside in y.
    assert not hit(w(0.0, 0.3, -5.0), w(0.0, 0.3, 5.0))


@given(
    ends=st.lists(st.floats(-2.5, 2.5), min_size=6, max_size=6),
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-math.pi / 2, math.pi / 2),
    sizes=st.lists(st.floats(0.1, 2.0), min_size=3, max_size=3),
)
@settings(max_examples=150, derandomize=True, deadline=None)
def test_intersects_segment_3d_vs_exact_distance(ends, yaw, pitch, sizes):
    """3D: the answer is True when the exact segment-box distance is 0, False when > 1e-7."""
    rot = rot_z(yaw) @ rot_y(pitch)
    center = np.array([0.2, -0.1, 0.3])
    half = np.array(sizes) / 2
    box = Box.spatial(center, sizes, rot)
    p0, p1 = np.array(ends[:3]), np.array(ends[3:])
    dist = segment_box_distance_3d(p0, p1, center, half, rot)
    reported = box.intersects_segment(p0, p1)
    if dist > 1e-7:
        assert not reported
    if dist == 0.0:
        assert reported
