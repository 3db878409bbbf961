"""Tests of :class:`ovf_pin.geometry.CollisionChecker` on real geometry.

Real arms from example-robot-data (UR5, Panda with locked fingers) mounted on a 150 kg
satellite, in ``urdf`` mode (collision meshes as convex hulls, primitives), ``capsules`` and
``segments`` modes. The reference computations are written here: shapes placed by hand from
``oMi[joint] * placement`` (not through the checker's geometry data), exact point-box
distances in numpy, separating-plane lower bounds over hull vertices, the SRDF parsed with
ElementTree, and world positions of mesh vertices for the motion certificate.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from ovf_pin.errors import GeometryError, MissingDependencyError, ModelError
from ovf_pin.geometry import SATELLITE_OBJECT, CollisionChecker
from ovf_pin.model import FreeFloatingRobot, LinkPoint
from ovf_pin.mounting import Satellite, example_robot_data_dir, mount_arm
from ovf_pin.obstacles import Box

try:
    example_robot_data_dir()
except MissingDependencyError:  # pragma: no cover - the [all] extra installs it
    pytest.skip("real arms need example-robot-data", allow_module_level=True)

URDF_2DOF = Path(__file__).resolve().parents[1] / "urdf" / "planar_2dof.urdf"
SAT = Satellite(150.0, (0.8, 0.8, 0.8))
MOUNT = (0.0, 0.0, 0.4)  # the top face of the satellite


def _mount(name: str, **kw) -> FreeFloatingRobot:
    return mount_arm(name, SAT, mount_xyz=MOUNT, **kw)


@pytest.fixture(scope="module")
def ur5() -> FreeFloatingRobot:
    return _mount("ur5")


@pytest.fixture(scope="module")
def panda() -> FreeFloatingRobot:
    return _mount("panda")


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request, ur5, panda) -> FreeFloatingRobot:
    return {"ur5": ur5, "panda": panda}[request.param]


def boxes_around(rng, n: int = 3) -> list[Box]:
    """Random boxes in the arm's workspace above the satellite."""
    out = []
    for _ in range(n):
        c = rng.uniform([-0.9, -0.9, 0.5], [0.9, 0.9, 1.4])
        rpy = rng.uniform(-math.pi, math.pi, 3)
        out.append(Box.spatial(c, rng.uniform(0.05, 0.4, 3), pin.rpy.rpyToMatrix(*rpy)))
    return out


def random_q(robot, rng, spread: float = 1.0) -> np.ndarray:
    """A configuration with a random base pose and joints within limits (clipped to +-pi)."""
    lo = np.maximum(robot.lower_limits, -math.pi)
    hi = np.minimum(robot.upper_limits, math.pi)
    joints = rng.uniform(lo, hi)
    if robot.dim == 2:
        return robot.configuration(
            [*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi)], joints
        )
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-math.pi, math.pi, 3)))
    base = [*rng.uniform(-spread, spread, 3), *quat.coeffs()]
    return robot.configuration(base, joints)


def joint_poses(robot, q) -> list[pin.SE3]:
    """oMi of every joint, from a fresh Pinocchio data (not the checker's)."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return [pin.SE3(data.oMi[j]) for j in range(robot.model.njoints)]


def placed(pose: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(pose.rotation, pose.translation)


def box_transform(box: Box) -> coal.Transform3s:
    return coal.Transform3s(box.rotation, box.center)


def coal_distance(s1, t1, s2, t2) -> coal.DistanceResult:
    req = coal.DistanceRequest()
    req.gjk_tolerance = 1e-9
    req.enable_signed_distance = True
    res = coal.DistanceResult()
    coal.distance(s1, t1, s2, t2, req, res)
    return res


def point_box_signed(points: np.ndarray, box: Box) -> np.ndarray:
    """Exact signed distance (k,) from world points (k, 3) to a box (negative inside)."""
    x = (points - box.center) @ box.rotation
    q = np.abs(x) - box.half_size
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return np.where(outside > 0.0, outside, np.max(q, axis=1))


def box_corners(box: Box) -> np.ndarray:
    h = box.half_size
    local = np.array(
        [[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    )
    return local @ box.rotation.T + box.center


def arm_objects(robot) -> list[pin.GeometryObject]:
    """The robot's own collision objects on moving joints (original meshes)."""
    return [o for o in robot.collision_model.geometryObjects if o.parentJoint >= 2]


def object_vertices(obj: pin.GeometryObject) -> np.ndarray:
    """Vertices (k, 3) in the joint frame of an object (meshes, boxes)."""
    g = obj.geometry
    if isinstance(g, coal.BVHModelBase):
        local = np.array(g.vertices())
    elif isinstance(g, coal.Box):
        h = np.asarray(g.halfSide)
        local = np.array(
            [
                [sx * h[0], sy * h[1], sz * h[2]]
                for sx in (-1, 1)
                for sy in (-1, 1)
                for sz in (-1, 1)
            ]
        )
    else:
        raise AssertionError(f"unexpected shape {type(g).__name__}")
    return local @ obj.placement.rotation.T + obj.placement.translation


# ---------------------------------------------------------------------------- URDF distances
def test_urdf_distances_match_coal_on_hand_placed_hulls(arm):
    """URDF-mode distances equal Coal on shapes placed by hand.

    distances(q)[k, i] = min over link k's objects of coal.distance(shape, oMi * placement,
    box), each shape placed by hand from a fresh forward kinematics (1e-9).
    """
    rng = np.random.default_rng(1)
    boxes = boxes_around(rng)
    checker = CollisionChecker(arm, boxes)
    shapes = {o.name: o for o in checker.geometry_model.geometryObjects}
    compared = 0
    for _ in range(15):
        q = random_q(arm, rng)
        d = checker.distances(q)
        poses = joint_poses(arm, q)
        for k in range(arm.n_joints):
            j = arm.joint_id(k)
            objs = [o for o in arm_objects(arm) if o.parentJoint == j]
            for i, box in enumerate(boxes):
                if not objs:
                    assert d[k, i] == math.inf
                    continue
                ref = min(
                    coal_distance(
                        shapes[o.name].geometry,
                        placed(poses[j] * o.placement),
                        coal.Box(*box.size),
                        box_transform(box),
                    ).min_distance
                    for o in objs
                )
                assert d[k, i] == pytest.approx(ref, abs=1e-9)
                compared += 1
    assert compared > 100


def test_hull_never_underestimates_risk(arm):
    """Convex hulls never under-estimate the risk (hull distance <= mesh distance).

    Hull distance <= mesh distance (Coal BVH) and <= the min over the mesh's vertices of the
    exact numpy point-box distance: convex hulls are conservative (1e-9).
    """
    rng = np.random.default_rng(2)
    boxes = boxes_around(rng, 4)
    hulls = CollisionChecker(arm, boxes)
    shapes = {o.name: o for o in hulls.geometry_model.geometryObjects}
    n_mesh = 0
    for _ in range(8):
        q = random_q(arm, rng)
        poses = joint_poses(arm, q)
        for o in arm_objects(arm):
            if not isinstance(o.geometry, coal.BVHModelBase):
                continue
            pose = poses[o.parentJoint] * o.placement
            verts = np.array(o.geometry.vertices()) @ pose.rotation.T + pose.translation
            for box in boxes:
                hull_d = coal_distance(
                    shapes[o.name].geometry, placed(pose), coal.Box(*box.size), box_transform(box)
                ).min_distance
                mesh_d = coal_distance(
                    o.geometry, placed(pose), coal.Box(*box.size), box_transform(box)
                ).min_distance
                assert hull_d <= mesh_d + 1e-9
                assert hull_d <= float(np.min(point_box_signed(verts, box))) + 1e-9
                n_mesh += 1
    assert n_mesh > 100


def test_proximity_is_the_true_distance_between_hull_and_box(arm):
    """P_r, P_D and d are the true closest approach between a hull and a box.

    For separated pairs P_r and P_D realise d (|P_r - P_D| = d, P_D on the box surface) and
    the separating plane through them bounds the nearest hull from the box: min over its hull
    vertices of n.x - max over box corners of n.x = d (n = unit(P_r - P_D)), so d is the true
    hull-box distance (a lower bound that is attained).
    """
    rng = np.random.default_rng(3)
    boxes = boxes_around(rng)
    checker = CollisionChecker(arm, boxes)
    hull_of = {o.name: o for o in checker.geometry_model.geometryObjects}
    seen = 0
    for _ in range(20):
        q = random_q(arm, rng)
        poses = joint_poses(arm, q)
        for px in checker.proximities(q):
            assert px.joint >= 2
            assert px.where.link == px.joint - 2
            if px.distance < 1e-4:
                continue
            box = checker.enlarged[px.obstacle]
            assert np.linalg.norm(px.arm_point - px.obstacle_point) == pytest.approx(
                px.distance, abs=1e-7
            )
            assert float(point_box_signed(px.obstacle_point[None], box)[0]) == pytest.approx(
                0.0, abs=1e-7
            )
            n = (px.arm_point - px.obstacle_point) / px.distance
            verts = []
            for o in arm_objects(arm):
                if o.parentJoint != px.joint:
                    continue
                g = hull_of[o.name].geometry
                local = np.array(g.points()) if isinstance(g, coal.ConvexBase) else None
                if local is None:
                    local = object_vertices(o) - o.placement.translation
                    local = local @ o.placement.rotation
                pose = poses[o.parentJoint] * o.placement
                verts.append(local @ pose.rotation.T + pose.translation)
            # The nearest object on that joint has gap = d; the others' planes are not theirs.
            top = float(np.max(box_corners(box) @ n))
            gaps = [float(np.min(v @ n)) - top for v in verts]
            assert min(abs(gap - px.distance) for gap in gaps) < 1e-6
            seen += 1
    assert seen > 30


def test_proximity_point_on_the_object_and_projection_on_the_segment(ur5):
    """P_r lies on the geometry; where.s is its projection on the link segment.

    URDF mode: arm_point is the nearest point on the geometry, not on the segment; where.s
    is its projection on link where.link's segment P_k -> P_k+1.
    """
    rng = np.random.default_rng(4)
    checker = CollisionChecker(ur5, boxes_around(rng))
    off_segment = 0
    for _ in range(20):
        q = random_q(ur5, rng)
        pts = ur5.points(q)
        for px in checker.proximities(q):
            a, b = pts[px.where.link], pts[px.where.link + 1]
            ab = b - a
            s = float(np.clip((px.arm_point - a) @ ab / (ab @ ab), 0.0, 1.0))
            assert px.where.s == pytest.approx(s, abs=1e-9)
            off_segment += np.linalg.norm(a + s * ab - px.arm_point) > 1e-3
    assert off_segment > 10


# ---------------------------------------------------------------------------- pairs
def _srdf_disabled(path) -> set[frozenset[str]]:
    root = ET.parse(path).getroot()
    return {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}


def _link_of(robot, obj) -> str:
    return robot.model.frames[obj.parentFrame].name


def test_self_pairs_are_the_non_adjacent_srdf_enabled_link_pairs(arm):
    """Self pairs are exactly the non-adjacent link pairs the SRDF leaves enabled.

    Self pairs = every pair of objects on different, non-parent/child joints whose links the
    SRDF (parsed here with ElementTree) does not disable; the satellite is not among them.
    """
    checker = CollisionChecker(arm, [])
    g = checker.geometry_model
    objs = g.geometryObjects
    got = {
        frozenset((objs[g.collisionPairs[p].first].name, objs[g.collisionPairs[p].second].name))
        for p in checker.self_pairs
    }
    disabled = _srdf_disabled(arm.srdf_path)
    parents = arm.model.parents
    links = [o for o in arm.collision_model.geometryObjects if o.name != SATELLITE_OBJECT]
    want = set()
    for x, a in enumerate(links):
        for b in links[x + 1 :]:
            ja, jb = a.parentJoint, b.parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            if frozenset((_link_of(arm, a), _link_of(arm, b))) in disabled:
                continue
            want.add(frozenset((a.name, b.name)))
    assert got == want
    assert len(got) > 10
    assert len(checker.self_pairs) == len(got)


def test_named_pairs_ur5(ur5):
    """UR5: the expected self, satellite, base and obstacle pairs by name.

    UR5: base_link-upper_arm_link (SRDF-disabled) and shoulder-upper_arm (adjacent) are not
    checked; shoulder-forearm is; the satellite meets upper_arm..ee_link, not base/shoulder.
    """
    checker = CollisionChecker(ur5, [Box.spatial([1.0, 0.0, 1.0], [0.1, 0.1, 0.1])])
    g = checker.geometry_model
    objs = g.geometryObjects

    def names(pairs):
        return {
            frozenset((objs[g.collisionPairs[p].first].name, objs[g.collisionPairs[p].second].name))
            for p in pairs
        }

    self_pairs = names(checker.self_pairs)
    assert frozenset(("base_link_0", "upper_arm_link_0")) not in self_pairs
    assert frozenset(("shoulder_link_0", "upper_arm_link_0")) not in self_pairs
    assert frozenset(("shoulder_link_0", "forearm_link_0")) in self_pairs
    sat = {next(iter(p - {SATELLITE_OBJECT})) for p in names(checker.satellite_pairs)}
    assert sat == {  # the shoulder is 24 mm clear of the face at rest: checked too
        "shoulder_link_0",
        "upper_arm_link_0",
        "forearm_link_0",
        "wrist_1_link_0",
        "wrist_2_link_0",
        "wrist_3_link_0",
        "ee_link_0",
    }
    base = names(checker.base_pairs)
    assert base == {
        frozenset((SATELLITE_OBJECT, "obstacle_0")),
        frozenset(("base_link_0", "obstacle_0")),
    }
    # obstacle pairs: every object on a moving joint, arm side first.
    (row,) = checker.obstacle_pairs
    assert len(row) == len(arm_objects(ur5))
    for p in row:
        pair = g.collisionPairs[p]
        assert objs[pair.first].parentJoint >= 2
        assert objs[pair.second].name == "obstacle_0"


def test_named_pairs_panda(panda):
    """Panda: the expected self and satellite pairs by name.

    Panda: link0-link2 and link5-link6 not checked (SRDF, adjacent), link1-hand is; the
    satellite meets link1 (clear of the face at rest) and beyond, not link0 (fixed to it).
    """
    checker = CollisionChecker(panda, [])
    g = checker.geometry_model
    objs = g.geometryObjects
    self_pairs = {
        frozenset((objs[g.collisionPairs[p].first].name, objs[g.collisionPairs[p].second].name))
        for p in checker.self_pairs
    }
    assert frozenset(("panda_link0_0", "panda_link2_0")) not in self_pairs
    assert frozenset(("panda_link5_0", "panda_link6_0")) not in self_pairs
    assert frozenset(("panda_link1_0", "panda_hand_0")) in self_pairs
    sat = {objs[g.collisionPairs[p].first].name for p in checker.satellite_pairs}
    assert "panda_link2_0" in sat and "panda_hand_0" in sat
    assert "panda_link1_0" in sat  # on the first joint, 141 mm clear of the face at rest
    assert "panda_link0_0" not in sat  # fixed to the satellite: it touches the face by design


def test_without_srdf_every_non_adjacent_pair(tmp_path):
    """An arm given without SRDF checks every non-adjacent pair (more than with the SRDF)."""
    from ovf_pin.mounting import find_arm

    urdf, _, _, pkg = find_arm("ur5")
    plain = mount_arm(urdf, SAT, mount_xyz=MOUNT, ee_frame="tool0", package_dirs=[pkg])
    assert plain.srdf_path is None
    n_plain = len(CollisionChecker(plain, []).self_pairs)
    n_srdf = len(CollisionChecker(_mount("ur5"), []).self_pairs)
    assert n_plain > n_srdf


def test_missing_srdf_is_a_model_error(tmp_path):
    """A robot whose srdf_path does not exist gives a ModelError naming the file, when built."""
    with pytest.raises(ModelError, match=r"SRDF not found: .*nope\.srdf"):
        _mount("ur5", srdf=tmp_path / "nope.srdf")


# ---------------------------------------------------------------------------- satellite, self
def test_arm_folded_into_the_satellite_is_a_collision(ur5):
    """An arm folded into the satellite body is a collision.

    Upper arm pointing down into the satellite (shoulder_lift = +pi/2): all_clearance < 0,
    in_collision, the pair named in colliding_objects, and the hand-placed Coal distance of
    that object to the satellite box agrees; proximities (obstacles only) are unaffected.
    """
    far = Box.spatial([3.0, 3.0, 3.0], [0.1, 0.1, 0.1])
    checker = CollisionChecker(ur5, [far])
    q = ur5.configuration([0, 0, 0, 0, 0, 0, 1], [0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0])
    poses = joint_poses(ur5, q)
    hulls = {o.name: o for o in checker.geometry_model.geometryObjects}
    sat = coal.Box(*SAT.size)
    ref = {
        o.name: coal_distance(
            hulls[o.name].geometry,
            placed(poses[o.parentJoint] * o.placement),
            sat,
            placed(poses[1]),
        ).min_distance
        for o in arm_objects(ur5)
        if o.parentJoint >= 3
    }
    assert min(ref.values()) < -0.05
    assert checker.all_clearance(q) == pytest.approx(min(ref.values()), abs=1e-9)
    assert checker.in_collision(q)
    hits = checker.colliding_objects(q)
    assert {a for a, b in hits if b == SATELLITE_OBJECT} == {k for k, v in ref.items() if v <= 0}
    assert checker.colliding_pairs(q) == []
    assert all(p.distance > 1.0 for p in checker.proximities(q))


def test_self_collision_found_and_matches_hand_placed_coal(panda):
    """Self-pair distances equal Coal on hand-placed shapes; self collisions are found.

    Random Panda configurations: each self-pair distance equals coal.distance of the two
    hand-placed shapes (1e-9), and some configurations self-collide (all_clearance < 0).
    """
    rng = np.random.default_rng(6)
    checker = CollisionChecker(panda, [])
    g = checker.geometry_model
    objs = g.geometryObjects
    colliding = 0
    for _ in range(60):
        q = random_q(panda, rng)
        clearance = checker.all_clearance(q)
        results = checker._gdata.distanceResults
        poses = joint_poses(panda, q)
        for p in checker.self_pairs[::5]:
            pair = g.collisionPairs[p]
            a, b = objs[pair.first], objs[pair.second]
            ref = coal_distance(
                a.geometry,
                placed(poses[a.parentJoint] * a.placement),
                b.geometry,
                placed(poses[b.parentJoint] * b.placement),
            ).min_distance
            assert results[p].min_distance == pytest.approx(ref, abs=1e-9)
        self_min = min(results[p].min_distance for p in checker.self_pairs)
        colliding += self_min < 0.0
        assert clearance <= self_min
    assert colliding > 0


# ---------------------------------------------------------------------------- capsules
@pytest.mark.parametrize("radius", [0.03, 0.1])
def test_capsule_radius_shifts_distances_by_r_spatial(radius):
    """Capsules of radius r shift the segments' distances by exactly r (UR5).

    Capsules of radius r around the UR5's segments: d_capsules = d_segments - r (1e-9) for
    every separated link-obstacle pair (d_segments > r).
    """
    rng = np.random.default_rng(7)
    seg = _mount("ur5", collision="segments")
    cap = _mount("ur5", collision="capsules", capsule_radius=radius)
    boxes = boxes_around(rng, 4)
    c_seg, c_cap = CollisionChecker(seg, boxes, 0.02), CollisionChecker(cap, boxes, 0.02)
    n = 0
    for _ in range(40):
        q = random_q(seg, rng)
        ds, dc = c_seg.distances(q), c_cap.distances(q)
        mask = ds > radius + 1e-6
        assert np.allclose(dc[mask], ds[mask] - radius, atol=1e-9)
        n += int(mask.sum())
    assert n > 300


def test_capsule_radius_shifts_distances_by_r_planar():
    """Planar 2-DoF with capsules r = 0.05: d = d_segments - r (1e-9) when apart."""
    rng = np.random.default_rng(8)
    seg = FreeFloatingRobot(URDF_2DOF)
    cap = FreeFloatingRobot(URDF_2DOF, collision="capsules", capsule_radius=0.05)
    n = 0
    for _ in range(200):
        box = Box.planar(rng.uniform(-2, 2, 2), *rng.uniform(0.05, 0.8, 2), rng.uniform(-3, 3))
        q = random_q(seg, rng)
        ds = CollisionChecker(seg, [box]).distances(q)
        dc = CollisionChecker(cap, [box]).distances(q)
        mask = ds > 0.05 + 1e-6
        assert np.allclose(dc[mask], ds[mask] - 0.05, atol=1e-9)
        n += int(mask.sum())
    assert n > 200


# ---------------------------------------------------------------------------- segments: legacy
def test_segments_witness_is_the_point_certificate():
    """Segments mode: the witness certificate is RRT's point certificate, bitwise.

    Planar 2-DoF in segments mode: clearance_and_witness == clearance_and_points and
    motion_bound == RRT's max end-point displacement, as the same floats (bitwise).
    """
    rng = np.random.default_rng(9)
    robot = FreeFloatingRobot(URDF_2DOF)
    boxes = [Box.planar([1.0, 0.5], 0.3, 0.4)]
    # Two checkers fed the same sequence (Coal warm-starts GJK from the previous call).
    checker, legacy_checker = (
        CollisionChecker(robot, boxes, 0.05),
        CollisionChecker(robot, boxes, 0.05),
    )
    assert checker.witness_shape == (robot.n_joints + 1, 2)
    for _ in range(200):
        qa, qb = random_q(robot, rng), random_q(robot, rng)
        ca, wa = checker.clearance_and_witness(qa)
        ca2, pa = legacy_checker.clearance_and_points(qa)
        cb, wb = checker.clearance_and_witness(qb)
        cb2, pb = legacy_checker.clearance_and_points(qb)
        assert ca == ca2 and cb == cb2
        assert np.array_equal(wa, pa) and np.array_equal(wb, pb)
        disp = pb - pa
        legacy = float(math.sqrt(np.max(np.einsum("ij,ij->i", disp, disp))))
        assert checker.motion_bound(wa, wb) == legacy


def test_segments_proximity_unchanged_fields():
    """Segments mode: Proximity.joint is the link's joint, arm_point lies on the segment."""
    robot = FreeFloatingRobot(URDF_2DOF)
    checker = CollisionChecker(robot, [Box.planar([0.7, 0.5], 0.2, 0.4)])
    q = robot.configuration([0.0, 0.0, 0.0], [0.0, 0.0])
    (px,) = checker.proximities(q)
    assert px.where == LinkPoint(0, pytest.approx(0.5, abs=1e-9))
    assert px.joint == robot.joint_id(0)
    assert np.allclose(px.arm_point, [0.7, 0.0], atol=1e-9)


# ---------------------------------------------------------------------------- certificate
def _sample_points(obj: pin.GeometryObject, rng, n: int = 64) -> np.ndarray:
    """Dense points (k, 3) of an object in its joint frame.

    Points (k, 3) of an object in its joint frame: mesh vertices, box corners and random
    surface points, capsule surface points.
    """
    g = obj.geometry
    if isinstance(g, coal.BVHModelBase):
        local = np.array(g.vertices())
    elif isinstance(g, coal.ConvexBase):
        local = np.array(g.points())
    elif isinstance(g, coal.Box):
        h = np.asarray(g.halfSide)
        corners = np.array(
            [
                [sx * h[0], sy * h[1], sz * h[2]]
                for sx in (-1, 1)
                for sy in (-1, 1)
                for sz in (-1, 1)
            ]
        )
        face = rng.uniform(-h, h, (n, 3))
        axis = rng.integers(0, 3, n)
        face[np.arange(n), axis] = h[axis] * rng.choice([-1.0, 1.0], n)
        local = np.vstack([corners, face])
    elif isinstance(g, coal.Capsule):
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        z = rng.uniform(-g.halfLength, g.halfLength, n)
        local = u * g.radius + np.column_stack([np.zeros(n), np.zeros(n), z])
        local = np.vstack(
            [local, [[0, 0, g.halfLength + g.radius], [0, 0, -g.halfLength - g.radius]]]
        )
    else:
        raise AssertionError(type(g).__name__)
    return local @ obj.placement.rotation.T + obj.placement.translation


def _check_certificate(robot, checker, rng, n_pairs: int, scale: float) -> int:
    """Vertex displacements <= body bounds and pair-distance changes <= motion_bound."""
    objs = [o for o in checker.geometry_model.geometryObjects if o.parentJoint >= 1]
    if robot.collision_mode.value == "urdf":  # the original meshes too (their hulls are checked)
        objs += [o for o in robot.collision_model.geometryObjects if o.parentJoint >= 1]
    samples = [_sample_points(o, rng) for o in objs]
    body_of = {j: b for b, j in enumerate(checker.body_joints)}
    tight = 0
    for _ in range(n_pairs):
        qa = random_q(robot, rng)
        # A nearby configuration: small joint and base motion (the RRT's sub-steps), or far.
        v = rng.normal(size=robot.nv) * (scale if rng.uniform() < 0.8 else 1.0)
        qb = pin.integrate(robot.model, qa, v)
        qb[robot.nbq :] = np.clip(qb[robot.nbq :], robot.lower_limits, robot.upper_limits)
        ca, wa = checker.clearance_and_witness(qa)
        da = np.array([r.min_distance for r in checker._gdata.distanceResults])
        cb, wb = checker.clearance_and_witness(qb)
        db = np.array([r.min_distance for r in checker._gdata.distanceResults])
        bounds = checker.body_motion_bounds(wa, wb)
        pa, pb = joint_poses(robot, qa), joint_poses(robot, qb)
        for o, local in zip(objs, samples, strict=True):
            xa = local @ pa[o.parentJoint].rotation.T + pa[o.parentJoint].translation
            xb = local @ pb[o.parentJoint].rotation.T + pb[o.parentJoint].translation
            moved = float(np.max(np.linalg.norm((xb - xa)[:, : robot.dim], axis=1)))
            bound = bounds[body_of[int(o.parentJoint)]]
            assert moved <= bound + 1e-12, (o.name, moved, bound)
            tight += moved > 0.5 * bound
        change = float(np.max(np.abs(db - da)))
        assert change <= checker.motion_bound(wa, wb) + 1e-9
        assert min(ca, cb) == min(da.min(), db.min())
        assert np.array_equal(wb[-1], robot.ee_position(qb))
        # Per body pair: stored distances, distance changes and relative vertex motion.
        pair_bounds = checker.pair_motion_bounds(wa, wb)
        assert float(np.max(pair_bounds)) == checker.motion_bound(wa, wb)
        index = {bp: i for i, bp in enumerate(checker.body_pairs)}
        gm = checker.geometry_model
        want_a = np.full(len(index), np.inf)
        for p, pair in enumerate(gm.collisionPairs):
            x = gm.geometryObjects[pair.first].parentJoint
            y = gm.geometryObjects[pair.second].parentJoint
            bx = body_of[x] if x >= 1 else -1
            by = body_of[y] if y >= 1 else -1
            i = index.get((bx, by), index.get((by, bx)))
            assert i is not None
            want_a[i] = min(want_a[i], da[p])
            assert abs(db[p] - da[p]) <= pair_bounds[i] + 1e-9
        assert np.array_equal(checker.pair_distances(wa), want_a)
        if any(by >= 0 for _, by in checker.body_pairs):
            relative = checker._relative_bounds(wa, wb)
        for i, (bx, by) in enumerate(checker.body_pairs):
            if by < 0:
                continue
            fx = checker.body_joints[bx]
            for o, local in zip(objs, samples, strict=True):
                if body_of.get(int(o.parentJoint)) != by:
                    continue
                rel = []
                for poses in (pa, pb):
                    x = local @ poses[o.parentJoint].rotation.T + poses[o.parentJoint].translation
                    rel.append((x - poses[fx].translation) @ poses[fx].rotation)
                moved = float(np.max(np.linalg.norm(rel[1] - rel[0], axis=1)))
                assert moved <= relative[i] + 1e-12, (o.name, moved, relative[i])
        if checker.motion_bound(wa, wb) < ca + cb:  # the global test implies the per-pair one
            assert checker.certifies(ca, wa, cb, wb)
    return tight


@pytest.mark.parametrize("scale", [0.02, 0.3])
def test_certificate_bounds_every_vertex_urdf(arm, scale):
    """URDF mode: the motion bound holds for every sampled point and pair.

    URDF mode (UR5, Panda): on random configuration pairs, no mesh vertex, box corner or
    box surface point of any body (satellite included) moves more than its body's bound, and
    no pair distance (obstacle, satellite, self) changes by more than motion_bound.
    """
    rng = np.random.default_rng(10)
    checker = CollisionChecker(arm, boxes_around(rng), 0.02)
    tight = _check_certificate(arm, checker, rng, 25, scale)
    assert tight > 0  # the bound is not vacuous: some samples move more than half of it


def test_certificate_capsules_with_satellite():
    """Capsule mode with a satellite: the motion bound holds.

    Capsule mode on a mounted UR5: capsule surface points and satellite corners obey the
    bounds; pair-distance changes obey motion_bound.
    """
    rng = np.random.default_rng(11)
    robot = _mount("ur5", collision="capsules", capsule_radius=0.06)
    checker = CollisionChecker(robot, boxes_around(rng), 0.02)
    _check_certificate(robot, checker, rng, 25, 0.05)


def test_certificate_planar_mounted_segments(tmp_path):
    """Planar arm on a satellite (segments): the motion bound holds.

    A planar 2-DoF arm mounted on a satellite (segments): the satellite rectangle moves too
    and its witness block bounds its corners; pair-distance changes obey motion_bound.
    """
    rng = np.random.default_rng(12)
    # The planar URDF's arm with its root link renamed (mounting adds its own 'satellite').
    text = URDF_2DOF.read_text().replace('"satellite"', '"arm_root"')
    urdf = tmp_path / "planar_arm.urdf"
    urdf.write_text(text)
    robot = mount_arm(
        urdf,
        Satellite(150.0, (0.6, 0.6, 0.6)),
        mount_xyz=(0.1, 0.0, 0.0),
        base="planar",
        ee_frame=FreeFloatingRobot(URDF_2DOF).ee_frame,
        collision="segments",
    )
    checker = CollisionChecker(robot, [Box.planar([1.0, 0.8], 0.3, 0.3)])
    # One block (centre, 2 rotation rows), the body-pair distances 2 per row, the points.
    n_rows = 3 + -(-len(checker.body_pairs) // 2) + robot.n_joints + 1
    assert checker.witness_shape == (n_rows, 2)
    assert len(checker.satellite_pairs) == robot.n_joints - 1
    _check_certificate(robot, checker, rng, 60, 0.05)


def test_certificate_planar_capsules():
    """Planar 2-DoF with capsules: the motion bound holds.

    r = 0.08: capsule surface points obey the link bounds (end points plus r times the
    in-plane rotation change).
    """
    rng = np.random.default_rng(13)
    robot = FreeFloatingRobot(URDF_2DOF, collision="capsules", capsule_radius=0.08)
    checker = CollisionChecker(robot, [Box.planar([1.0, 0.8], 0.3, 0.3)])
    n_rows = robot.n_joints * 3 + -(-len(checker.body_pairs) // 2) + robot.n_joints + 1
    assert checker.witness_shape == (n_rows, 2)
    _check_certificate(robot, checker, rng, 60, 0.05)


@pytest.mark.parametrize("kind", ["urdf", "capsules", "planar_capsules"])
def test_compiled_certificate_equals_the_numpy_reference(ur5, kind):
    """The compiled witness, bounds and test equal a whole-array NumPy transcription.

    ``tests/certificate_reference.py`` computes the same formulas with NumPy (its matrix
    products through BLAS): on random configuration pairs, near and far, of the mounted UR5
    (meshes; capsules) and the planar 2-DoF with capsules, the pair distances and points in
    the witness are the same floats, the rest and every bound agree within 1e-15 m, and the
    per-pair test decides alike wherever a margin is not within 1e-12 m of its threshold.
    """
    import certificate_reference as ref

    rng = np.random.default_rng(16)
    if kind == "urdf":
        robot = ur5
    elif kind == "capsules":
        robot = _mount("ur5", collision="capsules", capsule_radius=0.06)
    else:
        robot = FreeFloatingRobot(URDF_2DOF, collision="capsules", capsule_radius=0.08)
    boxes = boxes_around(rng) if robot.dim == 3 else [Box.planar([1.0, 0.8], 0.3, 0.3)]
    checker = CollisionChecker(robot, boxes, 0.02)
    rows = slice(checker._layout.sizes[7], None)  # the distances and points: copied floats
    decided = 0
    for _ in range(60):
        qa = random_q(robot, rng)
        v = rng.normal(size=robot.nv) * (0.02 if rng.uniform() < 0.8 else 1.0)
        qb = pin.integrate(robot.model, qa, v)
        qb[robot.nbq :] = np.clip(qb[robot.nbq :], robot.lower_limits, robot.upper_limits)
        witnesses = []
        for q in (qa, qb):
            clear, w = checker.clearance_and_witness(q)
            clear_ref, w_ref = ref.witness(checker, checker._data, checker._results)
            assert clear == clear_ref
            assert np.array_equal(w[rows], w_ref[rows])
            assert np.allclose(w, w_ref, rtol=0.0, atol=1e-15)
            witnesses.append(w)
        wa, wb = witnesses
        for name in ("body_motion_bounds", "relative_bounds", "pair_motion_bounds"):
            mine = getattr(checker, name if name != "relative_bounds" else "_relative_bounds")
            want = getattr(ref, name)(checker, wa, wb)
            assert np.allclose(mine(wa, wb), want, rtol=0.0, atol=1e-15), name
        need = 1.05 * ref.pair_motion_bounds(checker, wa, wb)
        have = checker.pair_distances(wa) + checker.pair_distances(wb)
        if np.all(np.abs(need - have) > 1e-12):
            assert checker.certifies(0.0, wa, 0.0, wb, 1.05) == ref.certifies(checker, wa, wb, 1.05)
            decided += 1
    assert decided > 50


def test_obstacle_only_geometry_data(ur5):
    """geometry_data('obstacles') evaluates exactly the obstacle pairs.

    Same results as the full data on them; other values of ``pairs`` are a GeometryError.
    """
    rng = np.random.default_rng(14)
    checker = CollisionChecker(ur5, boxes_around(rng))
    model, data = ur5.model, ur5.model.createData()
    full, obs = checker.geometry_data("all"), checker.geometry_data("obstacles")
    wanted = {p for row in checker.obstacle_pairs for p in row}
    assert [bool(a) for a in obs.activeCollisionPairs] == [
        p in wanted for p in range(len(checker.geometry_model.collisionPairs))
    ]
    for _ in range(5):
        q = random_q(ur5, rng)
        pin.computeDistances(model, data, checker.geometry_model, full, q)
        pin.computeDistances(model, data, checker.geometry_model, obs, q)
        for p in wanted:
            assert obs.distanceResults[p].min_distance == pytest.approx(
                full.distanceResults[p].min_distance, abs=1e-9
            )
    with pytest.raises(GeometryError, match="obstacles"):
        checker.geometry_data("self")


def test_urdf_mode_without_collision_geometry_is_refused():
    """collision='urdf' on a URDF without <collision> tags: GeometryError saying what to use."""
    robot = FreeFloatingRobot(URDF_2DOF, collision="urdf")
    with pytest.raises(GeometryError, match="capsules"):
        CollisionChecker(robot, [Box.planar([1.0, 0.5], 0.2, 0.2)])


def test_certified_substeps_are_free_along_the_zero_momentum_path(ur5):
    """Certified RRT-like sub-steps are collision-free along the way.

    Whenever certifies(..., margin=1.05) accepts a zero-momentum propagated sub-step, every
    one of 16 intermediate states along it is collision-free (all_clearance > 0), satellite
    and self pairs included.
    """
    rng = np.random.default_rng(15)
    boxes = [
        Box.spatial([0.5, 0.0, 0.9], [0.2, 0.4, 0.3]),
        Box.spatial([-0.4, 0.4, 0.7], [0.2] * 3),
    ]
    checker = CollisionChecker(ur5, boxes, 0.02)
    certified = close = 0
    for _ in range(400):
        qa = random_q(ur5, rng, spread=0.0)
        ca, wa = checker.clearance_and_witness(qa)
        if ca <= 0.0:
            continue
        step = rng.normal(size=ur5.n_joints)
        step *= rng.uniform(0.05, 0.4) / np.linalg.norm(step)
        theta_a = qa[ur5.nbq :]
        qb, _ = ur5.propagate(qa, theta_a + step)
        cb, wb = checker.clearance_and_witness(qb)
        if cb <= 0.0 or not checker.certifies(ca, wa, cb, wb, margin=1.05):
            continue
        certified += 1
        inner = [
            checker.all_clearance(ur5.propagate(qa, theta_a + t * step)[0])
            for t in np.linspace(0.0, 1.0, 18)[1:-1]
        ]
        assert min(inner) > 0.0
        close += min(inner) < 0.03
    assert certified > 50 and close > 5


def test_pair_clearances_and_a_subset_agree_with_a_fresh_coal_query():
    """UR5 meshes: per-pair distances, their minimum and a subset's, against fresh Coal calls.

    The oracle is a new ``GeometryData`` per query (no GJK warm start) and
    ``pin.computeDistance`` pair by pair.
    """
    from ovf_pin import load_scenario

    scenario = load_scenario("ur5_satellite")
    checker, robot = scenario.checker, scenario.robot
    gmodel = checker.geometry_model
    rng = np.random.default_rng(3)
    q0 = np.asarray(scenario.initial.q, dtype=float)
    for _ in range(4):
        q = q0.copy()
        q[robot.nbq :] += rng.uniform(-0.5, 0.5, robot.n_joints)
        fresh = checker.geometry_data("all")
        data = robot.model.createData()
        pin.updateGeometryPlacements(robot.model, data, gmodel, fresh, q)
        want = np.array(
            [
                pin.computeDistance(gmodel, fresh, k).min_distance
                for k in range(len(gmodel.collisionPairs))
            ]
        )
        got = checker.pair_clearances(q)
        np.testing.assert_allclose(got, want, atol=1e-9)
        assert checker.all_clearance(q) == pytest.approx(want.min(), abs=1e-9)
        subset = np.argsort(want)[:3]
        assert checker.clearance_over(q, subset) == pytest.approx(want[subset].min(), abs=1e-9)
        assert checker.clearance_over(q, np.arange(want.size)) == pytest.approx(
            want.min(), abs=1e-9
        )
        assert checker.clearance_over(q, np.zeros(0, dtype=int)) == math.inf
