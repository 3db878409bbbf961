"""Physics tests of :mod:`ovf_pin.model`: conservation laws, Jacobians, dynamics, kinematics.

Cross-checks use answers the library does not compute itself: momenta summed body by body,
finite differences on the configuration manifold (``pin.integrate``), an independent planar
Lagrangian model of Rybus (2022), eqs. (9)-(23), built from the URDF parsed with ``xml.etree``,
and closed-form forward kinematics.
"""

from __future__ import annotations

import functools
import math
import re
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovf_pin import FreeFloatingRobot, LinkPoint
from ovf_pin.errors import ConfigurationError, ModelError

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"
PLANAR_URDF = URDF_DIR / "planar_2dof.urdf"
SPATIAL_URDF = URDF_DIR / "spatial_3dof.urdf"

HYPOTHESIS = settings(max_examples=40, deadline=None)


@functools.cache
def planar_robot() -> FreeFloatingRobot:
    return FreeFloatingRobot(PLANAR_URDF, base="planar", ee_frame="end_effector")


@functools.cache
def spatial_robot() -> FreeFloatingRobot:
    return FreeFloatingRobot(SPATIAL_URDF, base="free_flyer", ee_frame="tool")


ROBOTS = {"planar": planar_robot, "spatial": spatial_robot}


@pytest.fixture(params=sorted(ROBOTS))
def robot(request: pytest.FixtureRequest) -> FreeFloatingRobot:
    return ROBOTS[request.param]()


# ---------------------------------------------------------------------------------- helpers
def random_base_pose(robot: FreeFloatingRobot, rng: np.random.Generator) -> np.ndarray:
    """A base pose: (x, y, yaw) planar, (x, y, z, qx, qy, qz, qw) spatial (unnormalized)."""
    if robot.dim == 2:
        return np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi)])
    return np.concatenate([rng.uniform(-1.0, 1.0, 3), rng.normal(size=4)])


def random_configuration(robot: FreeFloatingRobot, rng: np.random.Generator) -> np.ndarray:
    joints = rng.uniform(0.9 * robot.lower_limits, 0.9 * robot.upper_limits)
    return robot.configuration(random_base_pose(robot, rng), joints)


class BodySums(NamedTuple):
    """Sums over the bodies of a state, world frame."""

    linear: np.ndarray  # (3,) linear momentum [kg m/s]
    angular: np.ndarray  # (3,) angular momentum about the world origin [kg m^2/s]
    com: np.ndarray  # (3,) system centre of mass [m]
    link_scale: float  # sum over the arm links (not the satellite) of m_i |v_ci| [kg m/s]


def body_momenta(robot: FreeFloatingRobot, q: np.ndarray, v: np.ndarray) -> BodySums:
    """Momenta and CoM summed body by body, without ``robot.momentum``.

    From Pinocchio forward kinematics (data.oMi, local data.v): P = sum m_i v_ci and
    L = sum (R_i I_i R_i^T omega_i + c_i x m_i v_ci), eq. (9) written per body.
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    lin, ang, first_moment, mass, link_scale = np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 0.0
    for j in range(1, model.njoints):
        body = model.inertias[j]
        rot = data.oMi[j].rotation
        c = data.oMi[j].act(body.lever)  # CoM, world [m]
        vel = data.v[j]  # local frame of joint j
        omega = rot @ vel.angular
        v_c = rot @ (vel.linear + np.cross(vel.angular, body.lever))
        lin += body.mass * v_c
        ang += rot @ body.inertia @ rot.T @ omega + np.cross(c, body.mass * v_c)
        first_moment += body.mass * c
        mass += body.mass
        if j >= 2:  # joint 1 carries the satellite
            link_scale += body.mass * float(np.linalg.norm(v_c))
    return BodySums(lin, ang, first_moment / mass, link_scale)


def wrap(angle: np.ndarray | float) -> np.ndarray:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def rot2(angle):
    """2D rotation matrix; works on complex angles (complex-step differentiation)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def perp(p):
    """The planar cross product z x p = (-p_y, p_x)."""
    return np.array([-p[1], p[0]])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix (3, 3) about a unit axis."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def quaternion_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), normalized here."""
    x, y, z, w = np.asarray(quat) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# ------------------------------------------------------------------- URDF, read by hand
def _floats(element: ET.Element | None, attribute: str, default: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    return np.array([float(x) for x in text.split()])


@dataclass(frozen=True)
class UrdfJoint:
    """A joint of a serial URDF chain, read with xml.etree."""

    name: str
    kind: str
    origin: np.ndarray  # (3,) [m], in the parent link frame
    axis: np.ndarray  # (3,)
    child: str


@dataclass(frozen=True)
class UrdfBody:
    """Inertial data of a link: mass [kg], CoM in the link frame [m], inertia about the CoM."""

    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) [kg m^2]


def read_serial_urdf(path: Path) -> tuple[UrdfBody, list[UrdfJoint], dict[str, UrdfBody]]:
    """Root-link body, the chain of joints from the root outwards, and every link's body."""
    root = ET.parse(path).getroot()
    bodies = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            bodies[link.get("name")] = UrdfBody(0.0, np.zeros(3), np.zeros((3, 3)))
            continue
        origin = inertial.find("origin")
        assert not np.any(_floats(origin, "rpy", "0 0 0")), "rotated inertia frames unsupported"
        t = inertial.find("inertia")
        ixx, ixy, ixz, iyy, iyz, izz = (float(t.get(k)) for k in "ixx ixy ixz iyy iyz izz".split())
        bodies[link.get("name")] = UrdfBody(
            float(inertial.find("mass").get("value")),
            _floats(origin, "xyz", "0 0 0"),
            np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]),
        )
    by_parent = {j.find("parent").get("link"): j for j in root.findall("joint")}
    children = {j.find("child").get("link") for j in root.findall("joint")}
    (root_link,) = [name for name in bodies if name not in children]
    chain, link = [], root_link
    while link in by_parent:
        j = by_parent[link]
        origin = j.find("origin")
        assert not np.any(_floats(origin, "rpy", "0 0 0")), "rotated joint frames unsupported"
        chain.append(
            UrdfJoint(
                j.get("name"),
                j.get("type"),
                _floats(origin, "xyz", "0 0 0"),
                _floats(j.find("axis"), "xyz", "1 0 0"),
                j.find("child").get("link"),
            )
        )
        link = chain[-1].child
    return bodies[root_link], chain, bodies


def urdf_points(path: Path, base_position, base_rotation, joints) -> np.ndarray:
    """Joint origins P_1..P_n and the tip of the chain (n+1, 3), world, composed by hand."""
    _, chain, _ = read_serial_urdf(path)
    p, rot, pts, moving = np.asarray(base_position, float), base_rotation, [], iter(joints)
    for joint in chain:
        p = p + rot @ joint.origin
        pts.append(p)
        if joint.kind != "fixed":
            rot = rot @ rotation_about(joint.axis, next(moving))
    return np.array(pts)


class PlanarLagrangian:
    """Planar satellite + serial arm, written from Rybus (2022), eqs. (9)-(23).

    Generalized coordinates x = (x_s, y_s, psi, theta_1..theta_n) in the world frame, rates
    xd = dx/dt. The kinetic energy T = 1/2 sum (m |v_c|^2 + I omega^2) (eq. 18) gives
    M = sum m J_c^T J_c + I J_w^T J_w (eq. 21) with J_c differentiated by hand; the Coriolis
    and centrifugal forces come from the Christoffel symbols, with dM/dx by complex-step
    differentiation (exact to rounding, M being analytic in x). Then
    xdd = M^-1 (Q - C xd), Q = (0, 0, 0, u) (eqs. 22, 23).
    """

    def __init__(self, path: Path):
        satellite, chain, bodies = read_serial_urdf(path)
        moving = [j for j in chain if j.kind != "fixed"]
        assert all(j.kind == "revolute" and np.allclose(j.axis, [0, 0, 1]) for j in moving)
        self.satellite = (satellite.mass, satellite.inertia[2, 2], satellite.com[:2])
        self.mount = moving[0].origin[:2]  # P_m in the satellite frame [m]
        self.links = [
            (bodies[j.child].mass, bodies[j.child].inertia[2, 2], bodies[j.child].com[:2])
            for j in moving
        ]
        # From joint k to the next joint (or the end effector), in link k's frame [m].
        self.ends = [j.origin[:2] for j in chain[1:]]
        self.n = len(moving)

    def points(self, x) -> list:
        """Joint positions P_1..P_n and P_ee, world [m] (eq. 4)."""
        psi, theta = x[2], x[3:]
        p = x[:2] + rot2(psi) @ self.mount
        pts, phi = [p], psi
        for k in range(self.n):
            phi = phi + theta[k]
            p = p + rot2(phi) @ self.ends[k]
            pts.append(p)
        return pts

    def mass_matrix(self, x) -> np.ndarray:
        """M(x) (n+3, n+3) of eq. (21) in world coordinates."""
        nx = 3 + self.n
        r, psi, theta = x[:2], x[2], x[3:]
        m, inertia, com = self.satellite
        jc = np.zeros((2, nx), dtype=x.dtype)
        jc[:, :2] = np.eye(2)
        jc[:, 2] = perp(rot2(psi) @ com)
        jw = np.zeros(nx)
        jw[2] = 1.0
        M = m * jc.T @ jc + inertia * np.outer(jw, jw)
        pts = self.points(x)
        phi = psi
        for k, (m, inertia, com) in enumerate(self.links):
            phi = phi + theta[k]
            c = pts[k] + rot2(phi) @ com  # CoM of link k, world [m]
            jc = np.zeros((2, nx), dtype=x.dtype)
            jc[:, :2] = np.eye(2)
            jc[:, 2] = perp(c - r)  # d c / d psi: rotation about the satellite origin
            for i in range(k + 1):
                jc[:, 3 + i] = perp(c - pts[i])  # d c / d theta_i: rotation about P_i
            jw = np.zeros(nx)
            jw[2] = 1.0
            jw[3 : 4 + k] = 1.0
            M = M + m * jc.T @ jc + inertia * np.outer(jw, jw)
        return M

    def acceleration(self, x: np.ndarray, xd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Accelerations xdd (n+3,) from eq. (23)."""
        nx = 3 + self.n
        step = 1e-30
        dM = np.array([self.mass_matrix(x + 1j * step * e).imag / step for e in np.eye(nx)])
        # (C xd)_i = sum_jk (dM_ij/dx_k - 1/2 dM_jk/dx_i) xd_j xd_k; dM[k] = dM/dx_k.
        c_xd = np.einsum("kij,j,k->i", dM, xd, xd) - 0.5 * np.einsum("ijk,j,k->i", dM, xd, xd)
        q_gen = np.concatenate([np.zeros(3), u])
        return np.linalg.solve(self.mass_matrix(x), q_gen - c_xd)


@functools.cache
def planar_lagrangian() -> PlanarLagrangian:
    return PlanarLagrangian(PLANAR_URDF)


def pinocchio_state(robot: FreeFloatingRobot, x: np.ndarray, xd: np.ndarray):
    """(q, v) of the world-coordinate planar state (x, xd): base velocity into the base frame."""
    q = robot.configuration(x[:3], x[3:], check=False)
    v = np.concatenate([rot2(x[2]).T @ xd[:2], xd[2:]])
    return q, v


def world_acceleration(yaw: float, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """d/dt of (x_s, y_s, psi, theta) rates from Pinocchio's base-frame (v, a) at yaw [rad].

    d/dt (R v_l) = R (a_l + omega x v_l), omega x v_l = omega (-vy_l, vx_l).
    """
    lin = rot2(yaw) @ (a[:2] + v[2] * perp(v[:2]))
    return np.concatenate([lin, a[2:]])


# ------------------------------------------------------------ 1. momentum and fixed CoM
@pytest.mark.parametrize(
    ("name", "seed", "momentum_bound"),
    [("planar", 11, 1e-8), ("spatial", 12, 3e-8)],
)
def test_momentum_stays_zero_and_com_fixed_under_random_torques(name, seed, momentum_bound):
    """From rest, joint torques alone keep momentum at zero and the system CoM fixed.

    2 s at dt = 1 ms of ``rk4_step`` with piecewise-constant random torques (new every 50 ms,
    |u| in [1, 5] N m, random sign). Momentum is summed body by body (not trusting
    ``robot.momentum``) and also read from ``robot.momentum``; both must stay below
    ``momentum_bound`` times the largest ``link_momentum_scale`` seen (angular momentum
    divided by the arm reach [m]). Measured (RK4 truncation, it falls 16x per halved dt):
    planar 2.0e-10 (link scale up to 4.6 kg m/s), bound 1e-8; spatial 5.8e-10 (6.2 kg m/s),
    bound 3e-8. The CoM moves < 1e-8 m (measured 1.3e-11 m planar, 3.3e-11 m spatial)
    while the base itself moves ~3.5 cm.
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(seed)
    q = random_configuration(robot, rng)
    v = np.zeros(robot.nv)
    reach = np.linalg.norm(robot.points(q)[0] - robot.split(q)[0][: robot.dim]) + float(
        np.sum(robot.link_lengths)
    )
    base0 = robot.split(q)[0][: robot.dim]
    com0 = robot.center_of_mass(q)
    com0_indep = body_momenta(robot, q, v).com
    worst_p = worst_l = worst_lib = scale = com_drift = 0.0
    dt, period = 1e-3, 50  # [s], steps per torque
    for step in range(2000):
        if step % period == 0:
            u = rng.uniform(1.0, 5.0, robot.n_joints) * rng.choice([-1.0, 1.0], robot.n_joints)
        q, v = robot.rk4_step(q, v, u, dt)
        lin, ang, com, _ = body_momenta(robot, q, v)
        lib = robot.momentum(q, v)
        scale = max(scale, robot.link_momentum_scale(q, v))
        worst_p = max(worst_p, np.linalg.norm(lin))
        worst_l = max(worst_l, np.linalg.norm(ang) / reach)
        worst_lib = max(worst_lib, np.linalg.norm(lib.linear), np.linalg.norm(lib.angular) / reach)
        com_drift = max(
            com_drift,
            np.linalg.norm(robot.center_of_mass(q) - com0),
            np.linalg.norm(com - com0_indep),
        )
    assert scale > 1.0  # [kg m/s]: the links really moved, so the bound is not vacuous
    assert np.linalg.norm(robot.split(q)[0][: robot.dim] - base0) > 1e-3  # reaction [m]
    assert worst_p <= momentum_bound * scale
    assert worst_l <= momentum_bound * scale
    assert worst_lib <= momentum_bound * scale
    assert com_drift < 1e-8
    np.testing.assert_allclose(com0, com0_indep, atol=1e-14)


@pytest.mark.parametrize(("name", "seed"), [("planar", 21), ("spatial", 22)])
def test_nonzero_momentum_is_conserved_and_com_moves_uniformly(name, seed):
    """With a moving base, momentum stays constant and the CoM moves at P / m_total.

    0.5 s of ``rk4_step`` at dt = 1 ms with random torques from a random state. Checks the
    world-frame base velocity handling: ``robot.momentum`` equals the body-by-body sum, and
    both stay at their initial value within 1e-9 of the link momentum scale (measured
    8e-12 planar, 1.4e-11 spatial); the CoM follows c0 + P t / m within 1e-11 m (measured
    1.1e-13 m); and
    ``link_momentum_scale`` equals sum m_i |v_ci| over the arm links.
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(seed)
    q = random_configuration(robot, rng)
    v = rng.uniform(-0.5, 0.5, robot.nv)
    lin0, ang0, com0, _ = body_momenta(robot, q, v)
    lib = robot.momentum(q, v)
    np.testing.assert_allclose(lib.linear, lin0, atol=1e-12)
    np.testing.assert_allclose(lib.angular, ang0, atol=1e-12)
    assert np.linalg.norm(lin0) > 1.0 and np.linalg.norm(ang0) > 0.1
    dt, steps, scale = 1e-3, 500, 0.0
    for step in range(steps):
        if step % 50 == 0:
            u = rng.uniform(-3.0, 3.0, robot.n_joints)
        q, v = robot.rk4_step(q, v, u, dt)
        scale = max(scale, robot.link_momentum_scale(q, v))
    lin, ang, com, link_scale = body_momenta(robot, q, v)
    lib = robot.momentum(q, v)
    assert robot.link_momentum_scale(q, v) == pytest.approx(link_scale, rel=1e-12)
    assert np.linalg.norm(lin - lin0) <= 1e-9 * scale
    assert np.linalg.norm(ang - ang0) <= 1e-9 * scale
    np.testing.assert_allclose(lib.linear, lin, atol=1e-12)
    np.testing.assert_allclose(lib.angular, ang, atol=1e-12)
    expected_com = com0 + lin0 * (steps * dt) / robot.total_mass
    assert np.linalg.norm(com - expected_com) < 1e-11
    assert np.linalg.norm(robot.center_of_mass(q) - expected_com) < 1e-11


# ------------------------------------------------------ 2. generalized Jacobian, eq. (16)
def _where_cases() -> list:
    """(robot name, point) pairs: the end effector and points on the first and last links."""
    cases = []
    for name, n in (("planar", 2), ("spatial", 3)):
        points = [None, LinkPoint(0, 0.0), LinkPoint(0, 0.5), LinkPoint(0, 1.0)]
        points += [LinkPoint(n - 1, 0.3), LinkPoint(n - 1, 1.0)]
        for where in points:
            label = "ee" if where is None else f"link{where.link}-s{where.s}"
            cases.append(pytest.param(name, where, id=f"{name}-{label}"))
    return cases


def _position(robot: FreeFloatingRobot, q: np.ndarray, where: LinkPoint | None) -> np.ndarray:
    if where is None:
        return robot.ee_position(q)
    return robot.kinematics(q).point(where)


def _central_difference(robot, q, v, where, h=1e-5):
    """d/dt of a point's position along q(t) = q exp(t v), by central differences [m/s]."""
    plus = _position(robot, pin.integrate(robot.model, q, v * h), where)
    minus = _position(robot, pin.integrate(robot.model, q, -v * h), where)
    return (plus - minus) / (2.0 * h)


@pytest.mark.parametrize(("name", "where"), _where_cases())
def test_generalized_jacobian_matches_finite_differences(name, where):
    """J_D(q) theta_dot is the point's velocity along the zero-momentum motion (eq. 16).

    v = robot.velocity(q, theta_dot) (base from eq. 15), q(h) = q exp(h v); the central
    difference with h = 1e-5 agrees to 1e-9 m/s (measured up to 3e-11).
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(zlib.crc32(f"{name} {where}".encode()))
    for _ in range(4):
        q = random_configuration(robot, rng)
        rates = rng.uniform(-1.0, 1.0, robot.n_joints)
        v = robot.velocity(q, rates)
        expected = _central_difference(robot, q, v, where)
        np.testing.assert_allclose(
            robot.generalized_jacobian(q, where) @ rates, expected, atol=1e-9
        )
        np.testing.assert_allclose(
            robot.kinematics(q).generalized_jacobian(where) @ rates, expected, atol=1e-9
        )


@pytest.mark.parametrize(("name", "where"), _where_cases())
def test_point_jacobian_matches_finite_differences_for_any_velocity(name, where):
    """Kinematics.point_jacobian(where) @ v is the point's velocity for any v (base frame).

    Random v including base velocity (not zero-momentum); h = 1e-5, tolerance 1e-9 m/s.
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(zlib.crc32(f"{name} {where} any".encode()))
    for _ in range(3):
        q = random_configuration(robot, rng)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        expected = _central_difference(robot, q, v, where)
        np.testing.assert_allclose(
            robot.kinematics(q).point_jacobian(where) @ v, expected, atol=1e-9
        )


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_point_on_first_link_moves_when_last_joint_moves(name):
    """Through the base reaction, the last joint moves a point on link 0 (J_D column != 0).

    The fixed-base column is exactly zero; the generalized one is not (measured norms over
    200 random configurations >= 1.2e-3 m/rad, asserted > 1e-4 here), and finite
    differences along v = velocity(q, e_n) confirm the motion.
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(7)
    where = LinkPoint(0, 0.5)
    e_last = np.zeros(robot.n_joints)
    e_last[-1] = 1.0
    for _ in range(5):
        q = random_configuration(robot, rng)
        kin = robot.kinematics(q)
        np.testing.assert_array_equal(kin.point_jacobian(where)[:, -1], 0.0)
        column = robot.generalized_jacobian(q, where)[:, -1]
        assert np.linalg.norm(column) > 1e-4
        moved = _central_difference(robot, q, robot.velocity(q, e_last), where)
        np.testing.assert_allclose(moved, column, atol=1e-9)


@pytest.mark.parametrize(("name", "where"), _where_cases())
def test_point_jacobian_matches_pinocchio_frame_jacobian(name, where):
    """Kinematics.point_jacobian equals pin.getFrameJacobian (LOCAL_WORLD_ALIGNED, linear rows).

    The frame is SE3(I, robot.link_point_local(where)) on joint robot.joint_id(link), or the
    end-effector frame; columns of joints after the link are zero in both.
    """
    robot = ROBOTS[name]()
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = random_configuration(robot, rng)
        pin.computeJointJacobians(model, data, q)
        if where is None:
            frame_id = model.getFrameId(robot.ee_frame)
            ref = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
        else:
            placement = pin.SE3(np.eye(3), robot.link_point_local(where))
            joint = robot.joint_id(where.link)
            ref = pin.getFrameJacobian(model, data, joint, placement, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(
            robot.kinematics(q).point_jacobian(where), ref[: robot.dim], atol=1e-12
        )


# ------------------------------------------------------- 3. zero-momentum base, eq. (15)
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_zero_momentum_velocity_has_zero_momentum(name):
    """robot.velocity(q, theta_dot) carries zero momentum (body-by-body sum), eq. (15).

    |P| and |L| / 1 m below 1e-13 of the link momentum scale (measured 9e-16);
    zero_momentum_base_velocity gives the same base part.
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(31)
    for _ in range(5):
        q = random_configuration(robot, rng)
        rates = rng.uniform(-1.5, 1.5, robot.n_joints)
        v = robot.velocity(q, rates)
        lin, ang, _, link_scale = body_momenta(robot, q, v)
        scale = robot.link_momentum_scale(q, v)
        assert scale == pytest.approx(link_scale, rel=1e-12)
        assert scale > 0.05
        assert np.linalg.norm(lin) <= 1e-13 * scale
        assert np.linalg.norm(ang) <= 1e-13 * scale
        np.testing.assert_array_equal(v[robot.nb :], rates)
        np.testing.assert_allclose(
            robot.zero_momentum_base_velocity(q, rates), v[: robot.nb], atol=1e-14
        )


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_zero_momentum_base_velocity_solves_independent_momentum_equations(name):
    """The base velocity of eq. (15) is the solution of (P, L) = 0 built body by body.

    Momentum is linear in v; its matrix (columns = momentum of unit velocities) is assembled
    with the body-by-body sum, the base block solved for -A_m theta_dot.
    """
    robot = ROBOTS[name]()
    rows = [0, 1, 5] if robot.dim == 2 else list(range(6))  # Px, Py, Lz for a planar system
    rng = np.random.default_rng(32)
    for _ in range(5):
        q = random_configuration(robot, rng)
        rates = rng.normal(size=robot.n_joints)
        columns = [np.concatenate(body_momenta(robot, q, e)[:2]) for e in np.eye(robot.nv)]
        a = np.array(columns).T[rows]
        v_base = np.linalg.solve(a[:, : robot.nb], -a[:, robot.nb :] @ rates)
        np.testing.assert_allclose(robot.zero_momentum_base_velocity(q, rates), v_base, atol=1e-12)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_world_base_velocity_round_trip(name):
    """base_velocity_world inverts velocity(q, rates, base_velocity_world).

    The world base velocity is also the finite-difference rate of the base position and
    orientation (yaw, or log(R(+h) R(-h)^T) / 2h in 3D).
    """
    robot = ROBOTS[name]()
    rng = np.random.default_rng(33)
    for _ in range(5):
        q = random_configuration(robot, rng)
        world = rng.normal(size=robot.nb)
        rates = rng.normal(size=robot.n_joints)
        v = robot.velocity(q, rates, world)
        np.testing.assert_allclose(robot.base_velocity_world(q, v), world, atol=1e-13)
        h = 1e-6
        plus = robot.split(pin.integrate(robot.model, q, v * h))[0]
        minus = robot.split(pin.integrate(robot.model, q, -v * h))[0]
        d = robot.dim
        np.testing.assert_allclose((plus - minus)[:d] / (2 * h), world[:d], atol=1e-8)
        if robot.dim == 2:
            assert wrap(plus[2] - minus[2]) / (2 * h) == pytest.approx(world[2], abs=1e-8)
        else:  # world angular velocity: log(R(+h) R(-h)^T) / 2h
            turn = quaternion_matrix(plus[3:]) @ quaternion_matrix(minus[3:]).T
            np.testing.assert_allclose(pin.log3(turn) / (2 * h), world[3:], atol=1e-8)


# ------------------------------------------- 4. dynamics against a planar Lagrangian model
def test_lagrangian_reads_the_paper_parameters():
    """The test's own URDF reader finds the parameters of Rybus (2022), Tables 1 and 2."""
    lag = planar_lagrangian()
    assert lag.satellite[:2] == (60.0, 1.875)
    np.testing.assert_array_equal(lag.mount, [0.4, 0.0])
    assert [link[:2] for link in lag.links] == [(4.5, 0.135), (1.5, 0.045)]
    np.testing.assert_array_equal([link[2] for link in lag.links], [[0.3, 0.0], [0.3, 0.0]])
    np.testing.assert_array_equal(lag.ends, [[0.6, 0.0], [0.6, 0.0]])


def test_forward_dynamics_matches_planar_lagrangian():
    """robot.forward_dynamics equals M^-1 (Q - C qd) of the independent Lagrangian model.

    Random states (|base rates| <= 1, |joint rates| <= 2, |u| <= 5 N m); Pinocchio's
    base-frame accelerations converted to world coordinates. Agreement 1e-12 relative to
    max(1, |xdd|) (measured 2.8e-14 absolute with |xdd| up to 44).
    """
    robot, lag = planar_robot(), planar_lagrangian()
    rng = np.random.default_rng(41)
    for _ in range(20):
        x = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1)])
        x = np.concatenate([x, rng.uniform(0.9 * robot.lower_limits, 0.9 * robot.upper_limits)])
        xd = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 2)])
        u = rng.uniform(-5, 5, 2)
        q, v = pinocchio_state(robot, x, xd)
        got = world_acceleration(x[2], v, robot.forward_dynamics(q, v, u))
        expected = lag.acceleration(x, xd, u)
        tol = 1e-12 * max(1.0, np.abs(expected).max())
        np.testing.assert_allclose(got, expected, rtol=0, atol=tol)


def test_zero_torque_from_rest_gives_zero_acceleration():
    """Free fall with no torque and no motion stays at rest (gravity is zero, eq. 18)."""
    robot = planar_robot()
    q = robot.configuration([0.3, -0.2, 0.5], [0.4, -1.0])
    np.testing.assert_array_equal(robot.forward_dynamics(q, np.zeros(5), np.zeros(2)), 0.0)


def _rk4(f, y: np.ndarray, dt: float) -> np.ndarray:
    k1 = f(y)
    k2 = f(y + 0.5 * dt * k1)
    k3 = f(y + 0.5 * dt * k2)
    k4 = f(y + dt * k3)
    return y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_rk4_trajectory_matches_planar_lagrangian():
    """rk4_step and an RK4 on the Lagrangian model's world coordinates end at the same state.

    0.5 s, dt = 5 ms, constant torques, random start with a moving base (it turns by 0.26
    rad). Final base pose, joints and world-frame rates agree within 1e-11 (measured
    1.2e-13 and 2.2e-13); the Lagrangian RK4 at dt = 0.5 ms differs by 2e-12. A manifold
    RK4 that skips the dexp^-1 map of the stage velocities is off by 8e-8 in the pose, so
    this checks rk4_step's handling of the base-frame velocity on SE(2).
    """
    robot, lag = planar_robot(), planar_lagrangian()
    rng = np.random.default_rng(3)
    x0 = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.5, 1.5, 2)])
    xd0 = rng.uniform(-1.0, 1.0, 5)
    u = rng.uniform(-3.0, 3.0, 2)
    dt, steps = 5e-3, 100

    def f(y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[5:], lag.acceleration(y[:5], y[5:], u)])

    y = np.concatenate([x0, xd0])
    q, v = pinocchio_state(robot, x0, xd0)
    for _ in range(steps):
        y = _rk4(f, y, dt)
        q, v = robot.rk4_step(q, v, u, dt)
    pose, joints = robot.split(q)
    assert abs(wrap(y[2] - x0[2])) > 0.1  # the base really turned and translated
    assert np.linalg.norm(y[:2] - x0[:2]) > 0.05
    np.testing.assert_allclose(pose[:2], y[:2], atol=1e-11)
    assert abs(wrap(pose[2] - y[2])) < 1e-11
    np.testing.assert_allclose(joints, y[3:5], atol=1e-11)
    rates = np.concatenate([robot.base_velocity_world(q, v), v[3:]])
    np.testing.assert_allclose(rates, y[5:], atol=1e-11)


# -------------------------------------------------------------------------- 5. kinematics
@pytest.mark.parametrize(
    ("joints", "ee"),
    [((0.982, -2.608), (0.700, -0.100)), ((1.14, -2.28), (0.901, 0.000))],
)
def test_end_effector_positions_of_the_paper_system(joints, ee):
    """The paper's system puts P_ee at these points [m] (within 1e-3), base at the origin.

    psi = 0, mount 0.4 m, links 0.6 m; P_1 is the mount point. (Rybus 2022, Section 4, pairs
    these joint vectors with the other case's P_ee: (1.14, -2.28) with [0.7, -0.1] and
    (0.982, -2.608) with [0.9, 0]; eq. (4) with Table 1 gives the pairing used here.)
    """
    robot = planar_robot()
    q = robot.configuration([0.0, 0.0, 0.0], joints)
    np.testing.assert_allclose(robot.ee_position(q), ee, atol=1e-3)
    np.testing.assert_allclose(robot.points(q)[0], [0.4, 0.0], atol=1e-15)


@HYPOTHESIS
@given(
    x=st.floats(-5, 5),
    y=st.floats(-5, 5),
    yaw=st.floats(-10, 10),
    t1=st.floats(-2.6, 2.6),
    t2=st.floats(-2.9, 2.9),
)
def test_planar_points_match_closed_form(x, y, yaw, t1, t2):
    """Joint positions and P_ee follow eq. (4) in closed form for any base pose.

    P_1 = r_s + R(psi) [0.4, 0], P_2 = P_1 + 0.6 u(psi + t1), P_ee = P_2 + 0.6 u(psi + t1 + t2)
    with u(a) = (cos a, sin a); the Lagrangian model's points (from the URDF) agree.
    """
    robot = planar_robot()
    q = robot.configuration([x, y, yaw], [t1, t2])
    p1 = np.array([x, y]) + rot2(yaw) @ [0.4, 0.0]
    p2 = p1 + 0.6 * np.array([math.cos(yaw + t1), math.sin(yaw + t1)])
    pee = p2 + 0.6 * np.array([math.cos(yaw + t1 + t2), math.sin(yaw + t1 + t2)])
    np.testing.assert_allclose(robot.points(q), [p1, p2, pee], atol=1e-12)
    np.testing.assert_allclose(
        planar_lagrangian().points(np.array([x, y, yaw, t1, t2])), [p1, p2, pee], atol=1e-12
    )
    np.testing.assert_allclose(robot.ee_position(q), pee, atol=1e-12)


def test_spatial_points_match_urdf_chain():
    """3D joint positions and the tool point equal the URDF chain composed by hand.

    Rodrigues rotations about the URDF axes; base rotation from the quaternion formula.
    """
    robot = spatial_robot()
    rng = np.random.default_rng(51)
    for _ in range(10):
        pose = random_base_pose(robot, rng)
        joints = rng.uniform(0.9 * robot.lower_limits, 0.9 * robot.upper_limits)
        q = robot.configuration(pose, joints)
        expected = urdf_points(SPATIAL_URDF, pose[:3], quaternion_matrix(pose[3:]), joints)
        np.testing.assert_allclose(robot.points(q), expected, atol=1e-12)
        np.testing.assert_allclose(robot.base_rotation(q), quaternion_matrix(pose[3:]), atol=1e-12)


@HYPOTHESIS
@given(
    pose=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3.14159, 3.14159)),
    joints=st.tuples(st.floats(-2.6, 2.6), st.floats(-2.9, 2.9)),
)
def test_planar_split_round_trips(pose, joints):
    """split(configuration(pose, joints)) returns pose and joints (yaw in (-pi, pi))."""
    robot = planar_robot()
    q = robot.configuration(pose, joints)
    got_pose, got_joints = robot.split(q)
    np.testing.assert_allclose(got_pose, pose, atol=1e-12)
    np.testing.assert_allclose(got_joints, joints, atol=0)
    np.testing.assert_allclose(robot.configuration(got_pose, got_joints), q, atol=1e-15)


@HYPOTHESIS
@given(
    position=st.tuples(*[st.floats(-5, 5)] * 3),
    quat=st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda t: np.linalg.norm(t) > 0.1),
    joints=st.tuples(st.floats(-3, 3), st.floats(-2.5, 2.5), st.floats(-2.8, 2.8)),
)
def test_spatial_split_round_trips(position, quat, joints):
    """split(configuration(pose, joints)) returns the pose with its quaternion normalized."""
    robot = spatial_robot()
    unit = np.array(quat) / np.linalg.norm(quat)
    q = robot.configuration([*position, *quat], joints)
    got_pose, got_joints = robot.split(q)
    np.testing.assert_allclose(got_pose, [*position, *unit], atol=1e-12)
    np.testing.assert_allclose(got_joints, joints, atol=0)
    np.testing.assert_allclose(robot.configuration(got_pose, got_joints), q, atol=1e-15)


def test_link_segments_are_consecutive_points(robot):
    """Row k of link_segments is [P_k, P_k+1]: consecutive points from P_1 to P_ee.

    Each segment is as long as the URDF link (planar: 0.6 m, 0.6 m).
    """
    rng = np.random.default_rng(52)
    for _ in range(5):
        q = random_configuration(robot, rng)
        seg = robot.link_segments(q)
        pts = robot.points(q)
        assert seg.shape == (robot.n_joints, 2, robot.dim)
        np.testing.assert_array_equal(seg[1:, 0], seg[:-1, 1])
        np.testing.assert_array_equal(seg[:, 0], pts[:-1])
        np.testing.assert_array_equal(seg[:, 1], pts[1:])
        lengths = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        np.testing.assert_allclose(lengths, robot.link_lengths, atol=1e-12)
    if robot.dim == 2:
        np.testing.assert_allclose(robot.link_lengths, [0.6, 0.6], atol=1e-15)


# --------------------------------------------------------------------------- 6. bad input
PLANAR_TEXT = PLANAR_URDF.read_text()
JOINT2_ORIGIN_AXIS = '<origin xyz="0.6 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>'
EXTRA_ARM_ON_SATELLITE = """
  <joint name="second_arm" type="revolute">
    <parent link="satellite"/>
    <child link="second_link"/>
    <origin xyz="-0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="10"/>
  </joint>
  <link name="second_link">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
</robot>"""


def write_variant(tmp_path: Path, old: str, new: str, name: str = "variant.urdf") -> Path:
    """The planar URDF with one text replacement (which must happen), written to tmp_path."""
    assert PLANAR_TEXT.count(old) == 1, old
    path = tmp_path / name
    path.write_text(PLANAR_TEXT.replace(old, new))
    return path


def test_missing_urdf_raises_model_error(tmp_path):
    """A URDF path that does not exist: ModelError naming the file."""
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelError, match=r"URDF file not found.*nowhere\.urdf"):
        FreeFloatingRobot(missing)


def test_malformed_urdf_raises_model_error(tmp_path):
    """Broken XML: ModelError saying the URDF cannot be parsed."""
    path = tmp_path / "broken.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="x"><link name="satellite">')
    with pytest.raises(ModelError, match="cannot parse URDF"):
        FreeFloatingRobot(path)


def test_unknown_ee_frame_lists_valid_frames():
    """An unknown end-effector frame: ModelError listing the link frames to choose from."""
    with pytest.raises(ModelError, match="no frame named 'hand'") as info:
        FreeFloatingRobot(PLANAR_URDF, ee_frame="hand")
    for name in ("satellite", "link1", "link2", "end_effector"):
        assert name in str(info.value)


def test_ee_frame_not_on_last_link_raises():
    """An end-effector frame on an inner link: ModelError asking for a frame on the last link."""
    with pytest.raises(ModelError, match="not to the last joint 'joint2'"):
        FreeFloatingRobot(PLANAR_URDF, ee_frame="link1")


def test_continuous_joint_loads_as_unbounded_revolute(tmp_path):
    """A continuous joint has one coordinate (the angle) and no limits, and the same dynamics.

    Compared with the same URDF where the joint is revolute: equal mass matrices at a random
    configuration, nq = nv, limits ±inf for the continuous joint only.
    """
    path = write_variant(
        tmp_path, 'name="joint2" type="revolute"', 'name="joint2" type="continuous"'
    )
    robot = FreeFloatingRobot(path)
    reference = FreeFloatingRobot(PLANAR_URDF)
    assert robot.nq == reference.nq and robot.nv == reference.nv
    assert robot.unbounded_joints == ("joint2",)
    assert robot.lower_limits[1] == -np.inf and robot.upper_limits[1] == np.inf
    assert robot.lower_limits[0] == reference.lower_limits[0]
    q = reference.configuration([0.1, -0.2, 0.3], [0.4, 2.9])
    m_a = pin.crba(robot.model, robot.model.createData(), q)
    m_b = pin.crba(reference.model, reference.model.createData(), q)
    np.testing.assert_allclose(m_a, m_b, atol=1e-14)
    assert robot.within_limits([0.4, 12.0])


def test_branching_tree_raises(tmp_path):
    """Two joints on the satellite link (a tree, not a chain): ModelError about serial arms."""
    path = write_variant(tmp_path, "</robot>", EXTRA_ARM_ON_SATELLITE)
    with pytest.raises(ModelError, match=r"branches from.*serial arms only"):
        FreeFloatingRobot(path)


def test_arm_leaving_the_plane_raises_for_planar_base(tmp_path):
    """A joint about y with base="planar": ModelError naming it, suggesting a free flyer.

    The same URDF loads with base="free_flyer".
    """
    path = write_variant(tmp_path, JOINT2_ORIGIN_AXIS, JOINT2_ORIGIN_AXIS.replace("0 0 1", "0 1 0"))
    with pytest.raises(ModelError, match=r"joint 'joint2' leaves the XY plane.*free_flyer"):
        FreeFloatingRobot(path, base="planar")
    assert FreeFloatingRobot(path, base="free_flyer").n_joints == 2


def test_unknown_base_type_lists_valid_types():
    """An unknown base type: ModelError listing 'planar' and 'free_flyer'."""
    with pytest.raises(ModelError, match=r"unknown base type 'spherical'.*'planar', 'free_flyer'"):
        FreeFloatingRobot(PLANAR_URDF, base="spherical")


def test_urdf_without_arm_or_mass_raises(tmp_path):
    """A lone satellite link, or links without <inertial>: ModelError saying what is missing."""
    lone = tmp_path / "lone.urdf"
    lone.write_text(
        '<robot name="s"><link name="satellite"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>'
    )
    with pytest.raises(ModelError, match="no movable joint"):
        FreeFloatingRobot(lone)
    massless = tmp_path / "massless.urdf"
    massless.write_text(re.sub(r"<inertial>.*?</inertial>", "", PLANAR_TEXT, flags=re.S))
    with pytest.raises(ModelError, match="no mass"):
        FreeFloatingRobot(massless)


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (
            lambda r: r.configuration([0, 0, 0], [0.1]),
            "joint positions must be a vector of length 2",
        ),
        (lambda r: r.configuration([0, 0], [0.1, 0.2]), "base pose must be a vector of length 3"),
        (lambda r: r.configuration([0, 0, np.nan], [0.1, 0.2]), "base pose must be finite"),
        (lambda r: r.configuration([0, 0, 0], [np.nan, 0.2]), "joint positions must be finite"),
        (lambda r: r.check_q(np.zeros(5)), "configuration q must be a vector of length 6"),
        (lambda r: r.ee_position(np.full(6, np.inf)), "configuration q must be finite"),
        (lambda r: r.velocity(np.r_[0, 0, 1, 0, 0, 0], [1.0]), "joint rates must be a vector"),
        (
            lambda r: r.generalized_jacobian(np.r_[0, 0, 1, 0, 0, 0], LinkPoint(2, 0.5)),
            "link index 2",
        ),
    ],
)
def test_bad_vectors_raise_configuration_error(call, fragment):
    """Wrong-length or non-finite vectors and bad link indices: ConfigurationError saying which."""
    with pytest.raises(ConfigurationError, match=re.escape(fragment)):
        call(planar_robot())


def test_joint_outside_limits_names_the_joint():
    """A joint beyond its limit: ConfigurationError naming that joint (and only that one)."""
    robot = planar_robot()
    with pytest.raises(
        ConfigurationError, match=r"joint2=3 not in \[-2\.96706, 2\.96706\]"
    ) as info:
        robot.configuration([0, 0, 0], [0.1, 3.0])
    assert "joint1" not in str(info.value)
    q = robot.configuration([0, 0, 0], [0.1, 3.0], check=False)  # allowed when asked
    assert robot.joints_of(q)[1] == 3.0
    assert not robot.within_limits(np.array([0.1, 3.0]))
    assert robot.within_limits(np.array([0.1, 2.9]))


def test_zero_quaternion_raises():
    """A zero base quaternion: ConfigurationError (it cannot be normalized)."""
    with pytest.raises(ConfigurationError, match="quaternion must not be zero"):
        spatial_robot().configuration([0, 0, 0, 0, 0, 0, 0], [0, 0, 0])


# -------------------------------------------------------------- regressions of bugs found here
def test_planar_check_accepts_in_plane_joint_with_rotated_frame(tmp_path):
    """An in-plane joint with a rotated frame is accepted by base="planar".

    The joint frame is rolled by -90 deg about x and the joint turns about its local y axis,
    i.e. about world -z: the arm stays in the XY plane, and P_ee follows the planar formula
    with theta_2 negated.
    """
    rolled = JOINT2_ORIGIN_AXIS.replace('rpy="0 0 0"', 'rpy="-1.5707963267948966 0 0"')
    path = write_variant(tmp_path, JOINT2_ORIGIN_AXIS, rolled.replace("0 0 1", "0 1 0"))
    robot = FreeFloatingRobot(path, base="planar")
    q = robot.configuration([0.0, 0.0, 0.0], [0.3, 0.7])
    p2 = np.array([0.4, 0.0]) + 0.6 * np.array([math.cos(0.3), math.sin(0.3)])
    pee = p2 + 0.6 * np.array([math.cos(0.3 - 0.7), math.sin(0.3 - 0.7)])
    np.testing.assert_allclose(robot.ee_position(q), pee, atol=1e-12)


def test_kinematics_point_rejects_bad_link_index():
    """Kinematics.point with a link index outside 0..n-1 raises ConfigurationError.

    robot.generalized_jacobian already does so for the same LinkPoint.
    """
    kin = planar_robot().kinematics(planar_robot().configuration([0, 0, 0], [0.3, 0.2]))
    with pytest.raises(ConfigurationError, match="link index"):
        kin.point(LinkPoint(-1, 0.5))


def test_limit_checks_reject_wrong_length():
    """within_limits / check_joint_limits with 1 value for 2 joints raise ConfigurationError."""
    robot = planar_robot()
    with pytest.raises(ConfigurationError):
        robot.within_limits(np.array([0.0]))
    with pytest.raises(ConfigurationError):
        robot.check_joint_limits(np.array([0.0]))


def test_crba_mass_matrix_is_symmetric():
    """The library reads M_bb and M_bm straight from pin.crba: its M must be full and symmetric.

    Pinocchio's C++ CRBA fills only the upper triangle; the Python binding symmetrizes. If a
    release stopped doing so, the zero-momentum map G = -M_bb^-1 M_bm would silently be wrong.
    """
    for robot in (planar_robot(), spatial_robot()):
        rng = np.random.default_rng(3)
        for _ in range(5):
            pose = (
                rng.uniform(-1, 1, 3)
                if robot.dim == 2
                else np.concatenate([rng.uniform(-1, 1, 3), rng.normal(size=4)])
            )
            q = robot.configuration(pose, rng.uniform(-1.0, 1.0, robot.n_joints))
            M = pin.crba(robot.model, robot.model.createData(), q)
            np.testing.assert_array_equal(M, M.T)
