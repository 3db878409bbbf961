"""Tests of :class:`ovf_pin.geometry.CollisionChecker` on the planar 2-DoF robot.

Coal's answers are checked against reference code written here, independent of Coal and of
the library: the links' joint positions by hand-written forward kinematics, and an exact 2D
segment-rectangle signed distance. For a segment apart from the rectangle that distance is
the minimum over the segment endpoints to the rectangle (point-box distance) and the
rectangle corners to the segment (point-segment distance), with the matching closest points.
For a segment that meets the rectangle it is minus the penetration depth, the shortest
in-plane translation that separates them (Coal's convention). The depth is worked out by hand
for the fixed penetration cases and, for random ones, taken as the distance from the origin
to the boundary of the Minkowski difference rectangle - segment (the convex hull of the
corner-minus-endpoint points), which is that shortest translation by definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovf_pin.errors import ConfigurationError, GeometryError
from ovf_pin.geometry import CollisionChecker
from ovf_pin.model import FreeFloatingRobot
from ovf_pin.obstacles import Box

URDF = Path(__file__).resolve().parents[1] / "urdf" / "planar_2dof.urdf"

#: Link geometry of planar_2dof.urdf: joint 1 at (0.4, 0) in the satellite frame, two 0.6 m
#: links, joint limits +-150 deg and +-170 deg.
MOUNT, L1, L2 = 0.4, 0.6, 0.6
LIMITS = (math.radians(150.0), math.radians(170.0))

#: Distance agreement with the reference [m]. Measured: <= 4e-15 on random separated and
#: shallow-penetration cases, ~3e-11 on some axis-aligned parallel contacts.
TOL_D = 1e-8
#: Closest-point agreement [m] (measured <= 4e-15 away from ambiguous cases).
TOL_P = 1e-7


@pytest.fixture(scope="module")
def robot() -> FreeFloatingRobot:
    return FreeFloatingRobot(URDF)


# ---------------------------------------------------------------------------- reference code
def rot2(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def hand_points(pose, joints) -> np.ndarray:
    """Joint positions P1, P2 and end effector P3 (3, 2) of the planar robot, by hand."""
    x, y, yaw = pose
    t1, t2 = joints
    p1 = np.array([x, y]) + MOUNT * np.array([math.cos(yaw), math.sin(yaw)])
    p2 = p1 + L1 * np.array([math.cos(yaw + t1), math.sin(yaw + t1)])
    p3 = p2 + L2 * np.array([math.cos(yaw + t1 + t2), math.sin(yaw + t1 + t2)])
    return np.array([p1, p2, p3])


def point_segment(p, a, b) -> tuple[float, np.ndarray]:
    """Distance from ``p`` to segment a-b and the closest point on the segment."""
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(max(float((p - a) @ d) / dd, 0.0), 1.0)
    c = a + t * d
    return float(np.linalg.norm(p - c)), c


def point_rectangle_signed(p, center, half, rot) -> float:
    """Exact signed distance from a point to a rectangle (negative inside: minus the depth)."""
    x = rot.T @ (np.asarray(p, float) - center)
    q = np.abs(x) - half
    outside = np.linalg.norm(np.maximum(q, 0.0))
    return float(outside) if outside > 0.0 else float(np.max(q))


def corners_local(half) -> list[np.ndarray]:
    """Corners of the rectangle [-h0, h0] x [-h1, h1]."""
    return [np.array([sx * half[0], sy * half[1]]) for sx in (-1, 1) for sy in (-1, 1)]


def meets(a, b, half) -> bool:
    """Separating-axis test: does the closed segment a-b meet the rectangle (box frame)?"""
    for k in range(2):
        if max(a[k], b[k]) < -half[k] or min(a[k], b[k]) > half[k]:
            return False
    n = np.array([a[1] - b[1], b[0] - a[0]])
    proj = [float(n @ c) for c in corners_local(half)]
    return min(proj) <= float(n @ a) <= max(proj)


def _turn(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points) -> list[np.ndarray]:
    """Andrew's monotone chain, counter-clockwise, collinear points dropped."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and _turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return [np.array(p) for p in lower[:-1] + upper[:-1]]


def penetration_depth(a, b, half) -> float:
    """Shortest in-plane translation separating segment a-b from the rectangle (box frame)."""
    hull = convex_hull([c - e for c in corners_local(half) for e in (a, b)])
    origin = np.zeros(2)
    return min(
        point_segment(origin, hull[i], hull[(i + 1) % len(hull)])[0] for i in range(len(hull))
    )


@dataclass
class Closest:
    """Reference result between one segment and one rectangle.

    Attributes:
        distance: Signed distance [m].
        seg_point: Closest point on the segment (world), None when they meet.
        box_point: Closest point on the rectangle (world), None when they meet.
        ambiguous: True when another, different pair of points is (almost) as close.
    """

    distance: float
    seg_point: np.ndarray | None
    box_point: np.ndarray | None
    ambiguous: bool


def segment_rectangle(p0, p1, center, half, rot, *, tie: float = 1e-6) -> Closest:
    """Exact signed distance and closest points between segment p0-p1 and a rectangle."""
    center = np.asarray(center, float)
    half = np.asarray(half, float)
    a = rot.T @ (np.asarray(p0, float) - center)
    b = rot.T @ (np.asarray(p1, float) - center)
    if meets(a, b, half):
        return Closest(-penetration_depth(a, b, half), None, None, False)
    cands = []  # (distance, point on segment, point on rectangle), box frame
    for e in (a, b):
        cl = np.clip(e, -half, half)
        cands.append((float(np.linalg.norm(e - cl)), e, cl))
    for c in corners_local(half):
        d, s = point_segment(c, a, b)
        cands.append((d, s, c))
    cands.sort(key=lambda c: c[0])
    d0, s0, b0 = cands[0]
    ambiguous = any(
        d - d0 < tie and (np.linalg.norm(s - s0) > tie or np.linalg.norm(bb - b0) > tie)
        for d, s, bb in cands[1:]
    )
    return Closest(d0, rot @ s0 + center, rot @ b0 + center, ambiguous)


def reference_distances(robot, q, boxes) -> np.ndarray:
    """(n_links, m) reference signed distances for real boxes ``boxes`` (already enlarged)."""
    segs = robot.link_segments(q)
    return np.array(
        [
            [
                segment_rectangle(s[0], s[1], b.center, b.half_size, b.rotation).distance
                for b in boxes
            ]
            for s in segs
        ]
    )


def random_config(robot, rng) -> np.ndarray:
    pose = [*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi)]
    joints = rng.uniform(robot.lower_limits, robot.upper_limits)
    return robot.configuration(pose, joints)


def random_box(rng, spread: float = 2.0, max_side: float = 1.0) -> Box:
    return Box.planar(
        rng.uniform(-spread, spread, 2),
        rng.uniform(0.05, max_side),
        rng.uniform(0.05, max_side),
        rng.uniform(-math.pi, math.pi),
    )


def test_reference_on_hand_examples():
    """Sanity of the reference distance on cases worked out by hand (unit square at 0)."""
    half = np.array([0.5, 0.5])
    c = np.zeros(2)
    r = segment_rectangle([2.0, -3.0], [2.0, 3.0], c, half, np.eye(2))
    assert r.distance == 1.5
    assert r.ambiguous  # parallel to the right face
    r = segment_rectangle([2.0, 0.0], [0.0, 2.0], c, half, np.eye(2))
    assert r.distance == pytest.approx(math.sqrt(0.5), abs=1e-15)
    assert np.allclose(r.seg_point, [1.0, 1.0]) and np.allclose(r.box_point, [0.5, 0.5])
    # Horizontal segment through the square at y = 0.25: escape down/up 0.75/0.25 or
    # sideways 0.5 + 2 = 2.5 -> depth 0.25.
    r = segment_rectangle([-2.0, 0.25], [2.0, 0.25], c, half, np.eye(2))
    assert r.distance == pytest.approx(-0.25, abs=1e-15)
    # Segment poking 0.1 into the left face: escape left by 0.1.
    r = segment_rectangle([-3.0, 0.0], [-0.4, 0.0], c, half, np.eye(2))
    assert r.distance == pytest.approx(-0.1, abs=1e-15)


# ---------------------------------------------------------------------------- kinematics input
def test_link_segments_match_hand_kinematics(robot):
    """robot.link_segments(q) equals the hand-written forward kinematics (1e-12)."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        pose = [*rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi)]
        joints = rng.uniform(-np.array(LIMITS), np.array(LIMITS))
        segs = robot.link_segments(robot.configuration(pose, joints))
        pts = hand_points(pose, joints)
        assert segs.shape == (2, 2, 2)
        assert np.allclose(segs[0], [pts[0], pts[1]], atol=1e-12)
        assert np.allclose(segs[1], [pts[1], pts[2]], atol=1e-12)


# ---------------------------------------------------------------------------- fixed examples
def test_distance_to_rotated_square_by_hand(robot):
    """A 45-degree square whose lowest corner is 0.3 above link 0's midpoint: d = 0.3.

    Arm straight along the world x axis (links on y = 0 from x = 0.4 to 1.6); the square has
    side 0.2 sqrt(2) (half diagonal 0.2) and centre (0.7, 0.5), corners (0.7, 0.3),
    (0.9, 0.5), (0.7, 0.7), (0.5, 0.5). P_r = (0.7, 0) at s = 0.5 of link 0, P_D = (0.7, 0.3).
    Link 1 starts at (1.0, 0); the lower-right edge runs along (1, 1) from (0.7, 0.3) and
    (1.0, 0) - (0.7, 0.3) = (0.3, -0.3) is perpendicular to it, so the corner (0.7, 0.3) is
    the closest point: d = 0.3 sqrt(2).
    """
    box = Box.planar([0.7, 0.5], 0.2 * math.sqrt(2), 0.2 * math.sqrt(2), math.pi / 4)
    checker = CollisionChecker(robot, [box])
    q = robot.configuration([0.0, 0.0, 0.0], [0.0, 0.0])
    d = checker.distances(q)
    assert d.shape == (2, 1)
    assert d[0, 0] == pytest.approx(0.3, abs=TOL_D)
    assert d[1, 0] == pytest.approx(0.3 * math.sqrt(2.0), abs=TOL_D)
    (px,) = checker.proximities(q)
    assert px.obstacle == 0
    assert px.distance == pytest.approx(0.3, abs=TOL_D)
    assert px.where.link == 0
    assert px.where.s == pytest.approx(0.5, abs=1e-9)
    assert np.allclose(px.arm_point, [0.7, 0.0], atol=TOL_P)
    assert np.allclose(px.obstacle_point, [0.7, 0.3], atol=TOL_P)
    assert not checker.in_collision(q)
    assert checker.colliding_pairs(q) == []
    assert checker.min_clearance(q) == pytest.approx(0.3, abs=TOL_D)


def _straight(robot):
    """The arm straight along world x: link 0 on [0.4, 1.0] x {0}, link 1 on [1.0, 1.6] x {0}."""
    return robot.configuration([0.0, 0.0, 0.0], [0.0, 0.0])


@pytest.mark.parametrize(
    ("box", "link"),
    [
        (Box.planar([1.3, 0.25], 0.2, 0.5), 1),  # bottom face y = 0 along link 1
        (Box.planar([0.7, -0.25], 0.2, 0.5), 0),  # top face y = 0 along link 0
        (Box.planar([1.75, 0.0], 0.3, 0.5), 1),  # left face x = 1.6 at the end effector
        (Box.planar([1.75, 0.125], 0.3, 0.25), 1),  # corner (1.6, 0) at the end effector
        (Box.planar([0.25, 0.0], 0.3, 0.25), 0),  # right face x = 0.4 at joint 1
    ],
    ids=["face-along-link1", "face-along-link0", "face-at-ee", "corner-at-ee", "face-at-j1"],
)
def test_exact_touching_is_collision(robot, box, link):
    """Exactly touching gives |d| <= 1e-9 and counts as a collision (touching is collision).

    The arm is straight on y = 0 (joint 1 at x = 0.4, joint 2 at 1.0, end effector at 1.6);
    every face coordinate used here (e.g. 1.75 - 0.15, 0.25 + 0.15) is exactly the joint's
    coordinate in binary floating point, so each box really touches its link.
    """
    checker = CollisionChecker(robot, [box])
    q = _straight(robot)
    d = checker.distances(q)
    assert abs(d[link, 0]) <= 1e-9
    assert checker.in_collision(q)
    assert (link, 0) in checker.colliding_pairs(q)
    assert checker.proximities(q)[0].distance <= 1e-9


def test_near_touching_is_not_collision(robot):
    """A face 1e-6 short of the end effector: d = 1e-6 (to 1e-9) and no collision."""
    box = Box.planar([1.75 + 1e-6, 0.0], 0.3, 0.5)
    checker = CollisionChecker(robot, [box])
    q = _straight(robot)
    assert checker.distances(q)[1, 0] == pytest.approx(1e-6, abs=1e-9)
    assert not checker.in_collision(q)
    assert checker.colliding_pairs(q) == []


def test_touching_rotated_box_distance_zero(robot):
    """A 45-degree square standing on its corner on link 0 (corner at (0.7, 0)): |d| <= 1e-9."""
    h = 0.1
    box = Box.planar([0.7, -h * math.sqrt(2)], 2 * h, 2 * h, math.pi / 4)
    checker = CollisionChecker(robot, [box])
    q = _straight(robot)
    assert abs(checker.distances(q)[0, 0]) <= 1e-9
    px = checker.proximities(q)[0]
    assert np.allclose(px.arm_point, [0.7, 0.0], atol=1e-7)
    assert np.allclose(px.obstacle_point, [0.7, 0.0], atol=1e-7)


def test_penetration_by_hand(robot):
    """Hand-computed penetration depths, collision flags and the named (link, obstacle) pairs.

    Straight arm (link 0 on x in [0.4, 1.0], link 1 on [1.0, 1.6], y = 0).
    Obstacle 0: [1.2, 1.4] x [-0.15, 0.35] crosses link 1; escape down 0.15, up 0.35,
    sideways 0.4 -> d = -0.15; link 0 is 0.2 left of it.
    Obstacle 1: [1.5, 1.9] x [-0.3, 0.3] holds the last 0.1 of link 1; escape right 0.1
    (up/down 0.3) -> d = -0.1; link 0 is 0.5 away.
    Obstacle 2: [0.6, 0.8] x [0.25, 0.45], clear of the arm: 0.25 above link 0, and its
    corner (0.8, 0.25) is hypot(0.2, 0.25) from link 1's start (1.0, 0).
    """
    boxes = [
        Box.planar([1.3, 0.1], 0.2, 0.5, name="crossed"),
        Box.planar([1.7, 0.0], 0.4, 0.6, name="poked"),
        Box.planar([0.7, 0.35], 0.2, 0.2, name="clear"),
    ]
    checker = CollisionChecker(robot, boxes)
    q = _straight(robot)
    d = checker.distances(q)
    expected = np.array([[0.2, 0.5, 0.25], [-0.15, -0.1, math.hypot(0.2, 0.25)]])
    assert np.allclose(d, expected, atol=TOL_D)
    assert checker.in_collision(q)
    assert sorted(checker.colliding_pairs(q)) == [(1, 0), (1, 1)]
    assert checker.min_clearance(q) == pytest.approx(-0.15, abs=TOL_D)
    prox = checker.proximities(q)
    assert [p.obstacle for p in prox] == [0, 1, 2]
    assert [p.where.link for p in prox] == [1, 1, 0]
    assert prox[0].distance == pytest.approx(-0.15, abs=TOL_D)
    assert prox[1].distance == pytest.approx(-0.1, abs=TOL_D)


@pytest.mark.parametrize("phi", [0.4, -1.3, 2.9])
def test_penetration_rotated_scene(robot, phi):
    """Turning the whole scene (base yaw and box) by phi about the origin keeps d = -0.15.

    The box is obstacle 0 of test_penetration_by_hand, centre rotated and angle phi, so the
    box is rotated relative to the world axes; the depth is a rigid-motion invariant.
    """
    rot = rot2(phi)
    box = Box.planar(rot @ np.array([1.3, 0.1]), 0.2, 0.5, phi)
    checker = CollisionChecker(robot, [box])
    q = robot.configuration([0.0, 0.0, phi], [0.0, 0.0])
    d = checker.distances(q)
    assert d[1, 0] == pytest.approx(-0.15, abs=TOL_D)
    assert d[0, 0] == pytest.approx(0.2, abs=TOL_D)
    assert checker.colliding_pairs(q) == [(1, 0)]


def test_deep_penetration_depth(robot):
    """A link deep inside a large rectangle: d is minus the in-plane depth, here -0.8.

    Box [0.2, 1.2] x [-0.8, 0.8] around link 0 ([0.4, 1.0] x {0}): escape up/down 0.8,
    left (1.0 - 0.2) = 0.8, right (1.2 - 0.4) = 0.8 -> depth 0.8. Link 1 ([1.0, 1.6]) escapes
    right by 1.2 - 1.0 = 0.2 -> d = -0.2. The closest obstacle point P_D of a penetrating link
    lies on the rectangle's boundary, |d| away from P_r.
    """
    box = Box.planar([0.7, 0.0], 1.0, 1.6)
    checker = CollisionChecker(robot, [box])
    q = _straight(robot)
    d = checker.distances(q)
    assert d[1, 0] == pytest.approx(-0.2, abs=TOL_D)
    assert d[0, 0] == pytest.approx(-0.8, abs=TOL_D)
    px = checker.proximities(q)[0]
    x = np.abs(px.obstacle_point - [0.7, 0.0]) - [0.5, 0.8]
    assert abs(float(np.max(x))) <= 1e-7
    assert np.linalg.norm(px.arm_point - px.obstacle_point) == pytest.approx(0.8, abs=1e-7)


# ---------------------------------------------------------------------------- random vs reference
def test_distances_match_reference_random(robot):
    """distances(q) matches the reference signed distance for random poses and rotated boxes.

    Three random boxes per checker check the (link, obstacle) layout. Separated pairs and
    shallow penetrations (depth < 0.45 m) are compared to TOL_D; deeper ones are covered by
    test_deep_penetration_depth.
    """
    rng = np.random.default_rng(2024)
    n_sep = n_pen = 0
    for _ in range(250):
        boxes = [random_box(rng) for _ in range(3)]
        checker = CollisionChecker(robot, boxes)
        q = random_config(robot, rng)
        got = checker.distances(q)
        ref = reference_distances(robot, q, boxes)
        assert got.shape == (2, 3)
        mask = ref > -0.45
        assert np.allclose(got[mask], ref[mask], atol=TOL_D, rtol=0.0)
        assert checker.in_collision(q) == bool(np.any(ref <= 0.0))
        assert sorted(checker.colliding_pairs(q)) == sorted(
            (int(k), int(i)) for k, i in zip(*np.nonzero(ref <= 0.0), strict=True)
        )
        n_sep += int(np.sum(ref > 0))
        n_pen += int(np.sum((ref <= 0) & mask))
    assert n_sep > 1000 and n_pen > 20  # the sample really covers both regimes


def test_nearest_points_random(robot):
    """Proximity points for random separated configurations.

    For each obstacle: distance and link are the minimum over the links of distances(q);
    P_r = P_k + s (P_k+1 - P_k) from ``where``; P_r on the link, P_D on the (enlarged)
    rectangle boundary, |P_r - P_D| = d; and P_r, P_D equal the reference closest points when
    those are unique.
    """
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(300):
        z = float(rng.choice([0.0, 0.1]))
        boxes = [random_box(rng) for _ in range(2)]
        checker = CollisionChecker(robot, boxes, safe_zone=z)
        q = random_config(robot, rng)
        segs = robot.link_segments(q)
        dist = checker.distances(q)
        big = [Box.planar(b.center, b.size[0] + z, b.size[1] + z, b.angle) for b in boxes]
        for i, px in enumerate(checker.proximities(q)):
            assert px.obstacle == i
            col = dist[:, i]
            assert px.distance == pytest.approx(col.min(), abs=1e-12)
            if abs(col[0] - col[1]) > 1e-9:
                assert px.where.link == int(np.argmin(col))
            k, s = px.where.link, px.where.s
            assert 0.0 <= s <= 1.0
            p_k, p_k1 = segs[k]
            assert np.allclose(px.arm_point, p_k + s * (p_k1 - p_k), atol=1e-12)
            if px.distance <= 1e-6:
                continue  # touching/penetrating: no unique separating pair
            b = big[i]
            x_local = b.rotation.T @ (px.obstacle_point - b.center)
            on_face = float(np.max(np.abs(x_local) - b.half_size))
            assert on_face == pytest.approx(0.0, abs=TOL_P)
            gap = np.linalg.norm(px.arm_point - px.obstacle_point)
            assert gap == pytest.approx(px.distance, abs=TOL_P)
            ref = segment_rectangle(p_k, p_k1, b.center, b.half_size, b.rotation)
            assert ref.distance == pytest.approx(px.distance, abs=TOL_D)
            if not ref.ambiguous:
                assert np.allclose(px.arm_point, ref.seg_point, atol=TOL_P)
                assert np.allclose(px.obstacle_point, ref.box_point, atol=TOL_P)
                compared += 1
    assert compared > 300


def test_shallow_penetration_random(robot):
    """Random penetrations: distances(q) = -(Minkowski-difference depth) for depth < 0.45 m."""
    rng = np.random.default_rng(99)
    seen = 0
    for _ in range(3000):
        q = random_config(robot, rng)
        segs = robot.link_segments(q)
        # A box centred near a random point of a random link, so that it often penetrates.
        k = int(rng.integers(2))
        c = segs[k][0] + rng.uniform() * (segs[k][1] - segs[k][0]) + rng.normal(0, 0.1, 2)
        box = Box.planar(c, rng.uniform(0.05, 0.8), rng.uniform(0.05, 0.8), rng.uniform(-3, 3))
        ref = segment_rectangle(segs[k][0], segs[k][1], box.center, box.half_size, box.rotation)
        if not -0.45 < ref.distance < 0.0:
            continue
        got = CollisionChecker(robot, [box]).distances(q)[k, 0]
        assert got == pytest.approx(ref.distance, abs=TOL_D)
        seen += 1
        if seen == 200:
            break
    assert seen == 200


# ---------------------------------------------------------------------------- safe zone
@pytest.mark.parametrize("z", [0.0, 0.02, 0.15, 0.4])
def test_safe_zone_distance_is_distance_to_hand_enlarged_box(robot, z):
    """With safe zone z, d equals the reference distance to the box grown by z/2 per face."""
    rng = np.random.default_rng(int(1000 * z) + 5)
    for _ in range(80):
        box = random_box(rng)
        checker = CollisionChecker(robot, [box], safe_zone=z)
        q = random_config(robot, rng)
        segs = robot.link_segments(q)
        half = np.array([box.size[0] / 2 + z / 2, box.size[1] / 2 + z / 2])
        rot = rot2(box.angle)
        d = checker.distances(q)
        for k in range(2):
            ref = segment_rectangle(segs[k][0], segs[k][1], box.center, half, rot).distance
            if ref > -0.45:
                assert d[k, 0] == pytest.approx(ref, abs=TOL_D)


def test_safe_zone_fixed_example(robot):
    """A face 0.3 above link 0 with z = 0.2 moves down by 0.1: d = 0.2; z = 0.6 -> touching."""
    box = Box.planar([0.7, 0.5], 0.2, 0.4)  # bottom face y = 0.3
    q = _straight(robot)
    assert CollisionChecker(robot, [box]).distances(q)[0, 0] == pytest.approx(0.3, abs=TOL_D)
    assert CollisionChecker(robot, [box], 0.2).distances(q)[0, 0] == pytest.approx(0.2, abs=TOL_D)
    checker = CollisionChecker(robot, [box], 0.6)
    assert abs(checker.distances(q)[0, 0]) <= 1e-9
    assert checker.in_collision(q)
    # The real obstacles are kept alongside the enlarged ones.
    assert checker.obstacles[0] is box
    assert np.allclose(checker.enlarged[0].size, [0.8, 1.0])


# ---------------------------------------------------------------------------- sampling property
def _sampled_distance(seg, center, half, rot, n=3001) -> float:
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = seg[0] + t * (seg[1] - seg[0])
    x = (pts - center) @ rot  # row-wise R^T (p - c)
    q = np.abs(x) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.max(q, axis=1)
    return float(np.min(np.where(outside > 0.0, outside, inside)))


@given(
    x=st.floats(-1.0, 1.0),
    y=st.floats(-1.0, 1.0),
    yaw=st.floats(-math.pi, math.pi),
    t1=st.floats(-LIMITS[0], LIMITS[0]),
    t2=st.floats(-LIMITS[1], LIMITS[1]),
    cx=st.floats(-2.0, 2.0),
    cy=st.floats(-2.0, 2.0),
    w=st.floats(0.02, 0.9),
    h=st.floats(0.02, 0.9),
    angle=st.floats(-math.pi, math.pi),
    z=st.sampled_from([0.0, 0.05, 0.1]),
)
@settings(max_examples=250, derandomize=True, deadline=None)
def test_distance_vs_dense_sampling(robot, x, y, yaw, t1, t2, cx, cy, w, h, angle, z):
    """Coal's distance vs the min over 3001 samples per link of the exact point distance.

    With spacing ds the sampled minimum m satisfies d <= m <= d + ds/2 for the true d when
    apart (point distance is 1-Lipschitz), so m - ds/2 <= d <= m + 1e-9. When a sample is
    inside, m = -(deepest sample depth) and a segment needs at least that translation to
    leave, so d <= m + 1e-9 (boxes here are <= 1 m, depth <= 0.5 m).
    """
    box = Box.planar([cx, cy], w, h, angle)
    checker = CollisionChecker(robot, [box], safe_zone=z)
    q = robot.configuration([x, y, yaw], [t1, t2])
    d = checker.distances(q)[:, 0]
    segs = robot.link_segments(q)
    half = np.array([w + z, h + z]) / 2
    rot = rot2(angle)
    for k, length in enumerate((L1, L2)):
        m = _sampled_distance(segs[k], np.array([cx, cy]), half, rot)
        ds = length / 3000
        assert d[k] <= m + 1e-9
        if m > 0.0:
            assert d[k] >= m - ds / 2 - 1e-9


# ---------------------------------------------------------------------------- free queries
def _segment_meets(p0, p1, center, half, rot) -> bool:
    a = rot.T @ (np.asarray(p0, float) - center)
    b = rot.T @ (np.asarray(p1, float) - center)
    return meets(a, b, half)


def test_segment_hits_vs_reference(robot):
    """segment_hits equals the separating-axis reference, for real and enlarged obstacles."""
    rng = np.random.default_rng(3)
    z = 0.2
    boxes = [random_box(rng, spread=1.5) for _ in range(4)]
    checker = CollisionChecker(robot, boxes, safe_zone=z)
    n_diff = 0
    for _ in range(500):
        p0, p1 = rng.uniform(-2.5, 2.5, 2), rng.uniform(-2.5, 2.5, 2)
        real = [_segment_meets(p0, p1, b.center, b.half_size, rot2(b.angle)) for b in boxes]
        grown = [
            _segment_meets(p0, p1, b.center, b.half_size + z / 2, rot2(b.angle)) for b in boxes
        ]
        assert checker.segment_hits(p0, p1, enlarged=False) == real
        assert checker.segment_hits(p0, p1) == grown
        n_diff += sum(g and not r for g, r in zip(grown, real, strict=True))
    assert n_diff > 10  # some segments pass through the safe zone only


def test_segment_through_safe_zone_only(robot):
    """A segment 0.05 below a box with z = 0.2 hits the enlarged box only."""
    box = Box.planar([0.0, 0.0], 1.0, 1.0)  # real bottom face y = -0.5, enlarged -0.6
    checker = CollisionChecker(robot, [box], safe_zone=0.2)
    p0, p1 = np.array([-2.0, -0.55]), np.array([2.0, -0.55])
    assert checker.segment_hits(p0, p1) == [True]
    assert checker.segment_hits(p0, p1, enlarged=False) == [False]
    assert checker.segment_hits(p0 - [0, 0.1], p1 - [0, 0.1]) == [False]
    assert checker.segment_hits([0.0, 0.0], [0.1, 0.1], enlarged=False) == [True]


def test_obstacle_containing_safe_zone_and_order(robot):
    """A safe-zone point is found only with enlarged=True; overlaps give the first index."""
    boxes = [
        Box.planar([0.0, 0.0], 1.0, 1.0, math.pi / 6, name="a"),
        Box.planar([0.4, 0.0], 1.0, 1.0, name="b"),  # overlaps a
        Box.planar([3.0, 3.0], 0.5, 0.5, name="c"),
    ]
    checker = CollisionChecker(robot, boxes, safe_zone=0.2)
    rot = rot2(math.pi / 6)
    in_zone = rot @ np.array([-0.55, 0.0])  # 0.05 beyond a's -x face, inside its zone
    assert checker.obstacle_containing(in_zone) == 0
    assert checker.obstacle_containing(in_zone, enlarged=False) is None
    assert checker.obstacle_containing([0.2, 0.0]) == 0  # in a and b
    assert checker.obstacle_containing([0.8, 0.0], enlarged=False) == 1  # b only
    assert checker.obstacle_containing([3.0, 3.3]) == 2  # c's zone (face at 3.25, zone 3.35)
    assert checker.obstacle_containing([3.0, 3.3], enlarged=False) is None
    assert checker.obstacle_containing([-3.0, -3.0]) is None


def test_obstacle_containing_vs_reference(robot):
    """obstacle_containing returns the first box whose local coordinates are within half."""
    rng = np.random.default_rng(5)
    z = 0.3
    boxes = [random_box(rng, spread=1.0) for _ in range(3)]
    checker = CollisionChecker(robot, boxes, safe_zone=z)
    for _ in range(1000):
        p = rng.uniform(-2.0, 2.0, 2)
        for grow, flag in ((z / 2, True), (0.0, False)):
            margins = [
                float(np.max(np.abs(rot2(b.angle).T @ (p - b.center)) - b.half_size - grow))
                for b in boxes
            ]
            if min(abs(m) for m in margins) < 1e-9:
                continue
            inside = [i for i, m in enumerate(margins) if m < 0.0]
            assert checker.obstacle_containing(p, enlarged=flag) == (inside[0] if inside else None)


# ---------------------------------------------------------------------------- bad input
def test_rejects_3d_obstacle_for_planar_robot(robot):
    """A 3D box with the planar robot raises GeometryError naming the fix (Box.planar)."""
    with pytest.raises(GeometryError, match="planar"):
        CollisionChecker(robot, [Box.planar([1, 1], 0.1, 0.1), Box.spatial([0, 0, 0], [1, 1, 1])])


def test_rejects_non_box_obstacle(robot):
    """An obstacle that is not a Box raises GeometryError naming its index and type."""
    with pytest.raises(GeometryError, match=r"obstacle 0 .*tuple"):
        CollisionChecker(robot, [((0.0, 0.0), 1.0, 1.0)])


@pytest.mark.parametrize("z", [-0.1, -1e-12, math.nan, math.inf, "big"])
def test_rejects_bad_safe_zone(robot, z):
    """A negative, non-finite or non-numeric safe zone raises GeometryError ('safe zone')."""
    with pytest.raises(GeometryError, match="safe zone"):
        CollisionChecker(robot, [Box.planar([1, 1], 0.1, 0.1)], safe_zone=z)


@pytest.mark.parametrize(
    "point", [[math.nan, 0.0], [0.0, math.inf], [1.0, 2.0, 3.0], [1.0], "here"]
)
def test_free_queries_reject_bad_points(robot, point):
    """NaN/inf, wrong-length or non-numeric points raise GeometryError in the free queries."""
    checker = CollisionChecker(robot, [Box.planar([0.0, 0.0], 1.0, 1.0)])
    with pytest.raises(GeometryError):
        checker.obstacle_containing(point)
    with pytest.raises(GeometryError):
        checker.segment_hits(point, [0.0, 0.0])
    with pytest.raises(GeometryError):
        checker.segment_hits([0.0, 0.0], point, enlarged=False)


def test_arm_queries_reject_bad_configuration(robot):
    """A NaN or wrong-length q raises ConfigurationError in every arm query."""
    checker = CollisionChecker(robot, [Box.planar([0.0, 0.0], 1.0, 1.0)])
    q = _straight(robot)
    bad_nan = q.copy()
    bad_nan[4] = math.nan
    for bad in (bad_nan, q[:-1]):
        for query in (
            checker.distances,
            checker.proximities,
            checker.in_collision,
            checker.colliding_pairs,
            checker.min_clearance,
        ):
            with pytest.raises(ConfigurationError):
                query(bad)


def test_no_obstacles(robot):
    """Without obstacles: (2, 0) distances, no proximities, no collision, infinite clearance."""
    checker = CollisionChecker(robot, [])
    q = _straight(robot)
    assert checker.n_obstacles == 0
    assert checker.distances(q).shape == (2, 0)
    assert checker.proximities(q) == []
    assert not checker.in_collision(q)
    assert checker.colliding_pairs(q) == []
    assert checker.min_clearance(q) == math.inf
    assert checker.segment_hits([0.0, 0.0], [1.0, 1.0]) == []
    assert checker.obstacle_containing([0.0, 0.0]) is None
