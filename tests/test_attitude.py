"""Satellite attitude modes: hold, minimize, target, checked by an independent replay."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import replay_oracle as ro

from ovf_pin import load_scenario, make_planner
from ovf_pin.errors import PlanningInputError
from ovf_pin.model import FreeFloatingRobot, State
from ovf_pin.planners.base import Status
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]


def replayed_yaw(urdf: Path, joints: np.ndarray, yaw0: float) -> np.ndarray:
    """ψ (N,) [rad] of a planar arm's satellite along a joint path (N, n), at zero momentum.

    Independent of ovf_pin's model: Pinocchio's CRBA of the URDF on a planar root, ψ̇ =
    (-M_bb^-1 M_bm θ̇)[2] with the joints linear between rows (the planar base's rotation is
    a scalar integral), Simpson's rule on 8 sub-intervals per row.
    """
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelPlanar())
    data = model.createData()

    def rate(theta: np.ndarray, dtheta: np.ndarray) -> float:
        q = np.concatenate([[0.0, 0.0, 1.0, 0.0], theta])
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        return float(-np.linalg.solve(m[:3, :3], m[:3, 3:] @ dtheta)[2])

    yaw = [yaw0]
    for a, b in itertools.pairwise(joints):
        d = b - a
        s = np.linspace(0.0, 1.0, 9)
        f = np.array([rate(a + si * d, d) for si in s])
        w = np.array([1, 4, 2, 4, 2, 4, 2, 4, 1]) / 24.0
        yaw.append(yaw[-1] + float(w @ f))
    return np.array(yaw)


@pytest.fixture(scope="module")
def three_joints_on_case1() -> Scenario:
    """The planar 3-DoF arm among case 1's obstacles, its hand left of them."""
    case1 = load_scenario("case1")
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0.0, 0.0, 0.0], [1.3, -2.5, -0.4])
    return Scenario(robot, State(q0, np.zeros(robot.nv)), case1.obstacles, case1.safe_zone)


def test_hold_keeps_the_three_joint_arm_within_half_a_degree(three_joints_on_case1, tmp_path):
    """A target that free reaches turning 16°: hold 0.5° reaches it; the replay agrees."""
    sc, target = three_joints_on_case1, np.array([0.7, 0.05])
    free = make_planner("ovf", sc, g_u=20.0).plan(target)
    assert free.status is Status.SUCCESS and free.attitude_figures()["attitude_max_deg"] > 5.0
    held = make_planner("ovf", sc, g_u=20.0, attitude="hold", attitude_limit_deg=0.5).plan(target)
    assert held.status is Status.SUCCESS, held.message
    written = Trajectory.read(held.trajectory.write(tmp_path / "hold.csv"))
    joints = written.q[:, sc.robot.nbq :]
    yaw = replayed_yaw(ROOT / "urdf" / "planar_3dof.urdf", joints, 0.0)
    assert np.max(np.abs(np.degrees(yaw))) <= 0.5  # the replay of the joint path
    assert np.max(written.attitude_change()) <= math.radians(0.5)  # the planner's own states
    assert np.linalg.norm(written.ee[-1] - target) < 0.002


def test_hold_stops_when_the_satellite_turns_too_far(three_joints_on_case1):
    """A bound the arm cannot keep: status attitude_limit, with how far it got."""
    result = make_planner(
        "ovf", three_joints_on_case1, g_u=20.0, attitude="hold", attitude_limit_deg=1e-4
    ).plan(np.array([1.2, 0.1]))
    assert result.status is Status.ATTITUDE_LIMIT
    assert "beyond attitude_limit_deg" in result.message and "m from the target" in result.message
    assert result.trajectory.attitude_change()[-1] > math.radians(1e-4)


def test_minimize_turns_the_panda_satellite_less():
    """The bundled Panda scene: minimize succeeds with a smaller final attitude change."""
    sc = load_scenario("panda_satellite")
    free = make_planner("ovf", sc).plan()
    less = make_planner("ovf", sc, attitude="minimize").plan()
    assert free.status is Status.SUCCESS and less.status is Status.SUCCESS, less.message
    final_free = free.attitude_figures()["attitude_final_deg"]
    assert less.attitude_figures()["attitude_final_deg"] < final_free / 2.5


def test_shooting_reaches_a_chosen_attitude_without_spare_joints():
    """The paper's 2-DoF arm (no redundancy): P_T with ψ 8° from the free plan's."""
    case1 = load_scenario("case1")
    sc = Scenario(case1.robot, case1.initial, (), 0.0, default_target=case1.default_target)
    free_yaw = make_planner("ovf", sc).plan().trajectory.base_pose[-1, 2]
    want = math.degrees(free_yaw) - 8.0
    result = make_planner("shooting", sc, final_attitude_rpy_deg=(want,)).plan()
    assert result.status is Status.SUCCESS, result.message
    joints = result.trajectory.q[:, sc.robot.nbq :]
    yaw = replayed_yaw(ROOT / "urdf" / "planar_2dof.urdf", joints, 0.0)
    assert abs(math.degrees(yaw[-1]) - want) < 1.0
    assert np.linalg.norm(result.trajectory.ee[-1] - sc.default_target) < 0.002


def test_bad_attitude_options_are_refused():
    """An unknown mode, a target without its attitude, the wrong number of angles."""
    case1 = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="attitude must be one of"):
        make_planner("ovf", case1, attitude="keep")
    with pytest.raises(PlanningInputError, match="needs final_attitude_rpy_deg"):
        make_planner("ovf", case1, attitude="target")
    with pytest.raises(PlanningInputError, match="1 finite angle"):
        make_planner("ovf", case1, attitude="target", final_attitude_rpy_deg=(1.0, 2.0))
    with pytest.raises(PlanningInputError, match="'target' or 'minimize'"):
        make_planner("shooting", case1, attitude="hold")


def test_shooting_reaches_a_chosen_attitude_among_case1_obstacles():
    """Case 1's P_T with ψ 6° above the free plan's 15.36°: joint circles mid-path, clear."""
    sc = load_scenario("case1")
    free_yaw = make_planner("ovf", sc).plan().trajectory.base_pose[-1, 2]
    want = math.degrees(free_yaw) + 6.0
    result = make_planner("shooting", sc, final_attitude_rpy_deg=(want,)).plan()
    assert result.status is Status.SUCCESS, result.message
    traj = result.trajectory
    yaw = replayed_yaw(ROOT / "urdf" / "planar_2dof.urdf", traj.q[:, sc.robot.nbq :], 0.0)
    assert abs(math.degrees(yaw[-1]) - want) < 1.0
    assert np.linalg.norm(traj.ee[-1] - sc.default_target) < 0.002
    assert min(sc.checker.all_clearance(q) for q in traj.q) > 0.0


@pytest.mark.slow
def test_shooting_minimize_ends_the_panda_satellite_at_its_initial_attitude():
    """The bundled Panda scene: the reshaped OVF path ends within 0.01° of the start attitude.

    At most one fifth of the free plan's final 11.3°; the replay oracle (its own model, base
    re-integrated, meshes against the real boxes) finds no penetration, the end effector
    within 2 mm and the same base attitude. About a minute (several reshaping starts).
    """
    sc = load_scenario("panda_satellite")
    free = make_planner("ovf", sc).plan()
    result = make_planner("shooting", sc, attitude="minimize").plan()
    assert result.status is Status.SUCCESS, result.message
    final = result.attitude_figures()["attitude_final_deg"]
    assert final < 0.01 and final <= free.attitude_figures()["attitude_final_deg"] / 5.0
    report = ro.replay(sc.path, result.trajectory, sc.default_target, max_motion=0.005)
    assert report.penetrations == () and report.ee_error <= 2e-3, report.summary()
    assert report.base_rotation_error < math.radians(0.01)  # the oracle's base agrees
