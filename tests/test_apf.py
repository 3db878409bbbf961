"""Tests of the APF baseline (Rybus 2022, Section 4.2, after ref. [25]).

Expected values come from the definitions, not from the code under test: the superquadric
K(p) = ((|x|/A)^(2n) + (|y|/B)^(2n))^(1/(2n)) - 1 with A = a 2^(1/(2n)), B = b 2^(1/(2n)) is
homogeneous of degree one in p (K + 1 scales with the distance from the centre), lies between
2^(-1/(2n)) and 1 times the Chebyshev ratio max(|x|/a, |y|/b), and is 0 at the corners; the
potential U(K) = e^(-αK)/K - e^(-αK_0)/K_0 is evaluated here by hand; distances to the
enlarged rectangles use a small point-box routine written below; collisions use the exact slab
test :meth:`Box.intersects_segment` (no Coal); momentum is summed from each body's velocity.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from oracles import links_clear, momentum_drift

from ovf_pin import Box, Scenario
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import APFOptions, Status, make_planner
from ovf_pin.planners.apf import (
    K_MIN,
    repulsion_direction,
    superquadric_k,
    superquadric_potential,
)
from ovf_pin.scenario import load_scenario

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
TARGET = np.array([1.0, -0.25])  # P_T of Section 4.3 [m]
PAPER_APF_STOP = np.array([0.846, -0.141])  # P_ee(t_f) of APF in Section 4.3 [m]
#: Where this implementation stalls on case 1 (measured: step 339, t = 0.339 s).
MEASURED_STALL = np.array([0.83835, -0.11172])  # [m]


# ---------------------------------------------------------------------- reference code
def enlarged_boxes(scenario: Scenario) -> list[Box]:
    """The obstacles with every side length grown by z_Γ (Section 4.3), built here."""
    z = scenario.safe_zone
    return [Box(b.center, b.size + z, b.rotation, b.name) for b in scenario.obstacles]


def point_box_distance(p: np.ndarray, box: Box) -> float:
    """Signed distance from a point to a closed oriented rectangle (negative inside)."""
    x = box.rotation.T @ (np.asarray(p, float) - box.center)
    excess = np.abs(x) - box.half_size
    outside = float(np.linalg.norm(np.maximum(excess, 0.0)))
    return outside if outside > 0.0 else float(np.max(excess))


def chebyshev_ratio(p: np.ndarray, half: np.ndarray) -> float:
    """max(|x|/a, |y|/b): 1 on the rectangle's boundary."""
    return float(max(abs(p[0]) / half[0], abs(p[1]) / half[1]))


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def case1() -> Scenario:
    return load_scenario("case1")


@pytest.fixture(scope="module")
def free_space(case1) -> Scenario:
    """Case 1's robot and initial state with no obstacles."""
    return Scenario(robot=case1.robot, initial=case1.initial, obstacles=[], safe_zone=0.04)


@pytest.fixture(scope="module")
def apf_case1(case1):
    return make_planner("apf", case1).plan(TARGET)


# ---------------------------------------------------------------------- superquadric K
HALVES = [np.array([0.05, 0.125]), np.array([0.085, 0.085]), np.array([0.125, 0.075])]
EXPONENTS = [2.0, 4.0, 8.0, 20.0]


@pytest.mark.parametrize("exponent", EXPONENTS)
@pytest.mark.parametrize("half", HALVES, ids=["tall", "square", "wide"])
def test_k_is_zero_at_the_corners(half, exponent):
    """K = 0 at the four corners (±a, ±b): the envelope passes through them."""
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            k = superquadric_k(np.array([sx * half[0], sy * half[1]]), half, exponent)
            assert k == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("exponent", EXPONENTS)
@pytest.mark.parametrize("angle", [0.0, 0.1745, -0.7854, 2.3])
def test_k_nonpositive_on_and_inside_rotated_rectangles(exponent, angle):
    """K <= 0 at every point of the closed rectangle, boundary included, at any orientation.

    A dense 61 x 61 grid over the rectangle and 400 points on its edges, placed in the world
    and brought back with Box.to_local as the planner does.
    """
    box = Box.planar([0.9, -0.215], 0.1, 0.25, angle)
    half = box.half_size
    u = np.linspace(-1.0, 1.0, 61)
    grid = np.array([[x * half[0], y * half[1]] for x in u for y in u])
    t = np.linspace(-1.0, 1.0, 100)
    edges = np.concatenate(
        [
            np.stack([t * half[0], np.full_like(t, half[1])], 1),
            np.stack([t * half[0], np.full_like(t, -half[1])], 1),
            np.stack([np.full_like(t, half[0]), t * half[1]], 1),
            np.stack([np.full_like(t, -half[0]), t * half[1]], 1),
        ]
    )
    for p_local in np.concatenate([grid, edges]):
        world = box.center + box.rotation @ p_local
        k = superquadric_k(box.to_local(world), half, exponent)
        assert k <= 1e-12
    # The centre is the lowest point: K = -1.
    assert superquadric_k(box.to_local(box.center), half, exponent) == pytest.approx(-1.0)


def _superellipse_radius(phi: float, half: np.ndarray, exponent: float) -> float:
    """Distance from the centre to the envelope K = 0 along direction φ (polar form)."""
    scale = 2.0 ** (1.0 / exponent)
    a, b = half * scale
    c, s = abs(math.cos(phi)), abs(math.sin(phi))
    return 1.0 / ((c / a) ** exponent + (s / b) ** exponent) ** (1.0 / exponent)


@pytest.mark.parametrize("exponent", EXPONENTS)
@pytest.mark.parametrize("half", HALVES, ids=["tall", "square", "wide"])
def test_k_sign_follows_the_superellipse(half, exponent):
    """K > 0 just outside the superellipse, < 0 just inside, and K + 1 = r / r_env(φ)."""
    for phi in np.linspace(-math.pi, math.pi, 73):
        r_env = _superellipse_radius(phi, half, exponent)
        d = np.array([math.cos(phi), math.sin(phi)])
        assert superquadric_k(1.001 * r_env * d, half, exponent) > 0.0
        assert superquadric_k(0.999 * r_env * d, half, exponent) < 0.0
        for r in (0.3, 1.0, 2.5):
            k = superquadric_k(r * r_env * d, half, exponent)
            assert k == pytest.approx(r - 1.0, abs=1e-12)


@pytest.mark.parametrize("exponent", [2.0, 8.0, 50.0])
def test_k_increases_along_rays(exponent):
    """Along any ray from the centre K increases strictly, linearly in the distance."""
    half = np.array([0.05, 0.125])
    rng = np.random.default_rng(3)
    for phi in rng.uniform(-math.pi, math.pi, 40):
        d = np.array([math.cos(phi), math.sin(phi)])
        ts = np.linspace(0.001, 1.0, 200)
        ks = np.array([superquadric_k(t * d, half, exponent) for t in ts])
        assert np.all(np.diff(ks) > 0.0)
        # Degree-one homogeneity: (K + 1) / t is the same along the ray.
        ratio = (ks + 1.0) / ts
        assert np.allclose(ratio, ratio[0], rtol=1e-12)


@pytest.mark.parametrize("exponent", [2.0, 8.0, 100.0, 1000.0, 1.0e4])
def test_k_tends_to_the_chebyshev_rectangle(exponent):
    """2^(-1/2n) s <= K + 1 <= s with s = max(|x|/a, |y|/b): a rectangle as 2n grows.

    So for 2n = 1000 K + 1 is within 0.07 % of the rectangle's Chebyshev ratio. Points up to
    200 half sizes away stay finite for 2n = 10^4 (no overflow of the power).
    """
    half = np.array([0.05, 0.125])
    rng = np.random.default_rng(11)
    pts = np.concatenate([rng.uniform(-0.6, 0.6, (300, 2)), rng.uniform(-25, 25, (50, 2))])
    lower = 2.0 ** (-1.0 / exponent)
    for p in pts:
        s = chebyshev_ratio(p, half)
        k = superquadric_k(p, half, exponent)
        assert math.isfinite(k)
        assert lower * s - 1e-12 <= k + 1.0 <= s + 1e-12
        if exponent >= 1000.0:
            assert abs(k + 1.0 - s) <= 7e-4 * s + 1e-12


# ---------------------------------------------------------------------- potential U(K)
def _u_by_hand(k: float, alpha: float, k_0: float) -> float:
    return math.exp(-alpha * k) / k - math.exp(-alpha * k_0) / k_0


@pytest.mark.parametrize(("alpha", "k_0"), [(0.5, 1.0), (0.0, 1.0), (2.0, 0.3)])
def test_potential_shape(alpha, k_0):
    """U: the formula below K_0, continuous (-> 0) at K_0, zero beyond, strictly decreasing."""
    for k in (0.01, 0.1, 0.5 * k_0, 0.99 * k_0):
        assert superquadric_potential(k, alpha, k_0) == pytest.approx(
            _u_by_hand(k, alpha, k_0), rel=1e-12
        )
    assert superquadric_potential(k_0 - 1e-9, alpha, k_0) == pytest.approx(0.0, abs=1e-7)
    assert superquadric_potential(k_0, alpha, k_0) == 0.0
    for k in (k_0 + 1e-12, 1.5 * k_0, 10.0, 1e6):
        assert superquadric_potential(k, alpha, k_0) == 0.0
    ks = np.linspace(K_MIN, k_0, 2000, endpoint=False)
    us = np.array([superquadric_potential(k, alpha, k_0) for k in ks])
    assert np.all(us > 0.0)
    assert np.all(np.diff(us) < 0.0)


def test_potential_clamped_below_k_min():
    """For K <= K_MIN (inside the envelope) U keeps its finite value at K_MIN."""
    alpha, k_0 = 0.5, 1.0
    at_min = _u_by_hand(K_MIN, alpha, k_0)
    assert 0.0 < K_MIN < 0.01
    for k in (K_MIN, 0.5 * K_MIN, 0.0, -1e-9, -0.3, -1.0):
        u = superquadric_potential(k, alpha, k_0)
        assert math.isfinite(u)
        assert u == pytest.approx(at_min, rel=1e-12)
    # Continuous at K_MIN from above, and the largest value the potential takes.
    assert superquadric_potential(K_MIN * (1 + 1e-9), alpha, k_0) == pytest.approx(at_min)
    assert superquadric_potential(2 * K_MIN, alpha, k_0) < at_min


# ---------------------------------------------------------------------- direction
def test_repulsion_direction_is_the_unit_bisector():
    """n̂ is unit and makes equal angles with P_D->P_G and P_D->P_r, inside their angle."""
    rng = np.random.default_rng(5)
    for _ in range(500):
        p_d = rng.uniform(-1, 1, 2)
        p_r = p_d + rng.uniform(0.01, 0.5) * _unit(rng.normal(size=2))
        p_g = p_d + rng.uniform(0.01, 0.8) * _unit(rng.normal(size=2))
        u_g, u_r = _unit(p_g - p_d), _unit(p_r - p_d)
        if u_g @ u_r < -0.999:  # nearly opposite: the bisector is ill-conditioned
            continue
        n = repulsion_direction(p_r, p_d, p_g)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        angle_g = math.acos(np.clip(n @ u_g, -1, 1))
        angle_r = math.acos(np.clip(n @ u_r, -1, 1))
        assert angle_g == pytest.approx(angle_r, abs=1e-7)
        full = math.acos(np.clip(u_g @ u_r, -1, 1))
        assert angle_g + angle_r == pytest.approx(full, abs=1e-7)  # between, not outside
    # Scale invariance and a case by hand: P_D->P_G along x, P_D->P_r along y -> 45°.
    n = repulsion_direction(np.array([0.0, 0.2]), np.zeros(2), np.array([5.0, 0.0]))
    assert np.allclose(n, [math.sqrt(0.5), math.sqrt(0.5)], atol=1e-15)
    # Collinear: the common direction.
    n = repulsion_direction(np.array([0.3, 0.0]), np.zeros(2), np.array([0.9, 0.0]))
    assert np.allclose(n, [1.0, 0.0], atol=1e-15)


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


# ---------------------------------------------------------------------- case 1
def test_case1_apf_stalls_next_to_gamma1(case1, apf_case1):
    """Case 1, P_T = [1, -0.25]: APF fails with local_minimum beside the safe zone of Γ1.

    The paper: APF stops in an equilibrium of attraction and Γ1's repulsion at
    P_ee = [0.846, -0.141] m, in the safe zone of Γ1. Measured here: the run stalls at step 339
    (t = 0.339 s) at P_ee = [0.8384, -0.1117] m, 0.0117 m left of the enlarged Γ1 (its face at
    x = 0.85 m), 0.213 m from the target and 0.030 m from the paper's point.
    """
    r = apf_case1
    assert r.status is Status.LOCAL_MINIMUM
    assert not r.success
    stall = np.array(r.extras["stall_point"])
    assert np.allclose(stall, r.final_ee, atol=1e-15)
    boxes = enlarged_boxes(case1)
    d = [point_box_distance(stall, b) for b in boxes]
    assert 0.0 < d[0] < 0.03  # just outside the enlarged Γ1
    assert d[0] < min(d[1:])  # Γ1 is the obstacle it stalls against
    assert np.linalg.norm(stall - TARGET) > 0.1
    assert np.linalg.norm(stall - PAPER_APF_STOP) < 0.05
    assert np.linalg.norm(stall - MEASURED_STALL) < 1e-3
    # The target is behind Γ1 as seen from the stall point.
    assert boxes[0].intersects_segment(stall, TARGET)


def test_case1_apf_trajectory_is_safe_and_within_limits(case1, apf_case1):
    """Every recorded state: no link meets an enlarged obstacle (slab test), joints in range."""
    robot = case1.robot
    boxes = enlarged_boxes(case1)
    traj = apf_case1.trajectory
    assert len(traj) > 100
    for q in traj.q:
        assert links_clear(case1.robot, boxes, q)
        assert robot.within_limits(robot.joints_of(q))
    assert apf_case1.min_clearance_m > 0.0


def test_case1_stall_rule(case1, apf_case1):
    """The stall fires well before k_step, exactly when the EE stopped progressing.

    Over the last stall_window steps the EE moved less than stall_progress and got no closer
    by that much; at no earlier step (with a full window behind it) were both true.
    """
    o = APFOptions()
    window, progress = o.stall_window, o.stall_progress
    traj = apf_case1.trajectory
    steps = len(traj) - 1
    assert apf_case1.steps == steps
    assert window < steps < o.k_step // 2
    ee = traj.ee
    dist = np.linalg.norm(ee - TARGET, axis=1)
    assert np.linalg.norm(ee[-1] - ee[-1 - window]) < progress
    assert dist[-1 - window] - dist[-1] < progress
    for j in range(window, steps):
        stalled = (
            np.linalg.norm(ee[j] - ee[j - window]) < progress
            and dist[j - window] - dist[j] < progress
        )
        assert not stalled, f"should have stopped at step {j}"
    assert traj.t[-1] == pytest.approx(steps * o.t_RK)


def test_case1_stall_is_a_real_equilibrium(case1, apf_case1):
    """With stall detection off (window > k_step) APF runs to max_steps at the same point.

    Measured: from the stall step (339) to step 2000 the EE stays within 4.8e-6 m of the
    stall point; over the last 1000 steps it moves less than 3e-6 m. Bound: 1e-4 m.
    """
    r = make_planner("apf", case1, stall_window=2001).plan(TARGET)
    assert r.status is Status.MAX_STEPS
    assert r.steps == 2000
    stall = np.array(apf_case1.extras["stall_point"])
    assert np.linalg.norm(r.final_ee - stall) < 1e-4
    ee = r.trajectory.ee
    assert np.max(np.linalg.norm(ee[apf_case1.steps :] - stall, axis=1)) < 1e-4
    assert np.max(np.linalg.norm(ee[1000:] - ee[-1], axis=1)) < 1e-4
    assert np.linalg.norm(r.final_ee - TARGET) > 0.1


def test_case1_momentum_stays_zero(case1, apf_case1):
    """Total momentum along the APF plan stays ~0 (independent per-body sum).

    Measured: largest component 1.2e-3 kg m/s while the links carry up to 43 kg m/s (joint rates
    up to 42 rad/s), i.e. 3e-5 relative. ABA conserves momentum exactly with zero base wrench,
    so what is left is RK4 truncation at t_RK = 1 ms of a motion with h ω ~ 0.04 and torques
    that jump with the field (the same order as OVF's 1.9e-4 kg m/s on its smoother plan).
    Bound: 1e-4 of the link momentum scale. The CoM, fixed at zero momentum, moves 5.6e-6 m
    (bound 2e-5 m).
    """
    robot = case1.robot
    traj = apf_case1.trajectory
    drift, scale = momentum_drift(robot, traj)
    assert np.max(np.abs(traj.joint_rates)) > 10.0  # a real, fast motion
    assert drift < 1e-4 * scale
    com = np.array([robot.center_of_mass(q) for q in traj.q])
    assert np.max(np.abs(com - com[0])) < 2e-5


# ---------------------------------------------------------------------- attraction
@pytest.mark.parametrize("target", [[1.0, 0.3], [1.2, 0.0], [0.9, 0.2], [1.0, -0.25]])
def test_free_space_targets_are_reached(free_space, target):
    """With no obstacles APF reaches reachable targets; it stops at the first step within ε."""
    r = make_planner("apf", free_space).plan(target)
    assert r.status is Status.SUCCESS
    eps = APFOptions().epsilon
    dist = np.linalg.norm(r.trajectory.ee - np.asarray(target), axis=1)
    assert dist[-1] < eps
    assert np.all(dist[:-1] >= eps)
    assert np.allclose(r.final_ee, r.trajectory.ee[-1])
    assert np.allclose(case_ee(free_space, r.trajectory.q[-1]), r.final_ee, atol=1e-12)


def case_ee(scenario: Scenario, q: np.ndarray) -> np.ndarray:
    """End effector from Tables 1-2 by hand: r_s + R(ψ)[0.4, 0] + 0.6 u(ψ+θ1) + 0.6 u(ψ+θ1+θ2)."""
    x, y, psi = scenario.robot.split(q)[0]
    t1, t2 = scenario.robot.joints_of(q)
    return np.array(
        [
            x + 0.4 * math.cos(psi) + 0.6 * math.cos(psi + t1) + 0.6 * math.cos(psi + t1 + t2),
            y + 0.4 * math.sin(psi) + 0.6 * math.sin(psi + t1) + 0.6 * math.sin(psi + t1 + t2),
        ]
    )


def test_attraction_not_switched_off_near_a_blocking_obstacle(case1):
    """Attraction stays on where OVF's eq. (24) would switch it off.

    An obstacle is placed 0.08 m right of the initial EE (within d_a = 0.1 m) and blocks the
    segment P_ee -> P_T, but every arm point has K > K_0 (out of the repulsion's range). If
    APF switched attraction off, the arm would not move; with attraction always on, the first
    step is exactly that of the obstacle-free problem, and it moves the joints.
    """
    robot = case1.robot
    target = np.array([1.0, -0.1])
    sc = Scenario(
        robot=robot,
        initial=case1.initial,
        obstacles=[Box.planar([0.83, -0.1], 0.06, 0.06, 0.0)],
        safe_zone=0.04,
    )
    free = Scenario(robot=robot, initial=case1.initial, obstacles=[], safe_zone=0.04)
    box = enlarged_boxes(sc)[0]
    q0 = sc.initial.q
    ee0 = robot.ee_position(q0)
    assert box.intersects_segment(ee0, target)  # blocking
    arm = [a + s * (b - a) for a, b in robot.link_segments(q0) for s in np.linspace(0, 1, 2001)]
    assert min(point_box_distance(p, box) for p in arm) < 0.1  # within d_a
    o = APFOptions()
    ks = [superquadric_k(box.to_local(p), box.half_size, o.sq_exponent) for p in arm]
    assert min(ks) > o.sq_range  # no repulsion anywhere on the arm
    near = make_planner("apf", sc, k_step=3).plan(target)
    alone = make_planner("apf", free, k_step=3).plan(target)
    assert near.status is Status.MAX_STEPS
    assert np.array_equal(near.trajectory.q, alone.trajectory.q)
    assert np.array_equal(near.trajectory.v, alone.trajectory.v)
    assert np.linalg.norm(near.trajectory.joint_rates[-1]) > 1e-3


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"sq_exponent": 1.5}, "sq_exponent"),
        ({"sq_exponent": -8.0}, "sq_exponent"),
        ({"g_R": -0.1}, "g_R"),
        ({"stall_window": 0}, "stall_window"),
        ({"stall_window": -5}, "stall_window"),
        ({"stall_progress": -1e-4}, "stall_progress"),
        ({"sq_range": 0.0}, "sq_range"),
        ({"sq_alpha": -0.5}, "sq_alpha"),
        ({"stall_window": 2.5}, "stall_window"),
        ({"nosuch": 1}, "unknown option"),
    ],
)
def test_bad_options_raise(case1, overrides, match):
    """Out-of-range, wrongly typed or unknown options raise PlanningInputError naming them."""
    with pytest.raises(PlanningInputError, match=match):
        make_planner("apf", case1, **overrides)


def test_boundary_options_accepted(case1):
    """The edges of the valid ranges are accepted: 2n = 2 (ellipse), g_R = 0, window 1."""
    p = make_planner("apf", case1, sq_exponent=2.0, g_R=0.0, stall_window=1)
    assert p.options.sq_exponent == 2.0
    assert p.options.g_R == 0.0
    assert p.options.stall_window == 1


# ---------------------------------------------------------------------- 3D
@pytest.mark.parametrize("exponent", [2.0, 4.0, 8.0, 20.0])
def test_3d_k_is_zero_at_the_eight_corners_and_negative_inside(exponent):
    """The 3D superquadric is 0 at the eight corners, negative inside, homogeneous outside.

    A, B, C are the half sizes times 3^(1/(2n)); K + 1 scales with the point.
    """
    half = np.array([0.05, 0.12, 0.2])
    rng = np.random.default_rng(int(exponent))
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                corner = half * [sx, sy, sz]
                assert superquadric_k(corner, half, exponent) == pytest.approx(0.0, abs=1e-12)
                for scale in (0.5, 2.0):
                    assert superquadric_k(scale * corner, half, exponent) == pytest.approx(
                        scale - 1.0, abs=1e-12
                    )
    for p in rng.uniform(-half, half, (200, 3)):
        assert superquadric_k(p, half, exponent) <= 1e-12
    # On a face centre, outside the box, the envelope sits 3^(1/(2n)) half sizes out.
    out = 3.0 ** (1.0 / exponent)
    assert superquadric_k([out * half[0], 0.0, 0.0], half, exponent) == pytest.approx(0.0)


def test_3d_k_on_planar_data_equals_the_planar_k():
    """For a large exponent the planar and 3D K both tend to the Chebyshev ratio minus 1."""
    half2, half3 = np.array([0.1, 0.2]), np.array([0.1, 0.2, 0.3])
    p = np.array([0.3, -0.1])
    k2 = superquadric_k(p, half2, 400.0)
    k3 = superquadric_k([*p, 0.0], half3, 400.0)
    chebyshev = max(abs(p[0]) / half2[0], abs(p[1]) / half2[1]) - 1.0
    assert k2 == pytest.approx(chebyshev, abs=1e-2)
    assert k3 == pytest.approx(chebyshev, abs=1e-2)


@pytest.mark.parametrize("name", ["spatial_demo", "spatial_wall"])
def test_apf_3d_ends_with_success_or_a_named_status(name):
    """APF in 3D never raises: it reaches the target or ends with a named status.

    A success is collision-free (exact slab test); a failure has a finite trajectory.
    """
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / f"{name}.toml")
    r = make_planner("apf", sc).plan()
    assert r.status in set(Status)
    assert np.all(np.isfinite(r.trajectory.q))
    if r.success:
        assert np.linalg.norm(r.final_ee - sc.default_target) < 0.002
        for q in r.trajectory.q:
            assert links_clear(sc.robot, sc.enlarged_obstacles, q)
    else:
        assert r.status in {
            Status.COLLISION,
            Status.LOCAL_MINIMUM,
            Status.DIVERGED,
            Status.JOINT_LIMIT,
            Status.MAX_STEPS,
        }
        assert r.message


def test_apf_3d_default_demo_target_is_reached():
    """On spatial_demo (nothing between P_ee and P_T) APF reaches the default target."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "spatial_demo.toml")
    r = make_planner("apf", sc).plan()
    assert r.status is Status.SUCCESS, r.message
