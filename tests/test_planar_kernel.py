"""The planners' float fast path against the numpy reference implementation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ovf_pin import Box, FreeFloatingRobot, LinkPoint, Scenario, load_scenario
from ovf_pin.planners import make_planner
from ovf_pin.planners._field import StepContext
from ovf_pin.planners._planar import PlanarKernel, pinv_apply

#: The bundled generic arm: the paper's arm with a third 0.3 m link (n = 3).
THREE_LINK = Path(__file__).resolve().parents[1] / "urdf" / "planar_3dof.urdf"


@pytest.fixture(params=["2dof", "3dof"])
def scenario(request) -> Scenario:
    if request.param == "2dof":
        return load_scenario("case1")
    robot = FreeFloatingRobot(THREE_LINK)
    obstacles = [
        Box.planar([1.35, -0.2], 0.06, 0.21, 0.0, "A"),
        Box.planar([1.1, 0.35], 0.13, 0.1, 0.4, "B"),
    ]
    return Scenario(robot, robot.state([0, 0, 0], [0.9, -2.3, 0.6]), obstacles, 0.04)


def _random_states(scenario: Scenario, count: int, seed: int = 0):
    robot = scenario.robot
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        theta = rng.uniform(0.6 * robot.lower_limits, 0.6 * robot.upper_limits)
        q = robot.configuration(rng.uniform(-0.3, 0.3, 3), theta)
        if scenario.checker.min_clearance(q) > 0.0:
            out.append(q)
    return out


def test_frame_matches_reference(scenario):
    """Points, J_D at the closest points and at P_ee, and closest approaches match numpy."""
    robot, checker = scenario.robot, scenario.checker
    kernel = PlanarKernel(scenario)
    for q in _random_states(scenario, 20):
        frame = kernel.evaluate(q)
        kin = robot.kinematics(q)
        np.testing.assert_allclose(np.array(frame.points), kin.points, atol=1e-14)
        jx, jy = frame.jd(robot.n_joints - 1, *frame.ee)
        np.testing.assert_allclose([jx, jy], kin.generalized_jacobian(None), atol=1e-13)
        for a, p in zip(frame.approaches, checker.proximities(q), strict=True):
            d, rx, ry, dx, dy, link, s = a
            assert d == pytest.approx(p.distance, abs=1e-14)
            np.testing.assert_allclose([rx, ry], p.arm_point, atol=1e-13)
            np.testing.assert_allclose([dx, dy], p.obstacle_point, atol=1e-13)
            assert link == p.where.link
            assert s == pytest.approx(p.where.s, abs=1e-12)
            jx, jy = frame.jd(link, rx, ry)
            ref = kin.generalized_jacobian(LinkPoint(link, s))
            np.testing.assert_allclose([jx, jy], ref, atol=1e-12)


def test_blocks_match_box_segment_test(scenario):
    """The float slab test equals Box.intersects_segment for random segments."""
    kernel = PlanarKernel(scenario)
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(500):
        a, b = rng.uniform([0.6, -0.5], [1.5, 0.5], (2, 2))
        got = kernel.blocks(a[0], a[1], b[0], b[1])
        ref = [box.intersects_segment(a, b) for box in scenario.enlarged_obstacles]
        assert got == ref
        hits += sum(ref)
    assert hits > 20  # the sample exercises both answers


@pytest.mark.parametrize("cols", [1, 2, 3, 4])
def test_pinv_apply_matches_numpy(cols):
    """J^# f by closed forms equals numpy's Moore-Penrose pseudo-inverse, singular J included."""
    rng = np.random.default_rng(cols)
    for k in range(50):
        jac = rng.normal(size=(2, cols))
        if k % 10 == 0 and cols >= 2:
            jac[1] = 2.5 * jac[0]  # rank 1
        if k == 1:
            jac[:] = 0.0
        f = rng.normal(size=2)
        got = pinv_apply(jac[0].tolist(), jac[1].tolist(), cols, *f)
        np.testing.assert_allclose(got, np.linalg.pinv(jac) @ f, rtol=1e-9, atol=1e-12)


def _ovf_rates_reference(scenario: Scenario, q: np.ndarray, target, gammas, o) -> np.ndarray:
    """Eq. (32) with numpy from the reference Kinematics / CollisionChecker, no shortcuts."""
    robot, checker = scenario.robot, scenario.checker
    kin = robot.kinematics(q)
    ee = kin.points[-1]
    e = np.asarray(target) - ee
    dist = np.linalg.norm(e)
    prox = checker.proximities(q)
    blocks = [box.intersects_segment(ee, target) for box in checker.enlarged]
    n = robot.n_joints
    rates = np.zeros(n)
    if not any(b and p.distance <= o.d_a for b, p in zip(blocks, prox, strict=True)):
        f_a = o.g_A1 * (math.exp(-o.g_A2 * dist) + o.g_A3) * e / dist
        rates += np.linalg.pinv(kin.generalized_jacobian(None)) @ (o.g_v * f_a)
    for p, b, gamma in zip(prox, blocks, gammas, strict=True):
        d = p.distance
        u = 0.5 * o.g_P * (1 / d - 1 / o.d_0) ** 2 if 0 < d < o.d_0 else 0.0
        eta = (p.arm_point - p.obstacle_point) / np.linalg.norm(p.arm_point - p.obstacle_point)
        rot = np.array([[0.0, -1.0], [1.0, 0.0]]) * gamma
        zeta = rot @ eta
        w = -math.atan(o.g_w * (d - o.d_v)) / (0.5 * math.pi) if b else 1.0
        vhat = (w * eta + o.g_h * zeta) / np.linalg.norm(w * eta + o.g_h * zeta)
        f_r = o.g_R1 * (-math.exp(-o.g_R2 * dist) + o.g_R3) * u * vhat
        k = p.where.link + 1
        jac = kin.generalized_jacobian(p.where)[:, :k]
        rates[:k] += np.linalg.pinv(jac) @ (o.g_v * f_r)
    return rates


def test_ovf_field_matches_numpy_reference(scenario):
    """The planner's OVF joint-rate law equals eq. (32) evaluated with numpy."""
    planner = make_planner("ovf", scenario)
    o = planner.options
    m = len(scenario.obstacles)
    target = np.array([1.0, -0.25])
    rng = np.random.default_rng(5)
    for q in _random_states(scenario, 15, seed=2):
        gammas = tuple(int(g) for g in rng.choice([-1, 1], m))
        field = planner._field(gammas)
        frame = planner._kernel.evaluate(q)
        ex, ey = frame.ee
        err = (target[0] - ex, target[1] - ey)
        ctx = StepContext(
            0,
            frame,
            planner._kernel.blocks(ex, ey, *target),
            (ex, ey),
            err,
            math.hypot(*err),
            np.zeros(scenario.robot.nv),
        )
        got = field(ctx)
        ref = _ovf_rates_reference(scenario, q, target, gammas, o)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_three_link_arm_plans():
    """OVF plans for a 3-DoF planar arm; the paper's g_u = 50 is too stiff for its light link.

    With g_u = 50 at t_RK = 1 ms RK4 blows up within a few steps (a named ``diverged`` status
    whose message says to lower g_u or t_RK); g_u = 20 plans to the target.
    """
    robot = FreeFloatingRobot(THREE_LINK)
    sc = Scenario(robot, robot.state([0, 0, 0], [0.9, -2.3, 0.6]), [], 0.0)
    stiff = make_planner("ovf", sc).plan([1.2, 0.3])
    assert stiff.status.value == "diverged"
    assert "lower g_u or t_RK" in stiff.message
    assert np.all(np.isfinite(stiff.trajectory.q))
    result = make_planner("ovf", sc, g_u=20.0).plan([1.2, 0.3])
    assert result.success
    assert np.linalg.norm(result.final_ee - [1.2, 0.3]) < 0.002
    np.testing.assert_allclose(robot.ee_position(result.trajectory.q[-1]), result.final_ee)
