"""Tests of the limit-aware rest-to-rest retiming (ovf_pin.retime).

Independent pieces: the base replay integrates v_b = -M_bb^-1 M_bm θ̇ (M from ``pin.crba``
here, in world coordinates with classical RK4, not the library's RKMK on Pinocchio's
manifold) along the joint path interpolated here with scipy; torques are recomputed with the
full ``pin.rnea`` and a base acceleration solved so that the base wrench is zero (the base
inertia taken from RNEA differences, no CRBA), and checked forward with ``pin.aba``.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicHermiteSpline

from ovf_pin.errors import TrajectoryError
from ovf_pin.planners import make_planner
from ovf_pin.planners.shortcut import shortcut
from ovf_pin.retime import JointLimits, RetimeStatus, joint_path_kind, retime
from ovf_pin.scenario import load_scenario
from ovf_pin.trajectory import Trajectory

RRT_VERTICES = 3000
#: Every planner on every reference scenario; cases 2 and 3 are ``slow`` (about 2 min more:
#: RRT trees and the replays), case 1 and the spatial scenario run by default.
CASES = [
    pytest.param(c, m, id=f"{c}-{m}", marks=[pytest.mark.slow] if c in ("case2", "case3") else [])
    for c in ("case1", "case2", "case3")
    for m in ("ovf", "apf", "rrt")
] + [pytest.param("spatial_demo", "rrt", id="spatial_demo-rrt")]


@functools.cache
def planned(case: str, method: str):
    """(scenario, plan result, trajectory to retime): RRT paths shortcut first."""
    sc = load_scenario(case)
    if method == "rrt":
        planner = make_planner("rrt", sc, vertices=RRT_VERTICES)
        result = planner.plan()
        traj = shortcut(planner, result.trajectory, result.target).trajectory
    else:
        result = make_planner(method, sc).plan()
        traj = result.trajectory
    return sc, result, traj


@functools.cache
def retimed(case: str, method: str):
    sc, _, traj = planned(case, method)
    return retime(sc.robot, traj)


# ------------------------------------------------------------------------ independent oracles
class _Reaction:
    """G = -M_bb^-1 M_bm at θ from ``pin.crba`` (any base pose: M does not depend on it)."""

    def __init__(self, robot):
        self.model, self.nb, self.nbq = robot.model, robot.nb, robot.nbq
        self.data = self.model.createData()
        self.q = pin.neutral(self.model)

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        self.q[self.nbq :] = theta
        M = pin.crba(self.model, self.data, self.q)
        nb = self.nb
        return -np.linalg.solve(M[:nb, :nb], M[:nb, nb:])


def replay_base(robot, t: np.ndarray, theta, rates, y0: np.ndarray) -> np.ndarray:
    """Base poses at the times t by integrating v_b = G(θ) θ̇ in world coordinates.

    Classical RK4 in (x, y, yaw) or (position, quaternion) coordinates, on every interval of
    ``t`` with sub-steps that move the joints at most 10 mrad (not the library's RKMK on
    Pinocchio's manifold; scipy's adaptive solvers crawl over the kinks of the interpolants).

    Args:
        robot: The robot.
        t: Times (N,) [s] at which the poses are returned.
        theta: Callable t -> θ (n,) [rad].
        rates: Callable (t, k) -> θ̇ (n,) [rad/s] on interval k of ``t`` (a polyline's
            rate jumps at its vertices: the interval, not round-off, decides the side).
        y0: Start base pose: (x, y, yaw) planar, (x, y, z, qx, qy, qz, qw) free flyer.

    Returns:
        Base poses (len(t), 3 or 7) in the same layout (quaternion normalised).
    """
    reaction = _Reaction(robot)
    planar = robot.nb == 3

    def f(tt: float, y: np.ndarray, k: int) -> np.ndarray:
        vb = reaction(theta(tt)) @ rates(tt, k)
        if planar:
            c, s = np.cos(y[2]), np.sin(y[2])
            return np.array([c * vb[0] - s * vb[1], s * vb[0] + c * vb[1], vb[2]])
        x, w = y[3:6], y[6]  # quaternion vector part and scalar
        rot = pin.Quaternion(w, *x).normalized().toRotationMatrix()
        om = vb[3:]
        dx = 0.5 * (w * om + np.cross(x, om))
        dw = -0.5 * float(x @ om)
        return np.concatenate([rot @ vb[:3], dx, [dw]])

    out = np.empty((len(t), len(y0)))
    y = np.array(y0, dtype=float)
    out[0] = y
    for k in range(len(t) - 1):
        move = float(np.linalg.norm(theta(t[k + 1]) - theta(t[k])))
        m = max(1, int(np.ceil(move / 0.01)))
        h = (t[k + 1] - t[k]) / m
        for i in range(m):
            s = t[k] + i * h
            k1 = f(s, y, k)
            k2 = f(s + 0.5 * h, y + 0.5 * h * k1, k)
            k3 = f(s + 0.5 * h, y + 0.5 * h * k2, k)
            k4 = f(s + h, y + h * k3, k)
            y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not planar:
            y[3:] /= np.linalg.norm(y[3:])
        out[k + 1] = y
    return out


def pose_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference of base poses (positions [m], yaw [rad] or quaternion, sign-free)."""
    if a.shape[1] == 3:
        return float(np.abs(a - b).max())
    pos = np.abs(a[:, :3] - b[:, :3]).max()
    dots = np.abs(np.sum(a[:, 3:] * b[:, 3:], axis=1)).clip(max=1.0)
    return float(max(pos, (2.0 * np.arccos(dots)).max()))


def joint_path_of(traj: Trajectory, kind: str):
    """θ(t), θ̇(t) of a trajectory: straight edges (polyline) or cubic Hermite (else)."""
    t, th, rates = traj.t, traj.joints, traj.joint_rates
    if kind == "polyline":

        def theta(tt):
            return np.array([np.interp(tt, t, th[:, k]) for k in range(th.shape[1])])

        def rate(tt, k):
            return (th[k + 1] - th[k]) / (t[k + 1] - t[k])

        return theta, rate
    spline = CubicHermiteSpline(t, th, rates, axis=0)
    d1 = spline.derivative()
    return spline, lambda tt, k: d1(tt)


def torques_independent(robot, q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """Joint torques from full RNEA with the base acceleration that zeroes the base wrench."""
    model, nb = robot.model, robot.nb
    data = model.createData()
    a0 = np.concatenate([np.zeros(nb), acc])
    r0 = pin.rnea(model, data, q, v, a0).copy()
    m_bb = np.empty((nb, nb))
    for k in range(nb):
        e = a0.copy()
        e[k] += 1.0
        m_bb[:, k] = pin.rnea(model, data, q, v, e)[:nb] - r0[:nb]
    a_b = -np.linalg.solve(m_bb, r0[:nb])
    full = pin.rnea(model, data, q, v, np.concatenate([a_b, acc]))
    assert np.abs(full[:nb]).max() < 1e-8 * (1.0 + np.abs(full).max())  # zero base wrench
    return full[nb:].copy()


# ------------------------------------------------------------------------ acceptance
@pytest.mark.parametrize(("case", "method"), CASES)
def test_rest_to_rest_within_limits(case, method):
    """The retimed path starts and ends at rest and keeps |θ̇| and |τ| within the URDF limits.

    Torques are recomputed independently (full RNEA, zero base wrench) from the result's
    accelerations at every sample, and ABA with those torques gives back the accelerations.
    """
    sc, _, traj = planned(case, method)
    res = retimed(case, method)
    assert res.status is RetimeStatus.OK, res.message
    robot = sc.robot
    out = res.trajectory
    assert np.all(out.joint_rates[0] == 0.0) and np.all(out.joint_rates[-1] == 0.0)
    assert np.all(out.v[0] == 0.0) and np.all(out.v[-1] == 0.0)  # base at rest too
    vel = robot.model.velocityLimit[robot.nb :]
    eff = robot.model.effortLimit[robot.nb :]
    assert np.all(np.abs(out.joint_rates) <= vel)
    assert np.all(res.peak_rate <= vel) and np.all(res.peak_torque <= eff)
    data = robot.model.createData()
    for q, v, acc, tau in zip(out.q, out.v, res.accelerations, res.torques, strict=True):
        ref = torques_independent(robot, q, v, acc)
        np.testing.assert_allclose(tau, ref, rtol=1e-7, atol=1e-7)
        assert np.all(np.abs(ref) <= eff)
        a = pin.aba(robot.model, data, q, v, np.concatenate([np.zeros(robot.nb), ref]))
        np.testing.assert_allclose(a[robot.nb :], acc, rtol=1e-7, atol=1e-6)
    # It ends where the plan ended, in the joint space.
    np.testing.assert_allclose(out.joints[-1], traj.joints[-1], atol=1e-12)
    np.testing.assert_allclose(out.joints[0], traj.joints[0], atol=1e-12)


@pytest.mark.parametrize(("case", "method"), CASES)
def test_base_path_kept(case, method):
    """An independent zero-momentum replay agrees with the base path within 1e-6.

    After: replaying the output's own joint path reproduces its base poses. Before vs after:
    replaying the input's joint path gives, at the input's states, the output's base poses
    (the output passes through every input state). The planner's stored base agrees with the
    replay of its joint path within 1e-6 for RRT (straight edges); OVF/APF store 1 ms RK4
    states of the full dynamics, whose cubic interpolation is only accurate to ~1e-5 where
    the torque switches: that is checked at 5e-5.
    """
    sc, _, traj = planned(case, method)
    res = retimed(case, method)
    robot, out = sc.robot, res.trajectory
    kind = joint_path_kind(traj)
    assert kind == ("polyline" if method == "rrt" else "hermite")
    # after: the output's own joint path
    th_o, rt_o = joint_path_of(out, "hermite")
    after = replay_base(robot, out.t, th_o, rt_o, out.base_pose[0])
    assert pose_error(after, out.base_pose) < 1e-6
    # before: the input's joint path, compared at the input states found in the output
    th_i, rt_i = joint_path_of(traj, kind)
    before = replay_base(robot, traj.t, th_i, rt_i, traj.base_pose[0])
    idx = [int(np.argmin(np.linalg.norm(out.joints - th, axis=1))) for th in traj.joints]
    moved = np.linalg.norm(out.joints[idx] - traj.joints, axis=1)
    hit = moved < 1e-12  # states of the input the output passes through
    assert hit.sum() >= 2
    assert pose_error(before[hit], out.base_pose[idx][hit]) < 1e-6
    stored = pose_error(before, traj.base_pose)
    assert stored < (1e-6 if method == "rrt" else 5e-5)


def test_tf_scaling_and_too_short():
    """t_f = 2 T* halves the peak rates and quarters the torques; t_f < T* is a status."""
    sc, _, traj = planned("case1", "ovf")
    opt = retimed("case1", "ovf")
    slow = retime(sc.robot, traj, 2.0 * opt.duration_s)
    assert slow.ok and slow.mode == "t_f"
    assert slow.trajectory.duration == pytest.approx(2.0 * opt.duration_s, rel=1e-12)
    np.testing.assert_allclose(slow.peak_rate, opt.peak_rate / 2.0, rtol=1e-9)
    np.testing.assert_allclose(slow.peak_torque, opt.peak_torque / 4.0, rtol=1e-9)
    np.testing.assert_allclose(slow.trajectory.q, opt.trajectory.q, atol=1e-12)  # same path
    short = retime(sc.robot, traj, 0.5 * opt.duration_s)
    assert short.status is RetimeStatus.TF_TOO_SHORT and short.trajectory is None
    assert "time-optimal" in short.message
    doc = short.to_dict()
    assert doc["status"] == "tf_too_short" and doc["optimal_duration_s"] > 0


def test_unlimited_joints():
    """Zero limits are unlimited: no time-optimal law, but a given t_f still works."""
    sc, _, traj = planned("case3", "ovf")
    n = sc.robot.n_joints
    none = JointLimits(np.zeros(n), np.zeros(n), sc.robot.joint_names)
    res = retime(sc.robot, traj, limits=none)
    assert res.status is RetimeStatus.NO_LIMITS
    assert res.to_dict()["unlimited"]["velocity"] == list(sc.robot.joint_names)
    timed = retime(sc.robot, traj, 3.0, limits=none)
    assert timed.ok and timed.trajectory.duration == pytest.approx(3.0)
    assert np.all(timed.trajectory.joint_rates[-1] == 0.0)
    only_velocity = JointLimits(np.full(n, 2.0), np.zeros(n), sc.robot.joint_names)
    res = retime(sc.robot, traj, limits=only_velocity)
    assert res.ok and np.all(res.peak_rate <= 2.0) and res.to_dict()["unlimited"]["effort"]
    only_effort = JointLimits(np.zeros(n), np.full(n, 5.0), sc.robot.joint_names)
    res = retime(sc.robot, traj, limits=only_effort)
    assert res.ok and np.all(res.peak_torque <= 5.0) and res.to_dict()["unlimited"]["velocity"]
    assert np.all(np.abs(res.torques) <= 5.0)


def test_time_law_sample_matches_output():
    """The time law sampled at the output times gives the output's joints and rates."""
    _, _, _ = planned("case1", "rrt")
    res = retimed("case1", "rrt")
    out = res.trajectory
    for k in range(0, len(out), 7):
        th, rate, _ = res.law.sample(out.t[k])
        np.testing.assert_allclose(th, out.joints[k], atol=1e-10)
        np.testing.assert_allclose(rate, out.joint_rates[k], atol=1e-8)
    th, rate, acc = res.law.sample(out.t[-1] + 1.0)  # after the end: at rest
    np.testing.assert_allclose(th, out.joints[-1], atol=1e-12)
    assert np.all(rate == 0.0) and np.all(acc == 0.0)


def test_bad_input():
    """A negative t_f, a trajectory of another robot or an unknown path kind raise."""
    sc, _, traj = planned("case3", "ovf")
    with pytest.raises(TrajectoryError, match="t_f"):
        retime(sc.robot, traj, -1.0)
    with pytest.raises(TrajectoryError, match="path kind"):
        retime(sc.robot, traj, path_kind="spline")
    other = load_scenario("spatial_demo").robot
    with pytest.raises(TrajectoryError, match="does not match"):
        retime(other, traj)


@pytest.mark.parametrize("velocity", [1e5, 1e6, 1e12, 0.0])
@pytest.mark.parametrize("t_f", [None, 20.0])
def test_huge_or_zero_velocity_limits_still_retime(velocity, t_f):
    """Velocity limits of 1e6 rad/s and more, or 0 (unlimited), retime like 1e5 does.

    TOPP-RA's solver failed on such bounds (limits_infeasible, no file); it now sees at most
    1e5 rad/s. The effort limits (100 N m) bind: the law is rest to rest, within them, and the
    same as with a 1e5 rad/s limit.
    """
    sc, result, _ = planned("case1", "ovf")
    robot = sc.robot
    efforts = robot.model.effortLimit[robot.nb :].copy()
    limits = JointLimits(np.full(robot.n_joints, velocity), efforts, robot.joint_names)
    res = retime(robot, result.trajectory, t_f, limits=limits)
    assert res.status is RetimeStatus.OK, res.message
    rates = res.trajectory.joint_rates
    np.testing.assert_array_equal(rates[[0, -1]], 0.0)
    assert np.all(res.peak_torque <= efforts * (1 + 1e-9))
    ref = retime(robot, result.trajectory, t_f, limits=JointLimits(
        np.full(robot.n_joints, 1e5), efforts, robot.joint_names))  # fmt: skip
    assert res.duration_s == pytest.approx(ref.duration_s, rel=1e-6)
