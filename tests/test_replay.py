"""Every successful plan for a real arm passes the independent replay.

A UR5 and a Panda (fingers locked) sit on the +z face of a 150 kg, 0.8 m satellite among two
boxes. RRT grows one small tree per arm (1 500 vertices); it answers the file's default target
(near the initial end effector) and two targets a few millimetres from tree vertices 10-25 cm
away, so that every plan succeeds within a few seconds. :func:`replay_oracle.replay` then checks
each plan from the scenario's description alone (its own model, its own base integration, the
URDF collision meshes against the real boxes and the satellite body).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import replay_oracle as ro

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import make_planner
from ovf_pin.scenario import load_scenario

pytest.importorskip("coal")

SCENARIOS = {
    "ur5": """
        name = "ur5_replay"
        safe_zone = 0.02
        [satellite]
        mass = 150.0
        size = [0.8, 0.8, 0.8]
        [robot]
        arm = "ur5"
        mount_xyz = [0.0, 0.0, 0.4]
        mount_rpy_deg = [0.0, 0.0, 0.0]
        base = "free_flyer"
        ee_frame = "tool0"
        collision = "urdf"
        [initial]
        base_position = [0.0, 0.0, 0.0]
        joints = [0.0, -1.2, 1.5, -0.3, 1.57, 0.0]
        [[obstacles]]
        center = [0.75, 0.0, 0.95]
        size = [0.1, 0.3, 0.1]
        [[obstacles]]
        center = [0.34, 0.016, 0.98]
        size = [0.1, 0.1, 0.1]
        [target]
        default = [0.614, 0.112, 0.671]
    """,
    "panda": """
        name = "panda_replay"
        safe_zone = 0.02
        [satellite]
        mass = 150.0
        size = [0.8, 0.8, 0.8]
        [robot]
        arm = "panda"
        mount_xyz = [0.0, 0.0, 0.4]
        base = "free_flyer"
        ee_frame = "panda_hand_tcp"
        locked_joints = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }
        collision = "urdf"
        [initial]
        base_position = [0.0, 0.0, 0.0]
        joints = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
        [[obstacles]]
        center = [0.35, 0.3, 0.85]
        size = [0.1, 0.1, 0.3]
        [[obstacles]]
        center = [0.03, 0.0, 1.22]
        size = [0.1, 0.1, 0.1]
        [target]
        default = [0.31, 0.004, 0.884]
    """,
    # Not in the default suite (marked slow): Kinova's DAE meshes load in ~4 s.
    "kinova": """
        name = "kinova_replay"
        safe_zone = 0.02
        [satellite]
        mass = 150.0
        size = [0.8, 0.8, 0.8]
        [robot]
        arm = "kinova"
        mount_xyz = [0.0, 0.0, 0.4]
        base = "free_flyer"
        ee_frame = "j2s6s200_end_effector"
        collision = "urdf"
        [initial]
        base_position = [0.0, 0.0, 0.0]
        joints = [0.0, 2.9, 1.3, -2.07, 1.4, 0.0]
        [[obstacles]]
        center = [0.0, 0.0, 1.2]
        size = [0.1, 0.1, 0.1]
        [[obstacles]]
        center = [-0.35, -0.2, 0.9]
        size = [0.1, 0.1, 0.2]
        [target]
        default = [-0.215, -0.164, 0.941]
    """,
    "xarm7": """
        name = "xarm7_replay"
        safe_zone = 0.02
        [satellite]
        mass = 150.0
        size = [0.8, 0.8, 0.8]
        [robot]
        arm = "xarm7"
        mount_xyz = [0.0, 0.0, 0.4]
        base = "free_flyer"
        ee_frame = "link_eef"
        collision = "urdf"
        [initial]
        base_position = [0.0, 0.0, 0.0]
        joints = [0.0, -0.5, 0.0, 0.8, 0.0, 1.3, 0.0]
        [[obstacles]]
        center = [0.08, 0.0, 1.12]
        size = [0.1, 0.1, 0.1]
        [[obstacles]]
        center = [0.5, 0.15, 0.8]
        size = [0.1, 0.1, 0.2]
        [target]
        default = [0.335, 0.0, 0.835]
    """,
}
#: UR5 and Panda run by default; the others with ``pytest -m slow``.
ARM_PARAMS = [
    pytest.param(n, marks=[] if n in ("ur5", "panda") else [pytest.mark.slow])
    for n in sorted(SCENARIOS)
]
VERTICES = 1500
#: Replay tolerances of the acceptance: base pose, and the EE beyond the planner's ε.
BASE_POSITION_TOL = 0.002  # [m]
BASE_ROTATION_TOL = 0.005  # [rad]
EE_EXTRA_TOL = 0.0005  # [m]


def _write(name: str, folder: Path) -> Path:
    path = folder / f"{name}.toml"
    text = "\n".join(line.strip() for line in SCENARIOS[name].splitlines())
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module", params=ARM_PARAMS)
def planned(request, tmp_path_factory):
    """(name, scenario path, oracle description, oracle model, [(target, result, report)])."""
    name = request.param
    path = _write(name, tmp_path_factory.mktemp(name))
    scenario = load_scenario(path)
    try:
        planner = make_planner("rrt", scenario, vertices=VERTICES, seed=0)
    except PlanningInputError as exc:  # Kinova: continuous joints have no finite limits
        pytest.skip(f"RRT refuses the {name} scenario: {exc}")
    tree = planner.build()
    reach = np.linalg.norm(tree.ee - tree.ee[0], axis=1)  # [m]
    edges = np.array([len(tree.path(i)) - 1 for i in range(len(tree))])
    short = np.flatnonzero((edges <= 25) & (reach > 0.05))
    # Vertex targets (3 mm off, so RRT connects to them): one 10-25 cm away, the one whose
    # links come closest to an enlarged box, and the one whose links dip lowest (towards the
    # satellite's top face): the last two stress the real-geometry check.
    clear, low = [], []
    for i in short:
        c, points = scenario.checker.clearance_and_points(tree.q[i])
        clear.append(c)
        low.append(points[:, 2].min())
    picked = [int(i) for i in np.flatnonzero((reach > 0.10) & (reach < 0.25) & (edges <= 25))[:1]]
    picked += [int(short[np.argmin(clear)]), int(short[np.argmin(low)])]
    picked = list(dict.fromkeys(picked))  # the same vertex may be both
    targets = [scenario.default_target] + [tree.ee[i] + [0.003, 0.0, 0.0] for i in picked]
    desc = ro.read_scenario(path)
    oracle = ro.OracleModel(desc.mount, desc.boxes)
    runs = []
    for target in targets:
        result = planner.plan(target)
        report = (
            ro.replay(desc, result.trajectory, target, model=oracle) if result.success else None
        )
        if report is not None:
            print(
                f"\n{name} target {np.round(target, 4).tolist()}, {len(result.trajectory) - 1} "
                f"edges, planner clearance (segments, enlarged boxes) "
                f"{result.min_clearance_m * 1e3:.1f} mm: {report.summary()}"
            )
        runs.append((target, result, report))
    return name, path, desc, oracle, runs


def _successes(planned):
    runs = [(t, r, rep) for t, r, rep in planned[4] if r.success]
    assert len(runs) >= 2, [r.message for _, r, _ in planned[4]]
    return runs


def test_rrt_plans_succeed(planned):
    """The default target and the vertex targets are reached (else the replay proves nothing)."""
    runs = _successes(planned)
    assert any(len(r.trajectory) > 5 for _, r, _ in runs)
    for _, result, rep in runs:  # and the replay checked densely: <= 2 mm of motion apart
        assert rep.max_motion <= 0.002 and rep.checks >= len(result.trajectory), rep.summary()


def test_replayed_base_pose_matches_the_trajectory(planned):
    """The oracle's re-integrated satellite pose equals the trajectory's (2 mm, 5 mrad)."""
    for _, _, rep in _successes(planned):
        assert rep.base_position_error <= BASE_POSITION_TOL, rep.summary()
        assert rep.base_rotation_error <= BASE_ROTATION_TOL, rep.summary()


def test_replayed_end_effector_reaches_the_target(planned):
    """The oracle's EE ends within the planner's ε (+0.5 mm), joints within URDF limits."""
    for _, result, rep in _successes(planned):
        eps = result.extras["tolerance_m"]
        assert rep.ee_error <= eps + EE_EXTRA_TOL, rep.summary()
        assert rep.joint_limit_violation == 0.0, rep.summary()


#: Set to True once the planners check the real geometry (meshes and the satellite body):
#: then a penetration fails the test instead of being an expected failure.
PLANNERS_CHECK_REAL_GEOMETRY = True


def test_replayed_path_is_free_of_penetration(planned, request):
    """No URDF collision mesh enters a real box or the satellite body anywhere on the path.

    Expected to fail today (xfail, not strict, with the measured depths): RRT certifies the
    link *segments* against the enlarged boxes and does not check the satellite body.
    """
    found = [
        f"{planned[0]}: {pair} at s={s:.2f}, {lo * 1e3:.1f}-{hi * 1e3:.1f} mm"
        for _, _, rep in _successes(planned)
        for pair, s, lo, hi in rep.penetrations
    ]
    if found and not PLANNERS_CHECK_REAL_GEOMETRY:
        request.node.add_marker(
            pytest.mark.xfail(
                strict=False,
                reason="the planners' checker uses segments, not the meshes; measured "
                "penetration depth (lower-upper bound): " + "; ".join(found),
            )
        )
    assert not found, found


@pytest.mark.parametrize("method", ["ovf", "apf"])
def test_field_planners_in_3d_pass_the_replay(planned, method):
    """OVF and APF plans in 3D (once they exist) pass the same replay."""
    name, path, desc, oracle, _ = planned
    scenario = load_scenario(path)
    try:
        planner = make_planner(method, scenario)
    except PlanningInputError as exc:
        pytest.skip(f"{method} has no 3D free-flyer planner yet: {exc}")
    result = planner.plan(scenario.default_target)
    if not result.success:
        pytest.skip(f"{method} did not reach the target ({result.status}): nothing to replay")
    rep = ro.replay(desc, result.trajectory, scenario.default_target, model=oracle)
    print(f"\n{name} {method}: {rep.summary()}")
    assert rep.base_position_error <= BASE_POSITION_TOL, rep.summary()
    assert rep.base_rotation_error <= BASE_ROTATION_TOL, rep.summary()
    assert rep.ee_error <= planner.options.epsilon + EE_EXTRA_TOL, rep.summary()
    assert not rep.penetrations, rep.summary()


# ---------------------------------------------------------------------- the oracle can fail
def test_oracle_detects_a_wrong_base_pose(planned):
    """Shifting the trajectory's base by 3 mm and turning it by 6 mrad is reported."""
    _, _, desc, oracle, _ = planned
    _, result, _ = _successes(planned)[-1]
    traj = result.trajectory
    q = traj.q.copy()
    q[1:, 0] += 0.003
    half = 0.003  # rotation of 6 mrad about z
    dq = np.array([0.0, 0.0, np.sin(half), np.cos(half)])
    for k in range(1, len(q)):
        x, y, z, w = q[k, 3:7]
        a, b, c, d = dq
        q[k, 3:7] = [
            w * a + x * d + y * c - z * b,
            w * b - x * c + y * d + z * a,
            w * c + x * b - y * a + z * d,
            w * d - x * a - y * b - z * c,
        ]
    moved = dataclasses.replace(traj, q=q)
    rep = ro.replay(desc, moved, traj.ee[-1], model=oracle, collisions=False)
    assert rep.base_position_error == pytest.approx(0.003, abs=1e-6)
    assert rep.base_rotation_error == pytest.approx(0.006, abs=1e-6)


def test_oracle_detects_a_box_on_the_path(planned):
    """A real box put around an arm joint's mid-path position is found as a penetration."""
    _, _, desc, oracle, _ = planned
    target, result, _ = _successes(planned)[-1]
    traj = result.trajectory
    k = len(traj) // 2
    bases, _ = oracle.replay_base(desc.base_pose, traj.q[: k + 1, 7:])
    q_mid = oracle.q(bases[-1], traj.q[k, 7:], traj.joint_names)
    pin.forwardKinematics(oracle.model, oracle.data, q_mid)
    elbow = oracle.data.oMi[4].translation.copy()  # the third arm joint's origin
    boxed = dataclasses.replace(desc, boxes=((elbow, np.array([0.04, 0.04, 0.04]), np.eye(3)),))
    head = dataclasses.replace(
        traj, t=traj.t[: k + 2], q=traj.q[: k + 2], v=traj.v[: k + 2], ee=traj.ee[: k + 2]
    )
    rep = ro.replay(boxed, head, target, model=ro.OracleModel(boxed.mount, boxed.boxes))
    assert rep.penetrations, rep.summary()
    assert any("oracle_box_0" in name for name, *_ in rep.penetrations)
    assert rep.min_distance_obstacles < 0.0
    assert all(0.0 < lo <= hi for _, _, lo, hi in rep.penetrations), rep.penetrations


def test_oracle_refuses_a_trajectory_of_another_start(planned):
    """A trajectory that does not start at the scenario's joints is refused."""
    _, _, desc, oracle, _ = planned
    _, result, _ = _successes(planned)[0]
    q = result.trajectory.q.copy()
    q[:, 7] += 0.1
    with pytest.raises(ValueError, match="start"):
        ro.replay(desc, dataclasses.replace(result.trajectory, q=q), result.target, model=oracle)


# ---------------------------------------------------------------------- the bundled scenarios
BUNDLED_3D = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.mark.parametrize("name", ["ur5_satellite", "panda_satellite"])
def test_ovf_solves_the_bundled_real_arm_scenarios_and_passes_the_replay(name):
    """OVF in 3D reaches the default target of the UR5 (6 DoF) and Panda (7 DoF) scenarios.

    The straight line from the hand to the target passes through a box; the independent
    replay finds the same base pose, the hand at the target and no penetration of the real
    collision meshes into the real boxes or the satellite body.
    """
    path = BUNDLED_3D / f"{name}.toml"
    scenario = load_scenario(path)
    ee0 = scenario.robot.ee_position(scenario.initial.q)
    assert any(scenario.checker.segment_hits(ee0, scenario.default_target, enlarged=False))
    result = make_planner("ovf", scenario).plan()
    assert result.success, result.message
    joints = result.trajectory.joints
    assert np.all(joints >= scenario.robot.lower_limits)
    assert np.all(joints <= scenario.robot.upper_limits)
    desc = ro.read_scenario(path)
    oracle = ro.OracleModel(desc.mount, desc.boxes)
    rep = ro.replay(desc, result.trajectory, scenario.default_target, model=oracle)
    assert rep.base_position_error <= BASE_POSITION_TOL, rep.summary()
    assert rep.base_rotation_error <= BASE_ROTATION_TOL, rep.summary()
    assert rep.ee_error <= 0.002 + EE_EXTRA_TOL, rep.summary()
    assert not rep.penetrations, rep.summary()
