"""End-effector pose targets: a point and an orientation of the end-effector frame.

The orientation error is compared with Pinocchio's log map; plans to rotated targets on the
bundled UR5 and Panda scenes are replayed by the independent oracle (its own model, base
re-integrated, real meshes), whose end-effector position and orientation must meet the
tolerances; the planar 3-DoF arm turns its hand to a chosen angle.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import replay_oracle as ro

from ovf_pin import FreeFloatingRobot, Scenario, State, Status, load_scenario, make_planner
from ovf_pin.errors import PlanningInputError
from ovf_pin.orientation import (
    orientation_error,
    rotation_from_quaternion,
    rotation_from_rpy,
    target_rotation,
)

ROOT = Path(__file__).resolve().parents[1]


def _random_rotation(rng):
    return pin.exp3(rng.normal(size=3) * rng.uniform(0.0, 3.0))


def test_orientation_error_is_the_log_map_of_the_relative_rotation():
    """e_R = log3(R_T R_ee^T), also for tiny angles and at π - 1e-9."""
    rng = np.random.default_rng(7)
    out = np.empty(3)
    for _ in range(200):
        r_ee, r_t = _random_rotation(rng), _random_rotation(rng)
        theta = orientation_error(r_ee, r_t, out)
        expected = pin.log3(r_t @ r_ee.T)
        np.testing.assert_allclose(out, expected, atol=1e-9)
        assert theta == pytest.approx(np.linalg.norm(expected), abs=1e-9)
    r_ee = _random_rotation(rng)
    for angle in (1e-9, 1e-4, math.pi - 1e-9):
        axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
        theta = orientation_error(r_ee, pin.exp3(angle * axis) @ r_ee, out)
        assert theta == pytest.approx(angle, abs=1e-8)
        np.testing.assert_allclose(out / max(theta, 1e-300), axis, atol=1e-4)


def test_rpy_and_quaternion_give_pinocchios_rotations():
    """R_z(y) R_y(p) R_x(r) as pin.rpy.rpyToMatrix; [x, y, z, w] as pin.Quaternion."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        rpy = rng.uniform(-3.0, 3.0, 3)
        np.testing.assert_allclose(rotation_from_rpy(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-12)
        quat = rng.normal(size=4)
        expected = pin.Quaternion(quat[3], *quat[:3]).normalized().matrix()
        np.testing.assert_allclose(rotation_from_quaternion(quat), expected, atol=1e-12)
    with pytest.raises(PlanningInputError, match="no direction"):
        rotation_from_quaternion([0.0, 0.0, 0.0, 0.0])


def _rotated_target(scenario, angle_deg: float) -> tuple[float, float, float]:
    """rpy [rad] of the initial hand orientation turned by angle_deg about world x."""
    r0 = scenario.robot.ee_rotation(scenario.initial.q)
    return tuple(pin.rpy.matrixToRpy(rotation_from_rpy((math.radians(angle_deg), 0, 0)) @ r0))


@pytest.mark.parametrize("name", ["ur5_satellite", "panda_satellite"])
def test_a_rotated_pose_is_reached_and_the_oracle_agrees(name):
    """20° and 45° turns of the hand at the default target: within 2 mm and 2° (oracle)."""
    path = ROOT / "scenarios" / f"{name}.toml"
    scenario = load_scenario(path)
    model = None
    for angle in (20.0, 45.0):
        rpy = _rotated_target(scenario, angle)
        result = make_planner("ovf", scenario, target_orientation=rpy).plan()
        assert result.status is Status.SUCCESS, result.message
        assert result.extras["orientation_error_deg"] < 2.0
        if model is None:
            desc = ro.read_scenario(path)
            model = ro.OracleModel(desc.mount, desc.boxes)
        report = ro.replay(path, result.trajectory, result.target, model=model, max_motion=0.005)
        assert report.penetrations == (), report.summary()
        assert report.ee_error <= 2e-3, report.summary()
        r_t = ro.rpy_matrix(rpy)
        turned = math.degrees(np.linalg.norm(pin.log3(r_t @ report.ee_rotation.T)))
        assert turned <= 2.0
        start = math.degrees(
            np.linalg.norm(pin.log3(r_t @ scenario.robot.ee_rotation(scenario.initial.q).T))
        )
        assert start == pytest.approx(angle, abs=1e-6)  # it had that far to turn


def test_the_planar_three_joint_arm_turns_its_hand_to_a_chosen_angle():
    """Planar: one angle; the 3-DoF arm reaches P_T with the hand at +0.3 rad from start."""
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0, 0, 0], [0.9, -2.3, 0.6])
    scenario = Scenario(robot, State(q0, np.zeros(robot.nv)), [], 0.0)
    start = robot.ee_rotation(q0)
    yaw0 = math.atan2(start[1, 0], start[0, 0])
    target = np.array([1.2, 0.3])
    result = make_planner("ovf", scenario, target_orientation=(yaw0 + 0.3,)).plan(target)
    assert result.status is Status.SUCCESS, result.message
    end = robot.ee_rotation(result.trajectory.q[-1])
    yaw = math.atan2(end[1, 0], end[0, 0])
    assert abs(yaw - (yaw0 + 0.3)) < math.radians(2.0)
    assert np.linalg.norm(result.trajectory.ee[-1] - target) < 0.002


def test_point_targets_are_planned_as_before():
    """No target_orientation: the paper's end game, no orientation figures."""
    scenario = load_scenario("case1")
    planner = make_planner("ovf", scenario)
    assert planner.options.end_game == "paper" and planner.target_rotation is None
    result = planner.plan()
    assert result.steps == 396 and "orientation_error_deg" not in result.extras


def test_bad_orientation_options_are_refused():
    """Wrong count, not numbers, the paper's end game with a pose, a zero tolerance."""
    case1 = load_scenario("case1")
    ur5 = load_scenario("ur5_satellite")
    with pytest.raises(PlanningInputError, match="one angle about z"):
        make_planner("ovf", case1, target_orientation=(0.1, 0.2, 0.3))
    with pytest.raises(PlanningInputError, match="roll, pitch, yaw"):
        make_planner("ovf", ur5, target_orientation=(0.1,))
    with pytest.raises(PlanningInputError, match="list of angles"):
        make_planner("ovf", ur5, target_orientation="up")
    with pytest.raises(PlanningInputError, match="needs end_game = 'smooth'"):
        make_planner("ovf", ur5, target_orientation=(0.0, 0.0, 0.0), end_game="paper")
    with pytest.raises(PlanningInputError, match="orientation_tolerance"):
        make_planner("ovf", ur5, target_orientation=(0.0, 0.0, 0.0), orientation_tolerance=0.0)
    with pytest.raises(PlanningInputError, match="finite"):
        target_rotation((0.0, math.nan, 0.0), 3)


def test_stale_numba_entries_are_removed_when_the_sources_change(tmp_path):
    """A cache entry compiled from other sources is deleted; one from these is kept."""
    from ovf_pin import _jit_cache

    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "kernel.py").write_text("from numba import njit\n")
    (pkg / "plain.py").write_text("x = 1\n")
    entry = [
        pkg / "__pycache__" / "kernel.f-1.py311.nbi",
        pkg / "__pycache__" / "kernel.f-1.py311.1.nbc",
    ]
    for path in entry:
        path.write_bytes(b"compiled")
    assert _jit_cache.ensure_fresh(pkg) == 2  # no record yet: nothing is trusted
    assert not any(p.exists() for p in entry)
    for path in entry:
        path.write_bytes(b"compiled")
    assert _jit_cache.ensure_fresh(pkg) == 0  # the same sources
    (pkg / "plain.py").write_text("x = 2\n")  # no numba in it: cannot change compiled code
    assert _jit_cache.ensure_fresh(pkg) == 0 and all(p.exists() for p in entry)
    (pkg / "kernel.py").write_text("from numba import njit\n# changed\n")
    assert _jit_cache.ensure_fresh(pkg) == 2
    assert not any(p.exists() for p in entry)


def _pose_scene(tmp_path, name, lines):
    """The bundled scene with lines added to its [target] table."""
    text = (ROOT / "scenarios" / f"{name}.toml").read_text()
    text = text.replace('"../urdf/', f'"{(ROOT / "urdf").as_posix()}/')  # the copy is elsewhere
    text = text.replace("[target]\n", "[target]\n" + "".join(f"{line}\n" for line in lines), 1)
    path = tmp_path / f"{name}_pose.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("name", "angle"), [("ur5_satellite", 30.0), ("panda_satellite", 45.0)])
def test_a_pose_target_from_the_file_is_planned_and_the_written_file_replays(
    tmp_path, capsys, name, angle
):
    """[target] orientation_rpy_deg: ovf-pin plan (auto) writes a file the oracle accepts.

    (The Panda's 15° and 30° turns about x plan, but their rest-to-rest retiming fails:
    TOPP-RA finds no law within the limits on the first piece; docs/pose_targets.md.)
    """
    import json

    from ovf_pin.cli import main
    from ovf_pin.trajectory import Trajectory

    scenario = load_scenario(name)
    rpy = _rotated_target(scenario, angle)
    rpy_deg = [math.degrees(a) for a in rpy]
    lines = [f"orientation_rpy_deg = {rpy_deg}", "orientation_tolerance_deg = 1.5"]
    path = _pose_scene(tmp_path, name, lines)
    loaded = load_scenario(path)
    np.testing.assert_allclose(loaded.target_orientation, rpy, atol=1e-12)
    assert loaded.orientation_tolerance == pytest.approx(math.radians(1.5))
    out = tmp_path / "pose.csv"
    assert main(["plan", str(path), "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["planned_by"] == "ovf" and doc["orientation_error_deg"] < 1.5
    assert doc["planner_path"]["orientation_error_deg"] < 1.5
    stages = {t["method"]: t["status"] for t in doc["portfolio"]}
    assert set(stages) == {"ovf"}  # OVF succeeded first
    written = Trajectory.read(out)
    report = ro.replay(path, written, loaded.default_target, max_motion=0.005)
    assert report.penetrations == () and report.ee_error <= 2e-3, report.summary()
    turned = math.degrees(np.linalg.norm(pin.log3(ro.rpy_matrix(rpy) @ report.ee_rotation.T)))
    assert turned <= 2.0
    # --json describes the file: the oracle's angle, its base re-integrated (< 1e-4 rad off)
    assert doc["orientation_error_deg"] == pytest.approx(turned, abs=0.01)


def test_the_cli_flag_gives_the_orientation_in_degrees(capsys):
    """--target-rpy-deg: the same pose as the file's, from the command line."""
    import json

    from ovf_pin.cli import main

    scenario = load_scenario("ur5_satellite")
    rpy_deg = [math.degrees(a) for a in _rotated_target(scenario, 20.0)]
    args = ["plan", "ur5_satellite", "--method", "ovf", "--json", "--target-rpy-deg"]
    assert main([*args, *map(str, rpy_deg)]) == 0
    assert json.loads(capsys.readouterr().out)["orientation_error_deg"] < 2.0
    assert main(["plan", "ur5_satellite", "--target-rpy-deg", "10"]) == 2
    assert "roll, pitch and yaw" in capsys.readouterr().err


def test_bad_target_tables_name_the_key(tmp_path):
    """Radians above 2π, two orientations, a zero tolerance, a planar rpy, a point planner."""
    from ovf_pin.errors import ScenarioError

    cases = [
        ("ur5_satellite", ["orientation_rpy = [0.0, 90.0, 0.0]"], "orientation_rpy_deg"),
        ("ur5_satellite", ["orientation_rpy = [0, 0, 0]", "orientation_quat = [0, 0, 0, 1]"],
         "not several"),
        ("ur5_satellite", ["orientation_quat = [0, 0, 0, 0]"], "no direction"),
        ("ur5_satellite", ["position_tolerance = 0.0"], "positive"),
        ("case1", ["orientation_rpy_deg = [0, 0, 0]"], "orientation_rpy_deg"),
    ]  # fmt: skip
    for name, lines, match in cases:
        with pytest.raises(ScenarioError, match=match):
            load_scenario(_pose_scene(tmp_path, name, lines))
    posed = load_scenario(_pose_scene(tmp_path, "case1", ["orientation_deg = 10"]))
    assert posed.target_orientation == pytest.approx((math.radians(10.0),))
    with pytest.raises(PlanningInputError, match="plans to points"):
        make_planner("rrt", posed)
    tolerant = load_scenario(_pose_scene(tmp_path, "case1", ["position_tolerance = 0.004"]))
    assert make_planner("ovf", tolerant).options.epsilon == 0.004
    assert make_planner("rrt", tolerant).options.tolerance == 0.004
