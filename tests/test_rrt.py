"""Tests of the RRT baseline (Rybus 2022, Section 4.2, refs. [14], [16]).

Nothing expected here comes from the planner's own propagation or collision code. The tests
carry a model of the planar system written from Tables 1-2 of the paper (satellite 60 kg,
1.875 kg m^2, mount at [0.4, 0] m; links 0.6 m, CoM at 0.3 m, 4.5 / 1.5 kg, 0.135 / 0.045
kg m^2): forward kinematics by hand and the zero-momentum base velocity from the momentum
matrix of the three bodies. Base poses are integrated with classical RK4 in world coordinates
(x, y, ψ) along each straight joint-space edge (not the library's RKMK on Pinocchio's
configuration manifold), collisions use the exact slab test :meth:`Box.intersects_segment`
(no Coal), and the case-1 path is replayed through the full free-floating dynamics
(Pinocchio CRBA/RNEA inverse dynamics and the library's RK4 of ABA).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import links_clear, momentum_independent

from ovf_pin import Box, FreeFloatingRobot, Scenario
from ovf_pin.errors import PlanningInputError, TrajectoryError
from ovf_pin.planners import RRTOptions, RRTPlanner, RRTTree, Status, make_planner
from ovf_pin.scenario import load_scenario

TARGET = np.array([1.0, -0.25])  # P_T of Section 4.3 [m]
#: Tree size for case 1: with seed 0 the first vertex within 0.005 m of P_T is vertex 14288
#: (measured; 0.00248 m away), so 15 000 vertices succeed with the default tolerance.
CASE1_VERTICES = 15_000

# ---------------------------------------------------------------------- reference model
MASSES = (60.0, 4.5, 1.5)  # satellite, link 1, link 2 [kg]
INERTIAS = (1.875, 0.135, 0.045)  # about z [kg m^2]
MOUNT, LINK, LEVER = 0.4, 0.6, 0.3  # [m]


def _u(a: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def _perp(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def fk_points(pose: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Joint 1, joint 2 and end effector (..., 3, 2) from the base pose (x, y, ψ) and θ."""
    r, psi = pose[..., :2], pose[..., 2]
    phi1 = psi + theta[..., 0]
    phi2 = phi1 + theta[..., 1]
    p1 = r + MOUNT * _u(psi)
    p2 = p1 + LINK * _u(phi1)
    pe = p2 + LINK * _u(phi2)
    return np.stack([p1, p2, pe], axis=-2)


def momentum_matrix(pose: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """A (..., 3, 5): [p_x, p_y, L_z] = A [ẋ, ẏ, ψ̇, θ̇1, θ̇2] (world frame, about the origin)."""
    r, psi = pose[..., :2], pose[..., 2]
    phi1 = psi + theta[..., 0]
    phi2 = phi1 + theta[..., 1]
    u0, u1, u2 = _u(psi), _u(phi1), _u(phi2)
    n0, n1, n2 = _perp(u0), _perp(u1), _perp(u2)
    shape = psi.shape
    zero = np.zeros((*shape, 2))
    ex = np.broadcast_to(np.array([1.0, 0.0]), (*shape, 2))
    ey = np.broadcast_to(np.array([0.0, 1.0]), (*shape, 2))
    coms = [r, r + MOUNT * u0 + LEVER * u1, r + MOUNT * u0 + LINK * u1 + LEVER * u2]
    # Columns of d c_i / d(x, y, ψ, θ1, θ2) and the body angular rates.
    jacs = [
        [ex, ey, zero, zero, zero],
        [ex, ey, MOUNT * n0 + LEVER * n1, LEVER * n1, zero],
        [ex, ey, MOUNT * n0 + LINK * n1 + LEVER * n2, LINK * n1 + LEVER * n2, LEVER * n2],
    ]
    omegas = [(0, 0, 1, 0, 0), (0, 0, 1, 1, 0), (0, 0, 1, 1, 1)]
    a = np.zeros((*shape, 3, 5))
    for m, inertia, c, cols, w in zip(MASSES, INERTIAS, coms, jacs, omegas, strict=True):
        for k in range(5):
            jk = cols[k]
            a[..., 0, k] += m * jk[..., 0]
            a[..., 1, k] += m * jk[..., 1]
            a[..., 2, k] += inertia * w[k] + m * (c[..., 0] * jk[..., 1] - c[..., 1] * jk[..., 0])
    return a


def base_rate(pose: np.ndarray, theta: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """World base velocity (ẋ, ẏ, ψ̇) that keeps the total momentum zero for joint rates."""
    a = momentum_matrix(pose, theta)
    rhs = -np.einsum("...ij,...j->...i", a[..., 3:], rates)
    return np.linalg.solve(a[..., :3], rhs[..., None])[..., 0]


def integrate_edges(pose0, theta0, theta1, n_sub, visit=None):
    """RK4 in (x, y, ψ) along θ(s) = θ0 + s (θ1 - θ0), s in [0, 1], batched over edges.

    ``visit(pose, theta)`` is called at s = 0 and after every sub-step.
    """
    pose = np.array(pose0, dtype=float)
    d = theta1 - theta0
    h = 1.0 / n_sub
    if visit is not None:
        visit(pose, theta0)
    for k in range(n_sub):
        s = k * h
        k1 = base_rate(pose, theta0 + s * d, d)
        k2 = base_rate(pose + 0.5 * h * k1, theta0 + (s + 0.5 * h) * d, d)
        k3 = base_rate(pose + 0.5 * h * k2, theta0 + (s + 0.5 * h) * d, d)
        k4 = base_rate(pose + h * k3, theta0 + (s + h) * d, d)
        pose = pose + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if visit is not None:
            visit(pose, theta0 + (s + h) * d)
    return pose


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angle difference wrapped to [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def poses_of(robot: FreeFloatingRobot, qs: np.ndarray) -> np.ndarray:
    """Base poses (x, y, ψ) of stacked configurations, read from cos/sin by hand."""
    return np.stack([qs[:, 0], qs[:, 1], np.arctan2(qs[:, 3], qs[:, 2])], axis=1)


def depths(parent: np.ndarray) -> np.ndarray:
    """Depth of every vertex (parents precede children)."""
    out = np.zeros(len(parent), dtype=int)
    for i in range(1, len(parent)):
        out[i] = out[parent[i]] + 1
    return out


def integrate_tree(tree: RRTTree, root_pose: np.ndarray, n_sub: int, visit=None) -> np.ndarray:
    """Base pose of every vertex by integrating from the root, level by level."""
    poses = np.empty((len(tree), 3))
    poses[0] = root_pose
    dep = depths(tree.parent)
    for level in range(1, int(dep.max()) + 1):
        idx = np.nonzero(dep == level)[0]
        par = tree.parent[idx]
        poses[idx] = integrate_edges(poses[par], tree.joints[par], tree.joints[idx], n_sub, visit)
    return poses


def enlarged_boxes(scenario: Scenario) -> list[Box]:
    """The obstacles with every side length grown by z_Γ (Section 4.3), built here."""
    z = scenario.safe_zone
    return [Box(b.center, b.size + z, b.rotation, b.name) for b in scenario.obstacles]


class SegmentAudit:
    """Collects, at every visited fine point, link/obstacle hits and joint-limit violations.

    A segment can only meet a box if its distance to the box centre is at most the box's
    circumradius; the exact slab test runs on the segments that pass that coarse filter.
    """

    def __init__(self, scenario: Scenario):
        self.boxes = enlarged_boxes(scenario)
        self.robot = scenario.robot
        self.hits = 0
        self.limit_violations = 0
        self.points = 0
        self.slab_tests = 0

    def __call__(self, pose: np.ndarray, theta: np.ndarray) -> None:
        """Check the configurations (pose (E, 3), theta (E, 2)) of E edges at one point."""
        pts = fk_points(pose, theta)  # (E, 3, 2)
        self.points += len(pose)
        lo, hi = self.robot.lower_limits, self.robot.upper_limits
        self.limit_violations += int(np.sum(np.any((theta < lo) | (theta > hi), axis=1)))
        for link in range(2):
            a, b = pts[:, link], pts[:, link + 1]
            ab = b - a
            for box in self.boxes:
                t = np.clip(np.einsum("ij,ij->i", box.center - a, ab) / (ab * ab).sum(1), 0, 1)
                gap = np.linalg.norm(a + t[:, None] * ab - box.center, axis=1)
                for e in np.nonzero(gap <= np.linalg.norm(box.half_size) + 1e-9)[0]:
                    self.slab_tests += 1
                    if box.intersects_segment(a[e], b[e]):
                        self.hits += 1


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def case1() -> Scenario:
    return load_scenario("case1")


@pytest.fixture(scope="module")
def small(case1) -> RRTPlanner:
    """A planner with a grown 2000-vertex tree (seed 0)."""
    p = make_planner("rrt", case1, vertices=2000, seed=0)
    p.build()
    return p


@pytest.fixture(scope="module")
def case1_plan(case1):
    p = make_planner("rrt", case1, vertices=CASE1_VERTICES, seed=0)
    return p, p.plan(TARGET)


# ---------------------------------------------------------------------- reference model check
def test_reference_model_matches_the_urdf(case1):
    """The hand-written model of Tables 1-2 agrees with the robot (FK, zero-momentum base).

    Also its base velocity carries zero momentum by the per-body sum.
    """
    robot = case1.robot
    rng = np.random.default_rng(2)
    for _ in range(20):
        pose = rng.uniform(-1.0, 1.0, 3)
        theta = rng.uniform(robot.lower_limits, robot.upper_limits)
        rates = rng.normal(size=2)
        q = robot.configuration(pose, theta)
        assert np.allclose(fk_points(pose, theta), robot.points(q), atol=1e-12)
        vb = base_rate(pose, theta, rates)
        v = robot.velocity(q, rates, vb)
        assert np.allclose(vb, robot.base_velocity_world(q, robot.velocity(q, rates)), atol=1e-12)
        lin, ang = momentum_independent(robot, q, v)
        assert np.max(np.abs(np.concatenate([lin, ang]))) < 1e-12


# ---------------------------------------------------------------------- tree structure
def test_tree_structure(case1, small):
    """Parents precede children; cost is the joint path length; EE is the FK of q; in limits."""
    tree = small.tree
    robot = case1.robot
    n = len(tree)
    assert n == 2000
    assert tree.parent[0] == -1
    assert np.all(tree.parent[1:] >= 0)
    assert np.all(tree.parent[1:] < np.arange(1, n))
    assert np.array_equal(tree.q[0], case1.initial.q)
    assert np.array_equal(tree.joints, tree.q[:, robot.nbq :])
    assert np.allclose(np.hypot(tree.q[:, 2], tree.q[:, 3]), 1.0, atol=1e-12)
    # Edge lengths at most the step, cost their sum from the root.
    edges = np.linalg.norm(tree.joints[1:] - tree.joints[tree.parent[1:]], axis=1)
    assert np.all(edges > 0.0)
    assert np.all(edges <= RRTOptions().step * (1 + 1e-12))
    assert tree.cost[0] == 0.0
    assert np.allclose(tree.cost[1:], tree.cost[tree.parent[1:]] + edges, rtol=0, atol=1e-12)
    for i in (1, 57, 999, n - 1):
        path = tree.path(i)
        assert path[0] == 0
        assert path[-1] == i
        length = np.sum(np.linalg.norm(np.diff(tree.joints[path], axis=0), axis=1))
        assert tree.cost[i] == pytest.approx(length, rel=1e-12)
    # End effectors by hand from the stored configurations.
    ee = fk_points(poses_of(robot, tree.q), tree.joints)[:, -1]
    assert np.allclose(tree.ee, ee, atol=1e-12)
    lo, hi = robot.lower_limits, robot.upper_limits
    assert np.all((tree.joints >= lo) & (tree.joints <= hi))
    assert all(robot.within_limits(th) for th in tree.joints[::50])
    assert tree.samples >= n - 1
    assert tree.samples == (n - 1) + tree.rejected


def test_tree_base_poses_follow_zero_momentum(case1, small):
    """Each vertex's base pose equals the zero-momentum relation integrated from the root.

    RK4 in (x, y, ψ) with 8 sub-steps per edge (edges <= 0.05 rad) along the tree path.
    Measured: the largest difference over the 2000 vertices (depth up to ~165 edges) is
    2.6e-12 m in x, y and 5.7e-11 rad in ψ, and it does not change with 4 or 32 sub-steps
    (both integrators converged). Bound: 1e-8, still 1000x tighter than a wrong reaction map
    (e.g. a sign or frame error gives differences of order 0.01-0.1).
    """
    tree = small.tree
    robot = case1.robot
    stored = poses_of(robot, tree.q)
    mine = integrate_tree(tree, stored[0], 8)
    err = mine - stored
    err[:, 2] = wrap(err[:, 2])
    assert np.max(np.abs(err)) < 1e-8
    # The base really moves: the check is not trivially satisfied.
    assert np.max(np.abs(wrap(stored[:, 2] - stored[0, 2]))) > 0.05


@settings(max_examples=3, deadline=None, derandomize=True)
@given(seed=st.integers(min_value=1, max_value=2**31 - 1))
def test_every_edge_is_collision_free(case1, seed):
    """Every edge of a small tree (400 vertices, any seed) is clear at 32 points per edge.

    Re-propagated with RK4 in (x, y, ψ) from the root (not the library's RKMK), links from the
    hand-written FK, each link segment tested against each enlarged rectangle with the exact
    slab test, joints within limits at every point.
    """
    p = make_planner("rrt", case1, vertices=400, seed=seed)
    tree = p.build()
    audit = SegmentAudit(case1)
    integrate_tree(tree, poses_of(case1.robot, tree.q[:1])[0], 32, audit)
    assert audit.points >= 32 * (len(tree) - 1)
    assert audit.hits == 0
    assert audit.limit_violations == 0
    assert audit.slab_tests > 0  # the arm did come near the obstacles


def test_edge_audit_catches_collisions(case1):
    """The audit above can fail: a tree grown without obstacles, checked against case 1's.

    Same robot and initial state, no obstacles: some of its edges cross the enlarged
    rectangles of case 1, and the audit must count them.
    """
    free = Scenario(robot=case1.robot, initial=case1.initial, obstacles=[], safe_zone=0.04)
    tree = make_planner("rrt", free, vertices=400, seed=1).build()
    audit = SegmentAudit(case1)
    integrate_tree(tree, poses_of(case1.robot, tree.q[:1])[0], 8, audit)
    assert audit.hits > 0
    # And the vertices themselves: some touch an enlarged obstacle by Coal's distances too.
    assert any(case1.checker.in_collision(q) for q in tree.q)


def test_same_seed_same_tree_other_seed_other_tree(case1):
    """Growth is deterministic in the seed: equal arrays for equal seeds, not for others."""
    a = make_planner("rrt", case1, vertices=300, seed=7).build()
    b = make_planner("rrt", case1, vertices=300, seed=7).build()
    c = make_planner("rrt", case1, vertices=300, seed=8).build()
    for name in ("joints", "q", "parent", "ee", "cost"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert (a.samples, a.rejected, a.seed) == (b.samples, b.rejected, b.seed)
    assert not np.array_equal(a.joints[1:], c.joints[1:])
    assert c.seed == 8


def test_tree_save_load_round_trip(small, tmp_path):
    """save/load keeps every array bit for bit and the statistics; a bad file is an error."""
    tree = small.tree
    path = tree.save(tmp_path / "tree.npz")
    back = RRTTree.load(path)
    for name in ("joints", "q", "parent", "ee", "cost"):
        assert np.array_equal(getattr(back, name), getattr(tree, name))
        assert getattr(back, name).dtype == getattr(tree, name).dtype
    assert (back.samples, back.rejected, back.seed) == (tree.samples, tree.rejected, tree.seed)
    assert back.build_time_s == tree.build_time_s
    # A name without .npz is written as given.
    other = tree.save(tmp_path / "tree.bin")
    assert other.name == "tree.bin"
    assert np.array_equal(RRTTree.load(other).q, tree.q)
    bad = tmp_path / "bad.npz"
    bad.write_text("not a tree")
    with pytest.raises(TrajectoryError):
        RRTTree.load(bad)


# ---------------------------------------------------------------------- case 1
def test_case1_success(case1, case1_plan):
    """Case 1, P_T = [1, -0.25]: success with 15 000 vertices (seed 0), final error < ε.

    The nearest vertex (14288, 2.48 mm away) lies within the 7 mm connect radius but not within
    the 2 mm tolerance: resolved-rate steps join it to the target. Measured: final θ ≈ (0.125,
    -1.840) rad, ψ ≈ 0.272 rad (the paper's RRT: 0.114, -1.84, 0.281).
    """
    p, r = case1_plan
    tree = p.tree
    assert r.status is Status.SUCCESS
    assert len(tree) == CASE1_VERTICES
    err = np.linalg.norm(tree.ee - TARGET, axis=1)
    i = r.extras["vertex"]
    assert err[i] <= p.options.connect_radius
    assert err[i] < np.sort(err)[8] + 1e-15  # one of the 8 nearest candidates
    assert np.linalg.norm(r.final_ee - TARGET) < p.options.tolerance
    path = tree.path(i)
    traj = r.trajectory
    assert np.array_equal(traj.q[: len(path)], tree.q[path])
    assert len(traj) == len(path) + r.extras["connect_steps"]
    assert r.extras["connected"] == (r.extras["connect_steps"] > 0)
    assert r.steps == len(traj) - 1
    # The recorded end effector is the forward kinematics of each state.
    for q, ee in zip(traj.q, traj.ee, strict=True):
        np.testing.assert_allclose(case1.robot.ee_position(q), ee, atol=1e-12)
    # Near the paper's RRT end state (a different random tree: loose bounds).
    theta1, theta2 = r.final_joints
    assert abs(theta1 - 0.114) < 0.05
    assert abs(theta2 - (-1.84)) < 0.05
    assert abs(r.final_base[2] - 0.281) < 0.05


def test_pure_lookup_with_zero_connect_radius(case1, case1_plan):
    """connect_radius = 0 is the paper's lookup: only a vertex within tolerance succeeds."""
    p, _ = case1_plan
    pure = make_planner("rrt", case1, vertices=CASE1_VERTICES, connect_radius=0.0)
    pure.use_tree(p.tree)
    err = float(np.min(np.linalg.norm(p.tree.ee - TARGET, axis=1)))
    assert err > pure.options.tolerance  # this tree has no vertex within 2 mm
    assert pure.plan(TARGET).status is Status.NO_VERTEX
    loose = make_planner("rrt", case1, connect_radius=0.0, tolerance=0.003)
    loose.use_tree(p.tree)
    r = loose.plan(TARGET)
    assert r.status is Status.SUCCESS
    assert np.allclose(r.final_ee, p.tree.ee[r.extras["vertex"]])


def test_case1_path_collision_free_fine(case1, case1_plan):
    """The returned path, re-propagated with 64 RK4 points per edge, is clear and in limits.

    The path is the tree edges and the final connection; its base poses match within 1e-8
    (measured ~1e-11).
    """
    _, r = case1_plan
    robot = case1.robot
    traj = r.trajectory
    audit = SegmentAudit(case1)
    pose = poses_of(robot, traj.q[:1])
    stored = poses_of(robot, traj.q)
    for k in range(len(traj) - 1):
        pose = integrate_edges(pose, traj.joints[k : k + 1], traj.joints[k + 1 : k + 2], 64, audit)
        err = pose[0] - stored[k + 1]
        err[2] = wrap(err[2])
        assert np.max(np.abs(err)) < 1e-8
    assert audit.hits == 0
    assert audit.limit_violations == 0
    assert audit.slab_tests > 0
    for q in traj.q:
        assert robot.within_limits(robot.joints_of(q))


def _quintic(tau: float) -> tuple[float, float, float]:
    """s, ds/dτ, d²s/dτ² of the rest-to-rest law s = 10τ³ - 15τ⁴ + 6τ⁵."""
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


def replay(
    robot: FreeFloatingRobot,
    q0: np.ndarray,
    waypoints: np.ndarray,
    t_edge: float,
    dt: float,
    kp: float,
    kd: float,
):
    """Drive the free-floating dynamics along straight joint edges, rest to rest.

    Per edge θ_d(t) = θ_a + s(t/T) Δθ. Each dt the joint acceleration
    a = θ̈_d(t + dt/2) + kp (θ_d - θ) + kd (θ̇_d - θ̇) is turned into torques by inverse
    dynamics with zero base wrench, M [a_b; a] + h = [0; u], and held over dt in
    ``robot.rk4_step``. Returns the configuration at each waypoint and the final state.
    """
    model = robot.model
    data = model.createData()
    nb, nbq = robot.nb, robot.nbq
    q = np.array(q0, dtype=float)
    v = np.zeros(robot.nv)
    n = round(t_edge / dt)
    at_waypoints = [q.copy()]
    zeros = np.zeros(robot.nv)
    for a, b in itertools.pairwise(waypoints):
        d = b - a
        for j in range(n):
            s, ds, _ = _quintic(j / n)
            _, _, dds_mid = _quintic((j + 0.5) / n)
            th_d, thd_d = a + s * d, (ds / t_edge) * d
            acc = (dds_mid / t_edge**2) * d + kp * (th_d - q[nbq:]) + kd * (thd_d - v[nb:])
            mass = pin.crba(model, data, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            h = pin.rnea(model, data, q, v, zeros)
            a_b = np.linalg.solve(mass[:nb, :nb], -h[:nb] - mass[:nb, nb:] @ acc)
            u = mass[nb:, :nb] @ a_b + mass[nb:, nb:] @ acc + h[nb:]
            q, v = robot.rk4_step(q, v, u, dt)
        at_waypoints.append(q.copy())
    return np.array(at_waypoints), q, v


def test_case1_path_replayed_through_the_dynamics(case1, case1_plan):
    """Executing the path with torques from free-floating inverse dynamics lands on the tree.

    Each edge is run in T = 0.2 s with a quintic rest-to-rest law (peak ~0.5 rad/s), dt =
    2 ms, PD feedback kp = 400, kd = 40 on the joints; RK4 of the full dynamics (ABA, zero
    base wrench) from the root at rest. The base moves only through momentum conservation, so
    it reaching the tree's base poses checks the tree's zero-momentum propagation. Measured:
    largest joint or base-pose error at the 33 waypoints 2.1e-6 m/rad, final EE error 8.5e-8 m
    (the zero-order hold of the torque, first order in dt: 1.0e-6 at dt = 1 ms). Bounds:
    2e-5 m/rad and 1e-5 m. A base pose off by the error of a single coarse RKMK step over a
    whole 0.05 rad edge would already be ~1e-5 off per edge.
    """
    _, r = case1_plan
    robot = case1.robot
    traj = r.trajectory
    at_wp, q_end, v_end = replay(robot, traj.q[0], traj.joints, 0.2, 0.002, 400.0, 40.0)
    got = poses_of(robot, at_wp)
    want = poses_of(robot, traj.q)
    err = got - want
    err[:, 2] = wrap(err[:, 2])
    assert np.max(np.abs(err)) < 2e-5
    assert np.max(np.abs(at_wp[:, robot.nbq :] - traj.joints)) < 2e-5
    assert np.linalg.norm(robot.ee_position(q_end) - r.final_ee) < 1e-5
    pose_end, joints_end = robot.split(q_end)
    pose_tree, joints_tree = robot.split(traj.q[-1])
    assert np.max(np.abs(wrap(pose_end - pose_tree))) < 2e-5
    assert np.max(np.abs(joints_end - joints_tree)) < 2e-5
    # Near rest at the end and the satellite has turned (the base did move).
    assert np.max(np.abs(v_end)) < 1e-3
    assert abs(wrap(pose_end[2] - want[0, 2])) > 0.1


# ---------------------------------------------------------------------- queries
def test_target_inside_an_obstacle(case1, small):
    """A target in an enlarged obstacle is target_in_obstacle, with no trajectory."""
    r = small.plan([0.9, -0.215])
    assert r.status is Status.TARGET_IN_OBSTACLE
    assert r.trajectory is None
    r = small.plan([0.9 + 0.03 + 0.015, -0.215])  # in the safe zone of Γ1 only
    assert r.status is Status.TARGET_IN_OBSTACLE
    assert "safe zone" in r.message


def test_target_far_from_every_vertex(case1, small):
    """P_T = [1, -0.25] is reachable but 0.126 m from the 2000-vertex tree: no_vertex.

    The result still carries the path to the nearest vertex (found here by brute force).
    """
    tree = small.tree
    err = np.linalg.norm(tree.ee - TARGET, axis=1)
    i = int(np.argmin(err))
    assert err[i] > 0.05
    r = small.plan(TARGET)
    assert r.status is Status.NO_VERTEX
    assert not r.success
    assert "no vertex within" in r.message
    assert r.extras["vertex"] == i
    assert r.extras["vertex_error_m"] == pytest.approx(err[i])
    assert r.trajectory is not None
    assert np.allclose(r.final_ee, tree.ee[i])
    assert np.array_equal(r.trajectory.q, tree.q[tree.path(i)])


def test_target_at_a_vertex_succeeds(case1, small):
    """A target at some vertex's end effector is reached through that vertex."""
    tree = small.tree
    boxes = enlarged_boxes(case1)
    k = next(
        j for j in range(len(tree) - 1, 0, -1) if not any(b.contains(tree.ee[j]) for b in boxes)
    )
    r = small.plan(tree.ee[k] + np.array([0.001, 0.0]))
    assert r.status is Status.SUCCESS
    assert np.linalg.norm(r.final_ee - (tree.ee[k] + [0.001, 0.0])) <= 0.001 + 1e-12


def test_unreachable_target(small):
    """[3, 0] m is beyond the arm's reach from the fixed CoM: unreachable, no trajectory."""
    r = small.plan([3.0, 0.0])
    assert r.status is Status.UNREACHABLE
    assert r.trajectory is None


def test_one_tree_answers_several_targets(case1):
    """The tree is grown once: the same object answers later targets."""
    p = make_planner("rrt", case1, vertices=1500, seed=3)
    assert p.tree is None
    first = p.plan(TARGET)
    tree = p.tree
    assert tree is not None
    second = p.plan([1.2, 0.1])
    third = p.plan([0.8, 0.3])
    assert p.tree is tree
    assert p.build() is tree
    for r in (first, second, third):
        assert r.extras["tree_vertices"] == 1500
        assert r.extras["tree_build_time_s"] == tree.build_time_s
    assert first.planning_time_s >= tree.build_time_s
    assert second.extras["tree_vertices"] == third.extras["tree_vertices"] == len(tree)


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"vertices": 0}, "vertices"),
        ({"vertices": 1}, "vertices"),
        ({"tolerance": -0.001}, "tolerance"),
        ({"step": 0.0}, "step"),
        ({"step": -0.05}, "step"),
        ({"resolution": 0.0}, "resolution"),
        ({"max_bisections": -1}, "max_bisections"),
        ({"max_samples": -1}, "max_samples"),
        ({"t_f": 0.0}, "t_f"),
        ({"seed": 1.5}, "seed"),
        ({"nosuch": 3}, "unknown option"),
        ({"goal_bias": 1.5}, "goal_bias"),
        ({"goal_bias": -0.1}, "goal_bias"),
        ({"goal_step": 0.0}, "goal_step"),
    ],
)
def test_bad_options_raise(case1, overrides, match):
    """Out-of-range, wrongly typed or unknown options raise PlanningInputError naming them."""
    with pytest.raises(PlanningInputError, match=match):
        make_planner("rrt", case1, **overrides)


def test_use_tree_checks_the_initial_state(case1, small):
    """A tree of another initial state is refused; one of the same state is used as is."""
    robot = case1.robot
    other = Scenario(
        robot=robot,
        initial=robot.state([0.0, 0.0, 0.0], [1.14, -2.28]),
        obstacles=case1.obstacles,
        safe_zone=case1.safe_zone,
    )
    with pytest.raises(PlanningInputError, match="initial state"):
        make_planner("rrt", other).use_tree(small.tree)
    moved = Scenario(
        robot=robot,
        initial=robot.state([0.1, 0.0, 0.0], robot.joints_of(case1.initial.q)),
        obstacles=[],
    )
    with pytest.raises(PlanningInputError):
        make_planner("rrt", moved).use_tree(small.tree)
    same = make_planner("rrt", case1, vertices=2)
    same.use_tree(small.tree)
    assert same.tree is small.tree
    r = same.plan([1.2, 0.1])
    assert r.extras["tree_vertices"] == len(small.tree)


def test_path_index_out_of_range(small):
    """Vertex indices outside 0..N-1 raise PlanningInputError."""
    with pytest.raises(PlanningInputError):
        small.tree.path(len(small.tree))
    with pytest.raises(PlanningInputError):
        small.tree.path(-1)


# ---------------------------------------------------------------------- path_trajectory
def test_path_trajectory(case1, small):
    """Times rise by the edge lengths, rates are the edge slopes, base velocity at zero momentum.

    At 1 rad/s along the joint path: t_k = joint-path length to vertex k, θ̇_k = (θ_k+1 -
    θ_k) / (t_k+1 - t_k) (unit joint-space speed), zero at the end; the base velocity equals
    the hand model's zero-momentum one and the per-body momentum sum vanishes.
    """
    tree = small.tree
    robot = case1.robot
    i = int(np.argmax(depths(tree.parent)))
    path = tree.path(i)
    traj = small.path_trajectory(i)
    assert len(traj) == len(path) > 10
    assert traj.t[0] == 0.0
    assert np.all(np.diff(traj.t) > 0.0)
    steps = np.linalg.norm(np.diff(tree.joints[path], axis=0), axis=1)
    assert np.allclose(np.diff(traj.t), steps, rtol=1e-12)
    assert traj.t[-1] == pytest.approx(tree.cost[i])
    fd = np.diff(traj.joints, axis=0) / np.diff(traj.t)[:, None]
    assert np.allclose(traj.joint_rates[:-1], fd, rtol=1e-9, atol=1e-12)
    assert np.allclose(np.linalg.norm(traj.joint_rates[:-1], axis=1), 1.0)
    assert np.all(traj.joint_rates[-1] == 0.0)
    assert np.array_equal(traj.q, tree.q[path])
    assert np.array_equal(traj.ee, tree.ee[path])
    for q, v in zip(traj.q, traj.v, strict=True):
        pose, theta = poses_of(robot, q[None])[0], robot.joints_of(q)
        vb = robot.base_velocity_world(q, v)
        assert np.allclose(vb, base_rate(pose, theta, v[robot.nb :]), atol=1e-12)
        lin, ang = momentum_independent(robot, q, v)
        assert np.max(np.abs(np.concatenate([lin, ang]))) < 1e-12
        m = robot.momentum(q, v)
        assert np.max(np.abs(np.concatenate([m.linear, m.angular]))) < 1e-12
    # The root alone.
    root = small.path_trajectory(0)
    assert len(root) == 1
    assert np.array_equal(root.q[0], case1.initial.q)
    assert np.all(root.v == 0.0)


def test_use_tree_rejects_tree_of_other_obstacles(tmp_path):
    """A saved tree carries a fingerprint: a tree of another obstacle set is refused."""
    import dataclasses

    sc = load_scenario("case1")
    planner = make_planner("rrt", sc, vertices=200)
    tree = planner.build()
    path = tree.save(tmp_path / "tree.npz")
    loaded = RRTTree.load(path)
    assert loaded.fingerprint == tree.fingerprint != ""
    make_planner("rrt", sc, vertices=200).use_tree(loaded)  # same problem: accepted
    moved = dataclasses.replace(sc, obstacles=sc.obstacles[:2])
    with pytest.raises(PlanningInputError, match="obstacle set"):
        make_planner("rrt", moved, vertices=200).use_tree(loaded)
    make_planner("rrt", sc, seed=1).use_tree(loaded)  # growth options do not matter


# ---------------------------------------------------------------------- the compiled kernel
@pytest.mark.parametrize(("name", "vertices"), [("case1", 1500), ("spatial_demo", 400)])
def test_tree_equals_the_reference_growth(name, vertices):
    """The compiled edge kernel grows the tree of the reference growth (tests/rrt_reference.py).

    Same seed: the same samples and rejections, and parents, joint positions, costs and base
    poses bitwise (both propagate the base with the one compiled RKMK step of
    ``ovf_pin.model._propagation_kernel``). End effectors are bitwise in the plane; on the
    free-flyer demo they are within 1e-15 m (measured: 2.2e-16 m, in 64 of 1 200
    coordinates): the kernel's own forward kinematics of the link end points
    (``_rrt_kernel.link_points``, Rodrigues) rounds differently from Pinocchio's placements,
    which the reference reads.
    """
    from rrt_reference import grow_reference

    sc = load_scenario(name)
    planner = make_planner("rrt", sc, vertices=vertices, seed=5)
    tree = planner.build()
    ref = grow_reference(sc, planner.options)
    assert (ref["samples"], ref["rejected"]) == (tree.samples, tree.rejected)
    assert tree.rejected > 0  # some edges were rejected: the certificate was exercised
    assert np.array_equal(ref["parent"], tree.parent)
    assert np.array_equal(ref["joints"], tree.joints)
    assert np.array_equal(ref["cost"], tree.cost)
    assert np.array_equal(ref["q"], tree.q)
    if sc.robot.dim == 2:
        assert np.array_equal(ref["ee"], tree.ee)
    else:
        assert np.max(np.abs(ref["ee"] - tree.ee)) <= 1e-15


@pytest.mark.parametrize("base", [pin.JointModelPlanar, pin.JointModelFreeFlyer])
def test_right_jacobian_series_matches_pinocchio(base):
    """Jr(Ω) by its series equals pin.dIntegrate (ARG1); the Bernoulli series inverts it.

    Pinocchio's closed form is checked where it is accurate (|Ω| >= 0.1: 1e-12); near
    |Ω| ~ 1e-3 it loses up to ~1e-9 on SE(3) (measured 1.6e-9) to cancellation, so there the
    two series are checked against each other (Jr Jr^-1 v = v within 1e-13).
    """
    from ovf_pin.planners import _rrt_kernel as kernel

    model = pin.Model()
    model.addJoint(0, base(), pin.SE3.Identity(), "base")
    nb = model.nv
    rng = np.random.default_rng(4)
    for scale in (1e-6, 1e-3, 0.1, 0.9, 2.5):
        for _ in range(10):
            omega = rng.normal(size=nb) * scale
            vel = rng.normal(size=nb)
            q = pin.integrate(model, pin.neutral(model), rng.normal(size=nb))
            jr = kernel.right_jacobian(omega)
            x = kernel.dexpinv(omega, vel, kernel._BERNOULLI)
            assert np.max(np.abs(jr @ x - vel)) < 1e-13
            if scale >= 0.1:
                ref = pin.dIntegrate(model, q, omega, pin.ArgumentPosition.ARG1)
                assert np.max(np.abs(jr - ref)) < 1e-12


# ---------------------------------------------------------------------- goal-biased RRT
SIX_DOF_URDF = Path(__file__).parent / "data" / "spatial_6dof.urdf"


def assert_path_clear_at_zero_momentum(scenario: Scenario, traj) -> None:
    """Every state: links clear of the enlarged boxes, joints in limits, zero momentum.

    Slab test for the links, per-body momentum sum for the velocity.
    """
    robot = scenario.robot
    boxes = enlarged_boxes(scenario)
    for q, v in zip(traj.q, traj.v, strict=True):
        assert links_clear(robot, boxes, q)
        assert robot.within_limits(robot.joints_of(q))
        lin, ang = momentum_independent(robot, q, v)
        assert np.max(np.abs(np.concatenate([lin, ang]))) < 1e-10


def test_goal_biased_rrt_reaches_the_spatial_target_with_few_vertices():
    """Goal bias reaches spatial_demo's default target in far fewer vertices than plain RRT.

    The paper's RRT has no vertex within 2 mm of it among 2000 (measured: goal-biased 11
    vertices vs. none; with 20 000 vertices the nearest is still 33 mm away).

    Both with connect_radius = 0 (pure lookup). The goal-biased path ends within the
    tolerance and is clear and at zero momentum at every state.
    """
    sc = load_scenario("spatial_demo")
    target = sc.default_target
    goal = make_planner("rrt", sc, vertices=2000, goal_bias=0.1, connect_radius=0.0)
    r = goal.plan(target)
    assert r.status is Status.SUCCESS
    assert len(goal.tree) < 100
    assert np.linalg.norm(r.final_ee - target) <= goal.options.tolerance
    assert_path_clear_at_zero_momentum(sc, r.trajectory)
    plain = make_planner("rrt", sc, vertices=2000, connect_radius=0.0)
    assert plain.plan(target).status is Status.NO_VERTEX
    assert np.min(np.linalg.norm(plain.tree.ee - target, axis=1)) > 0.01


def test_goal_biased_tree_is_grown_per_target(tmp_path):
    """A goal-biased tree belongs to its target: regrown for another, reused for the same.

    Its fingerprint differs from the plain tree's, and a plain planner refuses it.
    """
    sc = load_scenario("spatial_demo")
    target = sc.default_target
    p = make_planner("rrt", sc, vertices=2000, goal_bias=0.1)
    p.plan(target)
    first = p.tree
    assert first.fingerprint != p.fingerprint()
    assert first.fingerprint == p.fingerprint(target)
    p.plan(target)
    assert p.tree is first
    other = target + np.array([0.0, -0.1, 0.05])
    assert p.plan(other).status is Status.SUCCESS
    assert p.tree is not first
    loaded = RRTTree.load(first.save(tmp_path / "goal.npz"))
    with pytest.raises(PlanningInputError):
        make_planner("rrt", sc).use_tree(loaded)


def test_goal_biased_rrt_on_a_six_joint_free_flyer():
    """Goal-biased RRT on a 6-joint arm on a free-flying base (nq = 13 != nv = 12).

    tests/data/spatial_6dof.urdf: a target 0.18 m away is reached in a few dozen vertices
    with a clear, zero-momentum path (measured: 14 vertices); the base moves.
    """
    sc0 = load_scenario("spatial_demo")
    robot = FreeFloatingRobot(SIX_DOF_URDF, base="free_flyer", ee_frame="tool")
    assert (robot.nq, robot.nv, robot.n_joints) == (13, 12, 6)
    initial = robot.state([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.4, -1.2, 0.0, 0.3, 0.0])
    sc = Scenario(robot=robot, initial=initial, obstacles=sc0.obstacles, safe_zone=0.04)
    target = robot.ee_position(initial.q) + np.array([-0.1, -0.15, 0.0])
    p = make_planner("rrt", sc, vertices=2000, goal_bias=0.1, connect_radius=0.0)
    r = p.plan(target)
    assert r.status is Status.SUCCESS
    assert len(p.tree) < 200
    assert np.linalg.norm(r.final_ee - target) <= p.options.tolerance
    assert_path_clear_at_zero_momentum(sc, r.trajectory)
    assert np.linalg.norm(r.trajectory.q[-1, :3] - initial.q[:3]) > 1e-4


def test_goal_biased_map_grows_one_tree_per_target_and_no_shared_tree(tmp_path):
    """A goal-biased RRT map plans each target with its own tree, as ``plan()`` does.

    No target-free tree is grown or stored for it (it would not be used), and every row
    is the one-target planner's result.
    """
    from ovf_pin.backends import LocalBackend
    from ovf_pin.scenario import TargetGrid
    from ovf_pin.study import read_results, run_map

    sc = load_scenario("spatial_demo")
    t = np.asarray(sc.default_target, dtype=float)
    lo, hi = t - np.array([0.05, 0.1, 0.01]), t + np.array([0.05, 0.0, 0.01])
    grid = TargetGrid(tuple(lo), tuple(hi), (2, 1, 1))
    options = {"vertices": 1500, "goal_bias": 0.1, "connect_radius": 0.0}
    summary = run_map(
        sc, "rrt", tmp_path, grid=grid, backend=LocalBackend(1), overrides=options,
        progress=False, plot=False,
    )  # fmt: skip
    assert not (tmp_path / "tree.npz").exists()
    assert summary["tree"] == "one goal-biased tree per target"
    rows = read_results(tmp_path / "results.csv")
    planner = make_planner("rrt", sc, **options)
    for index, point in enumerate(grid.points()):
        want = planner.plan(np.asarray(point))
        assert rows[index]["status"] == want.status.value
        assert int(rows[index]["steps"]) == want.steps
