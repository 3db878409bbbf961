"""The field kernel (planar and spatial) against the numpy reference and finite differences."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from field_reference import StepContext, ovf_field

from ovf_pin import Box, FreeFloatingRobot, LinkPoint, Scenario, State, load_scenario
from ovf_pin.planners import make_planner
from ovf_pin.planners._kernel import FieldKernel, norm, pinv_add, rk4_step

ROOT = Path(__file__).resolve().parents[1]
#: The bundled generic arm: the paper's arm with a third 0.3 m link (n = 3).
THREE_LINK = ROOT / "urdf" / "planar_3dof.urdf"
SPATIAL = ROOT / "scenarios" / "spatial_demo.toml"


@pytest.fixture(params=["2dof", "3dof", "spatial"])
def scenario(request) -> Scenario:
    if request.param == "2dof":
        return load_scenario("case1")
    if request.param == "spatial":
        return load_scenario(SPATIAL)
    robot = FreeFloatingRobot(THREE_LINK)
    obstacles = [
        Box.planar([1.35, -0.2], 0.06, 0.21, 0.0, "A"),
        Box.planar([1.1, 0.35], 0.13, 0.1, 0.4, "B"),
    ]
    return Scenario(robot, robot.state([0, 0, 0], [0.9, -2.3, 0.6]), obstacles, 0.04)


def _random_base(robot: FreeFloatingRobot, rng: np.random.Generator) -> np.ndarray:
    if robot.dim == 2:
        return rng.uniform(-0.3, 0.3, 3)
    quat = pin.Quaternion(pin.exp3(rng.uniform(-0.3, 0.3, 3)))
    return np.concatenate([rng.uniform(-0.2, 0.2, 3), quat.coeffs()])


def _random_states(scenario: Scenario, count: int, seed: int = 0):
    robot = scenario.robot
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        theta = rng.uniform(0.6 * robot.lower_limits, 0.6 * robot.upper_limits)
        q = robot.configuration(_random_base(robot, rng), theta)
        if scenario.checker.min_clearance(q) > 0.0:
            out.append(q)
    return out


def test_frame_matches_reference(scenario):
    """P_ee, J_D at P_ee and at the closest points, and the closest approaches match numpy."""
    robot, checker = scenario.robot, scenario.checker
    kernel = FieldKernel(scenario)
    n = robot.n_joints
    for q in _random_states(scenario, 20):
        frame = kernel.evaluate(q)
        kin = robot.kinematics(q)
        np.testing.assert_allclose(frame.ee, kin.points[-1], atol=1e-14)
        assert frame.ee_columns == n
        np.testing.assert_allclose(
            frame.jd(frame.ee, n), kin.generalized_jacobian(None), atol=1e-13
        )
        for a, p in zip(frame.approaches, checker.proximities(q), strict=True):
            assert a.distance == pytest.approx(p.distance, abs=1e-14)
            np.testing.assert_allclose(a.arm_point, p.arm_point, atol=1e-13)
            np.testing.assert_allclose(a.obstacle_point, p.obstacle_point, atol=1e-13)
            assert a.link == p.where.link
            assert a.columns == p.where.link + 1
            ref = kin.generalized_jacobian(LinkPoint(p.where.link, p.where.s))
            np.testing.assert_allclose(frame.jd(a.arm_point, a.columns), ref, atol=1e-12)


@pytest.mark.parametrize("name", ["2dof", "spatial"])
def test_jd_matches_finite_differences_on_the_manifold(name):
    """J_D θ̇ at any world point of any body is that point's zero-momentum velocity.

    Central differences on the manifold: the joints move by θ̇ and the base by G θ̇ through
    pin.integrate; points on the satellite itself included.
    """
    sc = load_scenario("case1") if name == "2dof" else load_scenario(SPATIAL)
    robot = sc.robot
    model, data = robot.model, robot.model.createData()
    kernel = FieldKernel(sc)
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in _random_states(sc, 5, seed=4):
        frame = kernel.evaluate(q)
        rates = rng.normal(size=robot.n_joints)
        step = np.concatenate([robot.kinematics(q).reaction @ rates, rates])
        for joint in range(1, model.njoints):  # 1 = the satellite, then the arm bodies
            pin.forwardKinematics(model, data, q)
            local = rng.uniform(-0.3, 0.3, 3)
            if robot.dim == 2:
                local[2] = 0.0  # stay in the plane of motion
            world = data.oMi[joint].act(local)[: robot.dim]
            moved = []
            for sign in (1.0, -1.0):
                q_s = pin.integrate(model, q, sign * h * step)
                pin.forwardKinematics(model, data, q_s)
                moved.append(data.oMi[joint].act(local)[: robot.dim])
            fd = (moved[0] - moved[1]) / (2.0 * h)
            np.testing.assert_allclose(frame.jd(world, joint - 1) @ rates, fd, atol=1e-7)


def test_blocks_match_box_segment_test(scenario):
    """The compiled slab test equals Box.intersects_segment for random segments."""
    kernel = FieldKernel(scenario)
    rng = np.random.default_rng(1)
    dim = scenario.robot.dim
    centre = np.mean([b.center for b in scenario.obstacles], axis=0)
    hits = 0
    for _ in range(500):
        a, b = centre + rng.uniform(-0.5, 0.5, (2, dim))
        got = kernel.blocks(a, b).tolist()
        ref = [box.intersects_segment(a, b) for box in scenario.enlarged_obstacles]
        assert got == ref
        hits += sum(ref)
    assert hits > 20  # the sample exercises both answers


def _damped_reference(jac: np.ndarray, f: np.ndarray, sigma_eps: float, lam: float):
    """The damping law of the module docstring with numpy's SVD."""
    sigma = np.linalg.svd(jac, compute_uv=False).min()
    lam2 = lam**2 * (1.0 - (sigma / sigma_eps) ** 2) if sigma < sigma_eps else 0.0
    dim, k = jac.shape
    if k >= dim:
        return jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(dim), f)
    return np.linalg.solve(jac.T @ jac + lam2 * np.eye(k), jac.T @ f)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("cols", [1, 2, 3, 4, 7])
def test_pinv_matches_numpy_and_the_damping_law(dim, cols):
    """J^# f is numpy's pseudo-inverse away from singularities, the damped law near them.

    Minimum norm for redundant blocks (k > dim), least squares for k < dim.
    """
    rng = np.random.default_rng(10 * dim + cols)
    sigma_eps, lam = 0.05, 0.02
    for trial in range(40):
        jac = rng.normal(size=(dim, cols))
        if trial % 4 == 1 and min(dim, cols) >= 2:  # nearly rank-deficient
            jac[1] = 2.5 * jac[0] + 1e-3 * rng.normal(size=cols)
        if trial == 2:
            jac[:] = 0.0
        f = rng.normal(size=dim)
        out = np.zeros(cols + 1)  # one trailing joint that this block does not move
        pinv_add(np.hstack([jac, rng.normal(size=(dim, 1))]), cols, f, sigma_eps, lam, out)
        assert out[-1] == 0.0
        np.testing.assert_allclose(
            out[:cols], _damped_reference(jac, f, sigma_eps, lam), rtol=1e-8, atol=1e-10
        )
        if np.linalg.svd(jac, compute_uv=False).min() > sigma_eps:
            np.testing.assert_allclose(out[:cols], np.linalg.pinv(jac) @ f, rtol=1e-9, atol=1e-12)


def test_pinv_is_bounded_at_a_singularity():
    """At an exact singularity the damped inverse stays finite (|J^# f| <= |f| / λ_max)."""
    jac = np.array([[1.0, 2.0], [2.0, 4.0]])  # rank 1
    f = np.array([0.3, -0.7])
    out = np.zeros(2)
    pinv_add(jac, 2, f, 1e-3, 1e-3, out)
    assert np.all(np.isfinite(out))
    assert np.linalg.norm(out) <= np.linalg.norm(f) / 1e-3


def _ovf_rates_reference(scenario, q, target, gammas, axes, o) -> np.ndarray:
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
    for p, b, gamma, axis in zip(prox, blocks, gammas, axes, strict=True):
        d = p.distance
        u = 0.5 * o.g_P * (1 / d - 1 / o.d_0) ** 2 if 0 < d < o.d_0 else 0.0
        eta = (p.arm_point - p.obstacle_point) / np.linalg.norm(p.arm_point - p.obstacle_point)
        if robot.dim == 2:  # eq. (27): η turned by γ 90°
            rot = np.array([[0.0, -1.0], [1.0, 0.0]]) * gamma
            g_zeta = o.g_h * (rot @ eta)
        else:  # g_h |â × η̂| ζ̂ with ζ̂ = γ unit(â × η̂)
            cross = np.cross(axis, eta)
            g_zeta = o.g_h * np.linalg.norm(cross) * gamma * cross / np.linalg.norm(cross)
        w = -math.atan(o.g_w * (d - o.d_v)) / (0.5 * math.pi) if b else 1.0
        vhat = (w * eta + g_zeta) / np.linalg.norm(w * eta + g_zeta)
        f_r = o.g_R1 * (-math.exp(-o.g_R2 * dist) + o.g_R3) * u * vhat
        k = p.where.link + 1
        jac = kin.generalized_jacobian(p.where)[:, :k]
        rates[:k] += np.linalg.pinv(jac) @ (o.g_v * f_r)
    return rates


def test_ovf_field_matches_numpy_reference(scenario):
    """The planner's OVF joint-rate law equals eq. (32) evaluated with numpy, 2D and 3D."""
    planner = make_planner("ovf", scenario)
    o = planner.options
    m = len(scenario.obstacles)
    dim = scenario.robot.dim
    target = np.array([1.0, -0.25]) if dim == 2 else scenario.default_target
    axes = planner.axes(target)
    rng = np.random.default_rng(5)
    for q in _random_states(scenario, 15, seed=2):
        gammas = tuple(int(g) for g in rng.choice([-1, 1], m))
        field = ovf_field(planner, gammas, axes)
        frame = planner._kernel.evaluate(q)
        err = target - frame.ee
        ctx = StepContext(
            0,
            frame,
            planner._kernel.blocks(frame.ee, target),
            frame.ee,
            err,
            norm(err),
            np.zeros(scenario.robot.nv),
        )
        got = field(ctx)
        ref = _ovf_rates_reference(scenario, q, target, gammas, axes, o)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_stiffness_guard_plans_the_three_link_arm_with_the_paper_gains():
    """The 3-DoF arm plans with g_u = 50, t_RK = 1 ms: the guard sub-steps and says so.

    Its light last link gives g_u t_RK / λ_min(H*) > 2 (the torque loop blew up at step 7
    before the guard); the 2-DoF arm of the paper stays below and is never sub-stepped.
    """
    robot = FreeFloatingRobot(THREE_LINK)
    nb = robot.nb
    q0 = robot.configuration([0, 0, 0], [0.9, -2.3, 0.6])
    M = pin.crba(robot.model, robot.model.createData(), q0)
    h_star = M[nb:, nb:] - M[nb:, :nb] @ np.linalg.solve(M[:nb, :nb], M[:nb, nb:])
    assert 50.0 * 1e-3 / np.linalg.eigvalsh(h_star).min() > 2.0
    sc = Scenario(robot, State(q0, np.zeros(robot.nv)), [], 0.0)
    result = make_planner("ovf", sc).plan([1.2, 0.3])
    assert result.success, result.message
    assert result.extras["substeps"] > 1
    assert "stiffness guard" in result.message
    assert np.linalg.norm(result.final_ee - [1.2, 0.3]) < 0.002
    np.testing.assert_allclose(robot.ee_position(result.trajectory.q[-1]), result.final_ee)
    # Case 1's obstacles and target, from a collision-free start of the 3-DoF arm.
    case1 = load_scenario("case1")
    sc1 = Scenario(
        robot, robot.state([0, 0, 0], [0.6, -1.9, -0.9]), case1.obstacles, case1.safe_zone
    )
    r1 = make_planner("ovf", sc1).plan([1.0, -0.25])
    assert r1.success, r1.message
    assert r1.extras["substeps"] > 1
    for q in r1.trajectory.q:
        assert not any(
            box.intersects_segment(a, b)
            for box in sc1.enlarged_obstacles
            for a, b in robot.link_segments(q)
        )
    paper = make_planner("ovf", case1).plan([1.0, -0.25])
    assert "substeps" not in paper.extras


def _rkmk4_reference(robot: FreeFloatingRobot, q, v, u, dt):
    """One RKMK4 step of the free-floating dynamics in plain numpy and Pinocchio calls.

    Written from the method, independently of ``ovf_pin.model._dynamics_kernel``: stage
    accelerations by ``pin.aba`` (zero base wrench), stage configurations q exp(Ω_s) by
    ``pin.integrate``, and the tangent stages k_s = Jr(Ω_s)^-1 v_s with the full (nv, nv)
    right Jacobian ``pin.dIntegrate(.., ARG1)`` solved by ``numpy.linalg.solve``.

    Returns:
        (q_next (nq,), v_next (nv,), the tangent step (nv,) of a Euclidean RK4 that takes
        k_s = v_s, for the test to show that it differs).
    """
    model, data = robot.model, robot.model.createData()
    tau = np.concatenate([np.zeros(robot.nv - robot.n_joints), u])

    def accel(omega, vel):
        return pin.aba(model, data, pin.integrate(model, q, omega), vel, tau)

    def tangent(omega, vel):
        jr = pin.dIntegrate(model, q, omega, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(jr, vel)

    k1, a1 = v, pin.aba(model, data, q, v, tau)
    o2, v2 = 0.5 * dt * k1, v + 0.5 * dt * a1
    k2, a2 = tangent(o2, v2), accel(o2, v2)
    o3, v3 = 0.5 * dt * k2, v + 0.5 * dt * a2
    k3, a3 = tangent(o3, v3), accel(o3, v3)
    o4, v4 = dt * k3, v + dt * a3
    k4, a4 = tangent(o4, v4), accel(o4, v4)
    dq = dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    v_next = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return pin.integrate(model, q, dq), v_next, dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)


def test_rk4_step_matches_a_plain_numpy_rkmk4(scenario):
    """FreeFloatingRobot.rk4_step and the kernel's step equal a numpy RKMK4 within 1e-12.

    The reference (:func:`_rkmk4_reference`) shares only Pinocchio's ``aba``, ``integrate``
    and ``dIntegrate`` with the compiled step. It tells RKMK from a Euclidean RK4 on the
    tangent stages (k_s = v_s, no Jr^-1): the satellite turns, so on every state the two
    differ by more than 10x the tolerance (measured: 5e-11 to 3e-9 in q), which the test
    checks too. Measured agreement: q bitwise, v to 2.2e-16 relative.
    """
    robot = scenario.robot
    rng = np.random.default_rng(8)
    for q in _random_states(scenario, 10, seed=9):
        v = rng.normal(size=robot.nv)
        u = 10.0 * rng.normal(size=robot.n_joints)
        q_ref, v_ref, dq_euclid = _rkmk4_reference(robot, q, v, u, 1e-3)
        q_euclid = pin.integrate(robot.model, q, dq_euclid)
        assert np.max(np.abs(q_euclid - q_ref)) > 1e-11  # the reference tells them apart
        for q_next, v_next in (robot.rk4_step(q, v, u, 1e-3), rk4_step(robot, q, v, u, 1e-3)):
            np.testing.assert_allclose(q_next, q_ref, rtol=0, atol=1e-12)
            np.testing.assert_allclose(v_next, v_ref, rtol=1e-12, atol=1e-12)


def test_geometry_contract_the_kernel_reads(scenario):
    """obstacle_pairs: per obstacle, pairs (arm object first, that obstacle second) on bodies.

    Every arm object is on the satellite (joint 1) or an arm joint; every obstacle appears in
    exactly its own row, once per arm object; ``enlarged`` has one box per obstacle.
    """
    checker = scenario.checker
    gmodel = checker.geometry_model
    pairs = checker.obstacle_pairs
    assert len(pairs) == len(scenario.obstacles) == len(checker.enlarged)
    second_of_row = []
    for row in pairs:
        firsts = {gmodel.collisionPairs[p].first for p in row}
        seconds = {gmodel.collisionPairs[p].second for p in row}
        assert len(seconds) == 1 and len(firsts) == len(row)
        second_of_row.append(seconds.pop())
        for g in firsts:
            assert 1 <= gmodel.geometryObjects[g].parentJoint < scenario.robot.model.njoints
    for g in second_of_row:
        assert gmodel.geometryObjects[g].parentJoint == 0  # fixed in the world
    assert len(set(second_of_row)) == len(pairs)


def _cpu_has_fma() -> bool:
    try:
        return " fma " in Path("/proc/cpuinfo").read_text().replace("\n", " ")
    except OSError:
        return False


@pytest.mark.skipif(not _cpu_has_fma(), reason="OpenBLAS uses FMA kernels on FMA CPUs only")
def test_compiled_reaction_jacobian_is_numpys_product_bit_for_bit(scenario):
    """J_b G of the compiled frame algebra equals numpy's ``@`` (OpenBLAS) bit for bit.

    The planar maps are chaotic at the last bit, so the kernel's fused multiply-adds must
    round exactly as the product they replaced.
    """
    from ovf_pin.model import _solve
    from ovf_pin.planners._kernel import _frame_algebra, frame_work

    robot = scenario.robot
    model, data, nb = robot.model, robot.model.createData(), robot.nb
    rows = np.array([0, 1, 5] if robot.dim == 2 else list(range(6)))
    for q in _random_states(scenario, 40, seed=3):
        pin.computeJointJacobians(model, data, q)
        M = pin.crba(model, data, q)
        g = -_solve(M[:nb, :nb], M[:nb, nb:])
        want = data.J[rows][:, :nb] @ g
        jac = np.empty((2, rows.size, robot.n_joints))
        _frame_algebra(data.J, M, nb, rows, jac, *frame_work(nb, robot.n_joints))
        np.testing.assert_array_equal(jac[1], want)
        np.testing.assert_array_equal(jac[0], data.J[rows][:, nb:])
