"""Tests of the OVF planner: the pieces of eqs. (24)-(32) and the paper's case 1."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from oracles import links_clear, momentum_drift, momentum_independent

from ovf_pin import Box, FreeFloatingRobot, Scenario
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import Status, make_planner
from ovf_pin.planners.ovf import (
    OVFOptions,
    attraction_blocked,
    attractive_force,
    cross3,
    firas,
    firas_gradient,
    gamma_set,
    gamma_sets,
    perpendicular,
    repulsive_direction,
    rotation_axes,
)
from ovf_pin.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]

PAPER_FINAL = {"theta1": 0.133, "theta2": -1.85, "psi": 0.268}  # Section 4.3 [rad]
TARGET = np.array([1.0, -0.25])  # [m]


@pytest.fixture(scope="module")
def case1() -> Scenario:
    return load_scenario("case1")


@pytest.fixture(scope="module")
def case1_result(case1):
    return make_planner("ovf", case1).plan(TARGET)


# ---------------------------------------------------------------------- eq. (29)
def test_gamma_order_matches_eq29_and_binary_counting():
    """Eq. (29) enumerates the γ sets as binary counting of z - 1 with -1 for a 0 bit."""
    for m in range(1, 7):
        sets = gamma_sets(m)
        assert len(sets) == 2**m
        assert len(set(sets)) == 2**m
        for z, gammas in enumerate(sets, start=1):
            expected = tuple(1 if (z - 1) >> (i - 1) & 1 else -1 for i in range(1, m + 1))
            assert gammas == expected
            # The formula of eq. (29) itself, evaluated with floats as the paper writes it.
            direct = tuple(
                int((-1) ** math.floor((z + 2 ** (i - 1) - 1) / 2 ** (i - 1)))
                for i in range(1, m + 1)
            )
            assert gammas == direct


def test_gamma_first_and_seventh_sets():
    """z = 1 is (-1, -1, -1) and z = 7 is (-1, 1, 1), the set the paper names for case 1."""
    assert gamma_set(1, 3) == (-1, -1, -1)
    assert gamma_set(7, 3) == (-1, 1, 1)
    with pytest.raises(PlanningInputError):
        gamma_set(9, 3)


# ---------------------------------------------------------------------- eq. (24)
def test_attraction_switch_eq24():
    """F_A is zero exactly when an obstacle is within d_a of the arm and blocks P_ee -> P_T."""
    d_a = 0.1
    assert attraction_blocked([0.05], [True], d_a)
    assert attraction_blocked([0.1], [True], d_a)  # d_i <= d_a
    assert not attraction_blocked([0.05], [False], d_a)  # near but not blocking
    assert not attraction_blocked([0.2], [True], d_a)  # blocking but far
    # One near blocker among others is enough; near and blocking must be the same obstacle.
    assert attraction_blocked([0.5, 0.05], [False, True], d_a)
    assert not attraction_blocked([0.05, 0.5], [False, True], d_a)


def test_attractive_force_value():
    """F_A = g_A1 (e^(-g_A2 |e|) + g_A3) ê off the switch, zero on it."""
    e = np.array([0.03, -0.04])  # |e| = 0.05 m
    f = attractive_force(e, False, 10.0, 70.0, 1.0)
    expected_mag = 10.0 * (math.exp(-70.0 * 0.05) + 1.0)
    assert np.linalg.norm(f) == pytest.approx(expected_mag, rel=1e-12)
    assert np.allclose(f / np.linalg.norm(f), e / 0.05)
    assert np.all(np.array(attractive_force(e, True, 10.0, 70.0, 1.0)) == 0.0)


# ---------------------------------------------------------------------- eqs. (25)-(26)
def _box_distance(p: np.ndarray, half: np.ndarray) -> tuple[float, np.ndarray]:
    """Distance from p (outside) to an axis-aligned box at the origin, and the closest point."""
    closest = np.clip(p, -half, half)
    return float(np.linalg.norm(p - closest)), closest


def test_firas_value():
    """U = g_P/2 (1/d - 1/d_0)^2 inside the range, 0 outside and at d <= 0."""
    assert firas(0.02, 0.005, 10.0) == pytest.approx(0.0025 * (50.0 - 0.1) ** 2, rel=1e-12)
    assert firas(10.0, 0.005, 10.0) == 0.0
    assert firas(12.0, 0.005, 10.0) == 0.0
    assert firas(0.0, 0.005, 10.0) == 0.0
    assert firas(-0.01, 0.005, 10.0) == 0.0


@pytest.mark.parametrize("p", [[0.2, 0.05], [-0.13, 0.3], [0.25, -0.2], [0.0, -0.16], [0.4, 0.4]])
def test_firas_gradient_matches_finite_differences(p):
    """∇U from firas_gradient equals central differences of U(d(p)) around a box."""
    half = np.array([0.05, 0.12])
    g_p, d_0 = 0.005, 1.0
    p = np.array(p, dtype=float)
    _, p_d = _box_distance(p, half)
    grad = firas_gradient(p, p_d, g_p, d_0)
    h = 1e-6
    fd = np.zeros(2)
    for k in range(2):
        dp = np.zeros(2)
        dp[k] = h
        up = firas(_box_distance(p + dp, half)[0], g_p, d_0)
        um = firas(_box_distance(p - dp, half)[0], g_p, d_0)
        fd[k] = (up - um) / (2 * h)
    assert np.allclose(grad, fd, rtol=1e-5, atol=1e-9)
    # η̂ = -∇U/|∇U| points from the obstacle to the point.
    eta = -grad / np.linalg.norm(grad)
    assert np.allclose(eta, (p - p_d) / np.linalg.norm(p - p_d))


# ---------------------------------------------------------------------- eqs. (27)-(30)
@pytest.mark.parametrize("angle", [0.0, 0.7, 2.5, -1.9])
def test_zeta_is_eta_turned_by_gamma_quarter_turn(angle):
    """ζ = T(γπ/2) η: unit, perpendicular, counter-clockwise for γ = 1, clockwise for -1."""
    eta = np.array([math.cos(angle), math.sin(angle)])
    for gamma in (1, -1):
        zeta = perpendicular(eta, gamma)
        rot = np.array(
            [
                [math.cos(gamma * math.pi / 2), -math.sin(gamma * math.pi / 2)],
                [math.sin(gamma * math.pi / 2), math.cos(gamma * math.pi / 2)],
            ]
        )
        assert np.allclose(zeta, rot @ eta, atol=1e-15)
        assert eta[0] * zeta[1] - eta[1] * zeta[0] == pytest.approx(gamma)


def test_repulsive_direction_both_branches_eq30():
    """v̂ = unit(η + g_h ζ) when not blocking; the arctan weight flips sign at d = d_v."""
    eta = np.array([0.0, 1.0])
    zeta = np.array(perpendicular(eta, 1))
    g_h, g_w, d_v = 2.0, 1.0e4, 0.02
    v = repulsive_direction(eta, zeta, 0.05, False, g_h, g_w, d_v)
    expected = (eta + g_h * zeta) / np.linalg.norm(eta + g_h * zeta)
    assert np.allclose(v, expected)
    # Blocking, at d = d_v: the η term vanishes, motion is purely tangential.
    assert np.allclose(repulsive_direction(eta, zeta, d_v, True, g_h, g_w, d_v), zeta)
    # Blocking, far outside d_v: weight -> -1, pulled towards the obstacle.
    far = repulsive_direction(eta, zeta, 0.5, True, g_h, g_w, d_v)
    w = -math.atan(g_w * (0.5 - d_v)) / (0.5 * math.pi)
    assert w < -0.99
    assert np.allclose(far, (w * eta + g_h * zeta) / np.linalg.norm(w * eta + g_h * zeta))
    assert np.dot(far, eta) < 0.0
    # Blocking, inside d_v: weight -> +1, pushed away.
    near = repulsive_direction(eta, zeta, 0.0, True, g_h, g_w, d_v)
    assert np.dot(near, eta) > 0.0


# ---------------------------------------------------------------------- case 1


def test_case1_reproduces_paper(case1_result):
    """Case 1, P_T = [1, -0.25]: success within ε, final θ1, θ2, ψ within 0.015 rad of the paper."""
    r = case1_result
    assert r.status is Status.SUCCESS
    assert np.linalg.norm(r.final_ee - TARGET) < 0.002
    theta1, theta2 = r.final_joints
    psi = r.final_base[2]
    assert abs(theta1 - PAPER_FINAL["theta1"]) < 0.015
    assert abs(theta2 - PAPER_FINAL["theta2"]) < 0.015
    assert abs(psi - PAPER_FINAL["psi"]) < 0.015
    # In the order of eq. (29) Algorithm 1 stops at the first set.
    assert r.extras["gamma"] == [-1, -1, -1]
    assert len(r.extras["attempts"]) == 1


@pytest.mark.parametrize("z", range(1, 9))
def test_case1_each_gamma_set(case1, z):
    """Every γ set that succeeds on case 1 ends near the paper's state; failures are named."""
    gammas = gamma_set(z, 3)
    r = make_planner("ovf", case1, gamma=gammas).plan(TARGET)
    if gammas == (-1, 1, 1):  # the set the paper reports
        assert r.success
    if not r.success:
        assert r.status in {Status.COLLISION, Status.MAX_STEPS, Status.JOINT_LIMIT, Status.DIVERGED}
        assert np.linalg.norm(r.final_ee - TARGET) >= 0.002
        return
    assert r.extras["gamma"] == list(gammas)
    assert np.linalg.norm(r.final_ee - TARGET) < 0.002
    end = np.array([*r.final_joints, r.final_base[2]])
    paper = np.array(list(PAPER_FINAL.values()))
    assert np.max(np.abs(end - paper)) < 0.015


def test_case1_trajectory_is_safe_and_within_limits(case1, case1_result):
    """Every state of the plan: links clear of the enlarged obstacles, joints inside limits."""
    traj = case1_result.trajectory
    robot = case1.robot
    for q in traj.q:
        assert links_clear(robot, case1.enlarged_obstacles, q)
        assert robot.within_limits(robot.joints_of(q))
    assert case1_result.min_clearance_m > 0.0
    assert case1_result.min_clearance_m == pytest.approx(
        min(case1.checker.min_clearance(q) for q in traj.q)
    )
    # The recorded end effector is the forward kinematics of the recorded configuration.
    for q, ee in zip(traj.q[::25], traj.ee[::25], strict=True):
        assert np.allclose(robot.ee_position(q), ee, atol=1e-12)


def test_case1_momentum_stays_zero_up_to_rk4_truncation(case1, case1_result):
    """Total momentum along the plan stays ~0: measured 1.9e-4 kg m/s vs ~30 kg m/s on links.

    With g_u = 50 the joint rates reach ~50 rad/s, so RK4 at t_RK = 1 ms truncates at the
    1e-5 relative level. The bound asserted is 1e-4 of the largest link momentum.
    """
    robot = case1.robot
    traj = case1_result.trajectory
    drift, scale = momentum_drift(robot, traj)
    assert np.max(np.abs(traj.joint_rates)) > 10.0  # a real, fast motion
    assert drift < 1e-4 * scale
    com = np.array([robot.center_of_mass(q) for q in traj.q])
    assert np.max(np.abs(com - com[0])) < 1e-5


def test_momentum_drift_falls_with_step(case1, case1_result):
    """Halving t_RK cuts the momentum drift by far more than 2 (RK4 truncation, not a bias)."""
    robot = case1.robot

    def drift(result):
        return max(
            float(np.max(np.abs(np.concatenate(momentum_independent(robot, q, v)))))
            for q, v in zip(result.trajectory.q, result.trajectory.v, strict=True)
        )

    fine = make_planner("ovf", case1, gamma=(-1, -1, -1), t_RK=5e-4, k_step=4000).plan(TARGET)
    assert fine.success
    assert drift(fine) < drift(case1_result) / 8.0


def test_deterministic(case1, case1_result):
    """Two plans of the same problem give identical trajectories."""
    again = make_planner("ovf", case1).plan(TARGET)
    assert again.status is case1_result.status
    assert np.array_equal(again.trajectory.q, case1_result.trajectory.q)
    assert np.array_equal(again.trajectory.v, case1_result.trajectory.v)


# ---------------------------------------------------------------------- bad input
def test_target_in_obstacle(case1):
    """A target inside an enlarged obstacle gives target_in_obstacle without integrating."""
    r = make_planner("ovf", case1).plan([0.9, -0.215])
    assert r.status is Status.TARGET_IN_OBSTACLE
    assert r.trajectory is None
    assert "Γ1" in r.message
    # In the safe zone only (outside the real box, inside the enlarged one).
    r = make_planner("ovf", case1).plan([0.9 + 0.03 + 0.01, -0.215])
    assert r.status is Status.TARGET_IN_OBSTACLE
    assert "safe zone" in r.message


def test_unreachable_target_is_a_named_failure(case1):
    """[3, 0] m is beyond the arm's reach from the fixed system CoM: a status, no steps."""
    r = make_planner("ovf", case1).plan([3.0, 0.0])
    assert r.status is Status.UNREACHABLE
    assert not r.success
    assert r.steps == 0 and r.trajectory is None


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [1.0], [1.0, 2.0, 3.0], "x", [np.inf, 0.0]])
def test_bad_target_raises(case1, bad):
    """A target of the wrong length or not finite raises PlanningInputError."""
    with pytest.raises(PlanningInputError, match="target"):
        make_planner("ovf", case1).plan(bad)


def test_bad_options_raise(case1):
    """Unknown options, wrong types, bad γ sets raise PlanningInputError naming the option."""
    with pytest.raises(PlanningInputError, match="unknown option"):
        make_planner("ovf", case1, nosuch=1)
    with pytest.raises(PlanningInputError, match="t_RK"):
        make_planner("ovf", case1, t_RK=-1.0)
    with pytest.raises(PlanningInputError, match="k_step"):
        make_planner("ovf", case1, k_step="many")
    with pytest.raises(PlanningInputError, match="gamma"):
        make_planner("ovf", case1, gamma=(1, 1))
    with pytest.raises(PlanningInputError, match="gamma"):
        make_planner("ovf", case1, gamma=(1, 0, 1))
    assert OVFOptions().g_A2 == 70.0  # the paper's defaults


def test_exploding_gain_ends_as_diverged(case1):
    """An unstable torque gain blows RK4 up: the attempt ends as diverged, with finite data."""
    r = make_planner("ovf", case1, g_u=1.0e6, gamma=(-1, -1, -1)).plan(TARGET)
    assert r.status is Status.DIVERGED
    assert np.all(np.isfinite(r.trajectory.q))
    assert np.all(np.isfinite(r.trajectory.v))


# ---------------------------------------------------------------------- 3D
def _extruded(box: Box, height: float = 1.0) -> Box:
    """A planar rectangle as a 3D box of the given height, centred on the plane z = 0."""
    rot = np.eye(3)
    rot[:2, :2] = box.rotation
    return Box.spatial([*box.center, 0.0], [*box.size, height], rot, box.name)


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.5, -1.9])
def test_3d_tangent_on_planar_data_is_eq27(angle):
    """γ (â × η̂) with â = ẑ and η̂ in the plane is eq. (27)'s ζ, bit for bit, and |â × η̂| = 1."""
    eta = np.array([math.cos(angle), math.sin(angle)])
    for gamma in (1, -1):
        planar = perpendicular(eta, gamma)
        spatial = perpendicular([*eta, 0.0], gamma, [0.0, 0.0, 1.0])
        assert spatial.tolist() == [*planar.tolist(), 0.0]
        assert np.linalg.norm(spatial) == pytest.approx(1.0, abs=1e-15)


def test_3d_tangent_vanishes_along_the_axis():
    """Where η̂ is parallel to â, g_h's term is zero: v̂ is η̂ (eq. 30 with ζ scaled away)."""
    axis = np.array([0.0, 0.6, 0.8])
    zeta = perpendicular(axis, 1, axis)
    assert np.all(np.abs(zeta) < 1e-15)
    v = repulsive_direction(axis, zeta, 0.05, False, 2.0, 1e4, 0.02)
    np.testing.assert_allclose(v, axis, atol=1e-15)
    tilted = np.array([0.6, 0.0, 0.8])  # |â × η̂| = sin of the angle between them
    zeta = perpendicular(tilted, -1, axis)
    cross = np.cross(axis, tilted)
    np.testing.assert_allclose(zeta, -cross, atol=1e-15)
    assert np.dot(zeta, tilted) == pytest.approx(0.0, abs=1e-15)


def test_rotation_axes_plane_normal_and_collinear_fallback():
    """â_i is the normal of the plane (P_ee(0), P_T, C_i); collinear points use the fallback.

    The normal is oriented along the satellite z axis z_s; the fallback is the part of z_s
    orthogonal to the line, or of the least aligned world axis when z_s is along the line.
    """
    ee0, target = np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.0])
    centres = np.array([[2.0, 0.5, 0.0], [0.0, 0.5, 0.0], [1.0, 0.5, 1.0], [1.0, 3.0, 0.0]])
    axes = rotation_axes(ee0, target, centres, np.eye(3))
    np.testing.assert_allclose(axes[0], [0.0, 0.0, 1.0], atol=1e-15)  # sign set by z_s
    np.testing.assert_allclose(axes[1], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(axes[2], [1.0, 0.0, 0.0], atol=1e-15)  # z_s ⟂ â: x_s decides
    np.testing.assert_allclose(axes[3], [0.0, 0.0, 1.0], atol=1e-15)  # collinear: z_s
    for a, c in zip(axes[:3], centres[:3], strict=True):
        assert np.dot(a, target - ee0) == pytest.approx(0.0, abs=1e-15)
        assert np.dot(a, c - ee0) == pytest.approx(0.0, abs=1e-15)
    # A line along the satellite z axis: the least aligned world axis, made orthogonal.
    along_z = np.array([0.0, 0.0, 1.0])
    up = rotation_axes(ee0, ee0 + along_z, [ee0 + 2.0 * along_z], np.eye(3))[0]
    np.testing.assert_allclose(up, [1.0, 0.0, 0.0], atol=1e-15)
    line, centre = np.array([0.0, 0.1, 1.0]), np.array([0.0, 0.2, 2.0])
    tilted = rotation_axes(ee0, ee0 + line, [ee0 + centre], np.eye(3))[0]
    assert np.linalg.norm(tilted) == pytest.approx(1.0)
    assert np.dot(tilted, [0.0, 0.1, 1.0]) == pytest.approx(0.0, abs=1e-12)
    assert tilted[2] > 0.0


def test_free_flyer_case1_stays_in_plane_and_matches_the_planar_plan(case1, case1_result):
    """Case 1 with a free_flyer base stays in the plane and follows the planar plan.

    The planar 2-DoF URDF on a free_flyer base, the rectangles extruded along z (1 m, centred
    on z = 0): out-of-plane motion < 1e-9 m, the first 300 steps within 1e-6 of the planar one.
    """
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_2dof.urdf", "free_flyer")
    theta0 = case1.robot.joints_of(case1.initial.q)
    sc = Scenario(
        robot,
        robot.state([0, 0, 0, 0, 0, 0, 1], theta0),
        [_extruded(b) for b in case1.obstacles],
        case1.safe_zone,
    )
    planner = make_planner("ovf", sc, gamma=(-1, -1, -1), k_step=300)
    np.testing.assert_allclose(planner.axes([*TARGET, 0.0]), np.tile([0.0, 0.0, 1.0], (3, 1)))
    spatial = planner.plan([*TARGET, 0.0])
    planar = case1_result.trajectory
    traj = spatial.trajectory
    k = 301
    assert len(traj.q) >= k and len(planar.q) >= k
    out_of_plane = max(
        max(float(np.max(np.abs(robot.points(q)[:, 2]))) for q in traj.q),
        float(np.max(np.abs(traj.base_pose[:, 2]))),  # base z
    )
    assert out_of_plane < 1e-9
    # Roll and pitch stay zero: the quaternion keeps (0, 0, qz, qw).
    assert float(np.max(np.abs(traj.base_pose[:, 3:5]))) < 1e-9
    np.testing.assert_allclose(traj.joints[:k], planar.joints[:k], atol=1e-6)
    np.testing.assert_allclose(traj.ee[:k, :2], planar.ee[:k], atol=1e-6)
    yaw = 2.0 * np.arctan2(traj.base_pose[:k, 5], traj.base_pose[:k, 6])
    np.testing.assert_allclose(yaw, planar.base_pose[:k, 2], atol=1e-6)
    np.testing.assert_allclose(traj.base_pose[:k, :2], planar.base_pose[:k, :2], atol=1e-6)


@pytest.mark.parametrize("name", ["spatial_demo", "spatial_wall"])
def test_ovf_3d_reaches_the_default_target_safely_at_zero_momentum(name):
    """OVF in 3D reaches the default targets, collision-free, in limits, at zero momentum.

    In spatial_wall the line P_ee -> P_T crosses the wall. Clearance by the exact slab test
    (not Coal).
    """
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    robot = sc.robot
    if name == "spatial_wall":
        ee0 = robot.ee_position(sc.initial.q)
        assert sc.checker.segment_hits(ee0, sc.default_target, enlarged=False) == [True]
    r = make_planner("ovf", sc).plan()
    assert r.status is Status.SUCCESS, r.message
    assert np.linalg.norm(r.final_ee - sc.default_target) < 0.002
    assert len(r.extras["axes"]) == len(sc.obstacles)
    traj = r.trajectory
    for q in traj.q:
        assert links_clear(robot, sc.enlarged_obstacles, q)
        assert robot.within_limits(robot.joints_of(q))
    for q, ee in zip(traj.q[::10], traj.ee[::10], strict=True):
        np.testing.assert_allclose(robot.ee_position(q), ee, atol=1e-12)
    drift, scale = momentum_drift(robot, traj)
    assert drift < 1e-4 * max(scale, 1.0)


def test_cross3_is_numpys_cross_bit_for_bit():
    """rotation_axes' cross3 must not move the 3D axes by a bit (np.cross's arithmetic)."""
    rng = np.random.default_rng(8)
    for _ in range(2000):
        a, b = rng.standard_normal(3) * 10.0 ** rng.integers(-8, 8), rng.standard_normal(3)
        np.testing.assert_array_equal(cross3(a, b), np.cross(a, b))


def test_one_planner_refuses_a_second_thread(case1):
    """A planner planning in one thread refuses plan() from another with a clear error.

    The first thread's result is the sequential one; a planner per thread gives it too.
    """
    import threading

    reference = make_planner("ovf", case1).plan(TARGET)
    planner = make_planner("ovf", case1)
    started, release = threading.Event(), threading.Event()
    inner = planner._plan

    def held(target):
        started.set()
        release.wait(60)
        return inner(target)

    planner._plan = held
    out = {}
    first = threading.Thread(target=lambda: out.setdefault("a", planner.plan(TARGET)))
    first.start()
    assert started.wait(60)
    with pytest.raises(PlanningInputError, match="already planning in another thread"):
        planner.plan(TARGET)
    release.set()
    first.join(120)
    assert out["a"].steps == reference.steps
    np.testing.assert_array_equal(out["a"].trajectory.q, reference.trajectory.q)
    # Free again: the same object plans in this thread now.
    planner._plan = inner
    assert planner.plan(TARGET).steps == reference.steps
    results = {}

    def own(key):
        results[key] = make_planner("ovf", case1).plan(TARGET)

    threads = [threading.Thread(target=own, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    for r in results.values():
        np.testing.assert_array_equal(r.trajectory.q, reference.trajectory.q)
