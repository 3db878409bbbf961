"""Real arms from example-robot-data mounted on a satellite.

The reference for every physical quantity is :mod:`replay_oracle`'s model, built without
ovf_pin from the same description (its own combined URDF on a free-flyer root). Mesh loading
takes 0.1-4 s per arm, so the mounted robots are module-scoped fixtures.
"""

from __future__ import annotations

import re
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest
import replay_oracle as ro

from ovf_pin import FreeFloatingRobot
from ovf_pin.errors import ModelError, ScenarioError
from ovf_pin.mounting import KNOWN_ARMS, Satellite, mount_arm
from ovf_pin.scenario import load_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

pytest.importorskip("coal")

ARMS = ("ur5", "panda", "kinova", "xarm7")
MOUNT = (0.0, 0.0, 0.4)  # [m]: the +z face of the 0.8 m cube
SATELLITE = Satellite(mass=150.0, size=(0.8, 0.8, 0.8))


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    """(name, robot mounted by name in Python with its URDF collision meshes, oracle model)."""
    name = request.param
    robot = FreeFloatingRobot.mounted(name, SATELLITE, mount_xyz=MOUNT, collision="urdf")
    oracle = ro.OracleModel(ro.arm_description(name, mount_xyz=MOUNT), collision=False)
    return name, robot, oracle


def _random_joints(robot: FreeFloatingRobot, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    return rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))


def _random_base(rng: np.random.Generator) -> np.ndarray:
    quat = rng.normal(size=4)
    return np.concatenate([rng.uniform(-0.5, 0.5, 3), quat / np.linalg.norm(quat)])


def _same_system(robot: FreeFloatingRobot, oracle: ro.OracleModel, rng, samples: int = 3):
    """Mass matrix, CoM and end effector of ``robot`` equal the oracle's at random states."""
    assert robot.joint_names == oracle.chain
    data = robot.model.createData()
    for _ in range(samples):
        base, joints = _random_base(rng), _random_joints(robot, rng)
        q = robot.configuration(base, joints)
        qo = oracle.q(base, joints, robot.joint_names)
        m_robot = pin.crba(robot.model, data, q)
        m_oracle = pin.crba(oracle.model, oracle.data, qo)
        np.testing.assert_allclose(m_robot, m_oracle, rtol=0, atol=1e-10 * np.abs(m_oracle).max())
        np.testing.assert_allclose(robot.center_of_mass(q), oracle.com(qo), rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.ee_position(q), oracle.ee(qo), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------- mounting
def test_mounted_by_name_matches_the_independent_model(arm):
    """Mounted by name (Python): joints, mass matrix, CoM and EE equal the oracle's model."""
    _, robot, oracle = arm
    assert robot.collision_model is not None and robot.collision_model.ngeoms > 1
    _same_system(robot, oracle, np.random.default_rng(1))


def test_collision_geometry_is_every_urdf_collision_element(arm):
    """The collision model holds the satellite box and one object per URDF <collision> tag."""
    name, robot, _ = arm
    urdf = ro.arm_description(name).urdf
    import xml.etree.ElementTree as ET

    count = sum(len(link.findall("collision")) for link in ET.parse(urdf).getroot().iter("link"))
    assert robot.collision_model.ngeoms == count + 1


def test_total_mass_is_satellite_plus_every_urdf_link(arm):
    """Total mass = satellite + Σ <inertial><mass> of the URDF (locked fingers included)."""
    name, robot, oracle = arm
    masses = ro.urdf_link_masses(ro.arm_description(name).urdf)
    expected = SATELLITE.mass + sum(masses.values())
    assert robot.total_mass == pytest.approx(expected, rel=1e-12)
    assert oracle.total_mass == pytest.approx(expected, rel=1e-12)


def test_mount_by_path_in_python_and_both_ways_in_toml(arm, tmp_path):
    """By URDF path (Python), by name and by path (TOML): the same system as by name."""
    name, robot, _ = arm
    desc = ro.arm_description(name, mount_xyz=MOUNT)
    locks = dict(desc.locked_joints)
    by_path = mount_arm(
        desc.urdf,
        SATELLITE,
        mount_xyz=MOUNT,
        ee_frame=desc.ee_frame,
        locked_joints=locks,
        package_dirs=list(desc.package_dirs),
        collision="segments",
    )
    rng = np.random.default_rng(2)
    joints = _random_joints(robot, rng)
    lock_line = ", ".join(f"{k} = {v!r}" for k, v in locks.items())
    common = f"""
        [satellite]
        mass = 150.0
        size = [0.8, 0.8, 0.8]
        [initial]
        base_position = [0.0, 0.0, 0.0]
        joints = {joints.tolist()}
    """
    robot_keys = f"""
        mount_xyz = {list(MOUNT)}
        mount_rpy_deg = [0.0, 0.0, 0.0]
        base = "free_flyer"
        ee_frame = "{desc.ee_frame}"
        locked_joints = {{ {lock_line} }}
    """
    mode = "segments" if name == "kinova" else "urdf"  # Kinova's DAE meshes take ~4 s
    files = {
        "by_name.toml": f'[robot]\narm = "{name}"\ncollision = "segments"\n{robot_keys}',
        "by_path.toml": (
            f'[robot]\narm_urdf = "{desc.urdf.as_posix()}"\ncollision = "{mode}"\n'
            f"package_dirs = {[str(d) for d in desc.package_dirs]}\n{robot_keys}"
        ),
    }
    others = [by_path]
    for file, robot_table in files.items():
        text = textwrap.dedent(robot_table) + textwrap.dedent(common)
        (tmp_path / file).write_text(text.replace("\n        ", "\n"), encoding="utf-8")
        scenario = load_scenario(tmp_path / file)
        np.testing.assert_allclose(scenario.robot.joints_of(scenario.initial.q), joints)
        others.append(scenario.robot)
    if mode == "urdf":
        assert others[-1].collision_model.ngeoms == robot.collision_model.ngeoms
    data = robot.model.createData()
    for other in others:
        assert other.joint_names == robot.joint_names
        assert other.total_mass == pytest.approx(robot.total_mass, rel=1e-14)
        q = robot.configuration(_random_base(rng), _random_joints(robot, rng))
        np.testing.assert_allclose(
            pin.crba(other.model, other.model.createData(), q),
            pin.crba(robot.model, data, q),
            rtol=0,
            atol=1e-12,
        )
        np.testing.assert_allclose(other.ee_position(q), robot.ee_position(q), atol=1e-14)


def test_panda_fingers_locked_open_match_the_independent_model():
    """Fingers locked apart (0.04 m and 0) move their mass exactly as in the oracle's model."""
    locks = {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.0}
    robot = mount_arm(
        "panda", SATELLITE, mount_xyz=MOUNT, locked_joints=locks, collision="segments"
    )
    closed = mount_arm("panda", SATELLITE, mount_xyz=MOUNT, collision="segments")
    oracle = ro.OracleModel(
        ro.arm_description("panda", mount_xyz=MOUNT, locked_joints=locks), collision=False
    )
    _same_system(robot, oracle, np.random.default_rng(3))
    q = robot.configuration(
        np.array([0, 0, 0, 0, 0, 0, 1.0]), _random_joints(robot, np.random.default_rng(4))
    )
    # 15 g moved by 4 cm on a 167 kg system: the CoM moves by ~3.6e-6 m.
    assert np.linalg.norm(robot.center_of_mass(q) - closed.center_of_mass(q)) > 1e-6


# ---------------------------------------------------------------------- physics
def test_momentum_stays_zero_and_com_fixed_under_random_torques(arm):
    """From rest, 0.2 s of RK4 with random torques: momentum 0 and CoM fixed (oracle's sums)."""
    _, robot, oracle = arm
    rng = np.random.default_rng(5)
    q = robot.configuration(_random_base(rng), _random_joints(robot, rng))
    v = np.zeros(robot.nv)
    joints0 = q[7:].copy()
    data = robot.model.createData()
    dt, steps = 0.005, 40  # [s]
    # Random torques: H(q) (alpha + noise), H the joint-space inertia of the free-floating
    # system (Schur complement of M), so that each joint accelerates at 0-4 rad/s^2.
    alpha = rng.choice([-1.0, 1.0], robot.n_joints) * rng.uniform(1.0, 3.0, robot.n_joints)
    com0 = oracle.com(oracle.q(q[:7], q[7:], robot.joint_names))
    drift = com_drift = scale = 0.0
    for _ in range(steps):
        m = pin.crba(robot.model, data, q)
        nb = robot.nb
        h = m[nb:, nb:] - m[nb:, :nb] @ np.linalg.solve(m[:nb, :nb], m[:nb, nb:])
        u = h @ (alpha + rng.uniform(-1.0, 1.0, robot.n_joints))  # [N m]
        q, v = robot.rk4_step(q, v, u, dt)
        qo = oracle.q(q[:7], q[7:], robot.joint_names)
        vo = np.concatenate(
            [
                v[:6],
                [dict(zip(robot.joint_names, v[6:], strict=True))[n] for n in oracle.joint_names],
            ]
        )
        lin, ang = oracle.momentum(qo, vo)
        drift = max(drift, np.abs(lin).max(), np.abs(ang).max())
        com_drift = max(com_drift, float(np.linalg.norm(oracle.com(qo) - com0)))
        pin.forwardKinematics(oracle.model, oracle.data, qo, vo)
        scale = max(
            scale,
            sum(
                oracle.model.inertias[j].mass * np.linalg.norm(oracle.data.v[j].linear)
                for j in range(2, oracle.model.njoints)
            ),
        )
    assert np.abs(q[7:] - joints0).max() > 0.01  # [rad]: the arm did move
    assert scale > 1e-2  # the links did move: ~0.1 kg m/s
    print(f"momentum {drift:.2e} (link scale {scale:.2e}), CoM drift {com_drift:.2e} m")
    assert drift <= 1e-9 * scale, (drift, scale)
    assert com_drift <= 1e-10, com_drift


def test_generalized_jacobian_against_finite_differences_on_se3(arm):
    """J_D of the EE equals central differences of the EE after zero-momentum joint moves.

    Each joint is moved by ±h along a straight segment; the base follows on SE(3) by the
    oracle's own integration of v_b = -M_bb^-1 M_bm θ̇ (quaternion kinematics, solve_ivp).
    """
    _, robot, oracle = arm
    rng = np.random.default_rng(6)
    base, joints = _random_base(rng), _random_joints(robot, rng)
    jac = robot.kinematics(robot.configuration(base, joints)).generalized_jacobian()
    h = 1e-4  # [rad]
    fd = np.zeros_like(jac)
    theta = oracle.to_model_order(joints, robot.joint_names)
    for i, name in enumerate(robot.joint_names):
        k = oracle.joint_names.index(name)
        ends = []
        for sign in (1.0, -1.0):
            moved = theta.copy()
            moved[k] += sign * h
            base_end, _ = oracle.propagate(base, theta, moved)
            ends.append(oracle.ee(np.concatenate([base_end, moved])))
        fd[:, i] = (ends[0] - ends[1]) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)  # measured: <= 7e-10
    # The base reaction matters: the fixed-base Jacobian differs from J_D by far more.
    fixed = robot.kinematics(robot.configuration(base, joints)).point_jacobian()[:, robot.nb :]
    assert np.abs(fixed - fd).max() > 1e-3


# ---------------------------------------------------------------------- errors
def test_unknown_arm_name_lists_the_known_ones(tmp_path):
    """An unknown arm name is refused with every known name (Python and TOML)."""
    with pytest.raises(ModelError) as err:
        mount_arm("ur42", SATELLITE)
    for name in KNOWN_ARMS:
        assert name in str(err.value)
    (tmp_path / "s.toml").write_text(
        '[satellite]\nmass = 150.0\nsize = [0.8, 0.8, 0.8]\n[robot]\narm = "ur42"\n'
        "[initial]\njoints = [0.0]\n",
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / "s.toml")
    assert "robot.arm" in str(err.value)
    for name in KNOWN_ARMS:
        assert name in str(err.value)


def _suggested_locks(message: str) -> dict[str, float]:
    match = re.search(r"locked_joints = \{[^}]*\}", message)
    assert match, message
    return tomllib.loads(match.group(0))["locked_joints"]


@pytest.mark.parametrize("by", ["name", "path"])
def test_panda_with_free_fingers_shows_the_locked_joints_line(by):
    """Panda without locked fingers: the error shows a locked_joints line that then works."""
    desc = ro.arm_description("panda")
    arm = "panda" if by == "name" else desc.urdf
    kwargs = {} if by == "name" else {"package_dirs": list(desc.package_dirs)}
    with pytest.raises(ModelError) as err:
        mount_arm(
            arm,
            SATELLITE,
            ee_frame="panda_hand_tcp",
            locked_joints={},
            collision="segments",
            **kwargs,
        )
    locks = _suggested_locks(str(err.value))
    assert set(locks) == {"panda_finger_joint1", "panda_finger_joint2"}
    robot = mount_arm(
        arm,
        SATELLITE,
        ee_frame="panda_hand_tcp",
        locked_joints=locks,
        collision="segments",
        **kwargs,
    )
    assert robot.n_joints == 7


def test_free_mimic_joint_is_named():
    """Locking only the finger that the other mimics: the error names the free mimic joint."""
    with pytest.raises(ModelError) as err:
        mount_arm(
            "panda", SATELLITE, locked_joints={"panda_finger_joint1": 0.0}, collision="segments"
        )
    assert "panda_finger_joint2" in str(err.value)
    assert "mimic" in str(err.value)


def test_branch_off_the_chain_shows_the_locked_joints_line(tmp_path):
    """A non-mimic branch (a second finger) left free: the error lists it in a working line."""
    link = (
        '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
        'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )
    joint = (
        '<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
        '<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    urdf = "".join(
        [
            '<robot name="fork">',
            link.format("root"),
            link.format("l1"),
            link.format("l2"),
            link.format("side"),
            joint.format("j1", "revolute", "root", "l1"),
            joint.format("j2", "revolute", "l1", "l2"),
            joint.format("side_joint", "prismatic", "l1", "side"),
            "</robot>",
        ]
    )
    (tmp_path / "fork.urdf").write_text(urdf, encoding="utf-8")
    with pytest.raises(ModelError) as err:
        mount_arm(tmp_path / "fork.urdf", SATELLITE, ee_frame="l2", collision="segments")
    assert _suggested_locks(str(err.value)) == {"side_joint": 0.0}
    robot = mount_arm(
        tmp_path / "fork.urdf",
        SATELLITE,
        ee_frame="l2",
        locked_joints={"side_joint": 0.5},
        collision="segments",
    )
    assert robot.joint_names == ("j1", "j2")
    assert robot.total_mass == pytest.approx(154.0)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"mass": -1.0, "size": (0.8, 0.8, 0.8)}, ["mass"]),
        ({"mass": 0.0, "size": (0.8, 0.8, 0.8)}, ["mass"]),
        ({"mass": 150.0, "size": (0.8, -0.8, 0.8)}, ["size"]),
        ({"mass": 150.0, "size": (0.8, 0.8, 0.8), "inertia": (1.0, 1.0, 3.0)}, ["triangle"]),
        ({"mass": 150.0, "size": (0.8, 0.8, 0.8), "inertia": (1.0, -1.0, 1.0)}, ["inertia"]),
    ],
)
def test_bad_satellite_is_a_model_error(kwargs, words, tmp_path):
    """Negative mass, bad size or an impossible inertia: ModelError (ScenarioError in TOML)."""
    with pytest.raises(ModelError) as err:
        Satellite(**kwargs)
    for w in words:
        assert w in str(err.value)
    sat = f"mass = {kwargs['mass']}\nsize = {list(kwargs['size'])}\n"
    if "inertia" in kwargs:
        sat += f"inertia = {list(kwargs['inertia'])}\n"
    (tmp_path / "s.toml").write_text(
        f'[satellite]\n{sat}[robot]\narm = "ur5"\ncollision = "segments"\n'
        "[initial]\njoints = [0.0, -1.2, 1.5, -0.3, 1.57, 0.0]\n",
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / "s.toml")
    assert "satellite" in str(err.value)
