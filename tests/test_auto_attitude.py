"""``auto`` with the satellite attitude modes, and the attitude error in ``ovf-pin plan``.

The field stages get ``auto``'s attitude options; the stages that leave the satellite free
(RRT, OMPL) are skipped with their reason; ``"target"`` ends with the shooting planner. A
planner without attitude modes refuses one by name, in Python and on the command line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("coal")

from ovf_pin import load_scenario, make_planner
from ovf_pin.cli import main
from ovf_pin.errors import PlanningInputError
from ovf_pin.model import FreeFloatingRobot, State
from ovf_pin.orientation import orientation_error
from ovf_pin.planners.apf import APFPlanner
from ovf_pin.planners.auto import AutoPlanner
from ovf_pin.planners.base import Status
from ovf_pin.planners.ovf import OVFPlanner
from ovf_pin.planners.registry import get_planner
from ovf_pin.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
#: The 2-DoF arm of case 1 without obstacles, to [1.0, -0.25] m: OVF's free plan turns the
#: satellite by 14.55° (tests/test_attitude.py's shooting test, here through auto).
FREE_FINAL_DEG = 14.5468


@pytest.fixture(scope="module")
def open_case1() -> Scenario:
    """The paper's 2-DoF arm, case 1's start and target, no obstacles."""
    case1 = load_scenario("case1")
    return Scenario(case1.robot, case1.initial, (), 0.0, default_target=case1.default_target)


@pytest.fixture(scope="module")
def three_joints() -> Scenario:
    """The planar 3-DoF arm among case 1's obstacles; its field stages take g_u = 20."""
    case1 = load_scenario("case1")
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0.0, 0.0, 0.0], [1.3, -2.5, -0.4])
    return Scenario(
        robot, State(q0, np.zeros(robot.nv)), case1.obstacles, case1.safe_zone,
        default_target=np.array([0.7, 0.05]),
        planner_options={"ovf": {"g_u": 20.0}, "apf": {"g_u": 20.0}},
    )  # fmt: skip


def test_the_planners_declare_their_attitude_modes():
    """Field planners and auto take all four modes; RRT (and OMPL) leave the satellite free."""
    every = ("free", "minimize", "hold", "target")
    assert OVFPlanner.attitude_modes == APFPlanner.attitude_modes == every
    assert AutoPlanner.attitude_modes == every
    assert get_planner("rrt").attitude_modes == ("free",)


def test_hold_runs_ovf_in_the_mode_with_autos_bound(three_joints):
    """auto, attitude "hold" 0.5°: OVF plans with that bound and the satellite stays in it."""
    auto = make_planner("auto", three_joints, attitude="hold", attitude_limit_deg=0.5)
    result = auto.plan()
    assert result.success, result.message
    assert result.extras["planned_by"] == "ovf"
    assert auto.producer.options.attitude == "hold"
    assert auto.producer.options.attitude_limit_deg == 0.5
    assert auto.producer.options.g_u == 20.0  # the scenario's [planner.ovf] is kept
    assert result.attitude_figures()["attitude_max_deg"] <= 0.5
    free = make_planner("auto", three_joints).plan()  # the same target turns it by ~17°
    assert free.success and free.attitude_figures()["attitude_max_deg"] > 5.0


def test_target_falls_back_to_shooting_without_spare_joints(open_case1):
    """2-DoF arm, ψ_T 6° above the free plan's: auto ends with shooting, which reaches it.

    OVF and APF fail, RRT and OMPL are skipped with their reason; the shooting planner
    reaches P_T and ψ_T within the tolerance.
    """
    want = FREE_FINAL_DEG + 6.0
    auto = make_planner("auto", open_case1, attitude="target", final_attitude_rpy_deg=[want])
    result = auto.plan()
    assert result.success, result.message
    stages = {t["method"]: t for t in result.extras["portfolio"]}
    assert list(stages) == ["ovf", "apf", "rrt_ovf", "ompl_control", "shooting"]
    assert stages["ovf"]["status"] != "success" and stages["apf"]["status"] != "success"
    for skipped in ("rrt_ovf", "ompl_control"):
        assert stages[skipped]["status"] == "not_run"
        assert "does not control the satellite's attitude" in stages[skipped]["message"]
    assert result.extras["planned_by"] == "shooting"
    assert auto.producer.options.attitude_tolerance_deg == 1.0  # the planners' default
    yaw = math.degrees(result.trajectory.base_pose[-1, 2])
    assert abs(yaw - want) < 1.0 and result.extras["attitude_error_deg"] < 1.0
    assert np.linalg.norm(result.trajectory.ee[-1] - open_case1.default_target) < 0.002


def test_a_free_stage_list_in_an_attitude_mode_is_refused(open_case1):
    """methods = (rrt,) with attitude "hold": nothing can plan it, and auto says why."""
    auto = make_planner("auto", open_case1, attitude="hold", methods=("rrt",))
    with pytest.raises(PlanningInputError, match="rrt: does not control the satellite"):
        auto.plan()


def test_bad_attitude_options_of_auto_are_refused(open_case1):
    """An unknown mode, a target without its attitude or with 3 angles in the plane."""
    with pytest.raises(PlanningInputError, match="attitude must be one of"):
        make_planner("auto", open_case1, attitude="keep")
    with pytest.raises(PlanningInputError, match="needs final_attitude_rpy_deg"):
        make_planner("auto", open_case1, attitude="target")
    with pytest.raises(PlanningInputError, match="1 finite angle"):
        make_planner("auto", open_case1, attitude="target", final_attitude_rpy_deg=[1, 2, 3])
    with pytest.raises(PlanningInputError, match="attitude_limit_deg must be positive"):
        make_planner("auto", open_case1, attitude="hold", attitude_limit_deg=0.0)


def test_rrt_refuses_an_attitude_mode_by_name(open_case1, capsys):
    """RRT with attitude "hold" (Python or --set): a message naming the planners that can.

    Attitude "free" is what it does and is taken.
    """
    with pytest.raises(PlanningInputError, match=r"'rrt' does not control .* plan it with"):
        make_planner("rrt", open_case1, attitude="hold")
    with pytest.raises(PlanningInputError, match=r"plan it with apf, auto, ovf, shooting$"):
        make_planner("rrt", open_case1, attitude="target")
    with pytest.raises(PlanningInputError, match="drop attitude_limit_deg"):
        make_planner("rrt", open_case1, attitude_limit_deg=2.0)
    assert make_planner("rrt", open_case1, attitude="free").name == "rrt"
    assert main(["plan", "case1", "--method", "rrt", "--set", "attitude=hold"]) == 2
    err = capsys.readouterr().err
    assert "does not control the satellite's attitude" in err and "ovf" in err


def _open_case1_file(tmp_path: Path) -> Path:
    """case1.toml without its obstacles (the 2-DoF arm, its start and target)."""
    text = (ROOT / "scenarios" / "case1.toml").read_text(encoding="utf-8")
    head = text.split("[[obstacles]]")[0].replace("../urdf/", f"{ROOT / 'urdf'}/")
    path = tmp_path / "open_case1.toml"
    path.write_text(head + "[target]\ndefault = [1.0, -0.25]\n", encoding="utf-8")
    return path


def test_plan_reports_the_final_attitude_error(tmp_path, capsys):
    """`plan --method shooting`: a printout line, the JSON key, and the written file's own.

    With --out the JSON's error is the written file's (recomputed from its last row), the
    planner's path's under ``planner_path``.
    """
    scene = _open_case1_file(tmp_path)
    want = FREE_FINAL_DEG + 6.0
    argv = ["plan", str(scene), "--method", "shooting", "--set", f"final_attitude_rpy_deg=[{want}]"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "attitude err " in out and "deg from the requested final satellite attitude" in out
    csv = tmp_path / "shot.csv"
    assert main([*argv, "--json", "--out", str(csv)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["attitude_error_deg"] < 1.0
    assert doc["planner_path"]["attitude_error_deg"] < 0.1  # a tenth of the 1° tolerance
    from ovf_pin.orientation import rotation_from_rpy
    from ovf_pin.trajectory import Trajectory

    written = Trajectory.read(csv)
    robot = load_scenario(scene).robot
    expect = orientation_error(
        robot.base_rotation(written.q[-1]),
        rotation_from_rpy((0.0, 0.0, math.radians(want))),
        np.empty(3),
    )
    assert doc["attitude_error_deg"] == pytest.approx(math.degrees(expect), abs=1e-9)


def test_a_free_plan_has_no_attitude_error_line(capsys):
    """Without a final attitude asked there is no attitude error (line or key)."""
    assert main(["plan", "case1", "--json"]) == 0
    assert "attitude_error_deg" not in json.loads(capsys.readouterr().out)
    assert main(["plan", "case1"]) == 0
    assert "attitude err" not in capsys.readouterr().out


def test_a_failed_target_plan_reports_its_attitude_error(capsys):
    """OVF with attitude "target" on case 1 (no spare joint): the JSON still says how far."""
    code = main(
        ["plan", "case1", "--json", "--set", "attitude=target",
         "--set", "final_attitude_rpy_deg=[30]", "--set", "k_step=300"]
    )  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert code == 1 and doc["status"] != Status.SUCCESS.value
    assert doc["attitude_error_deg"] > 0.0


def test_minimize_keeps_a_field_success_within_the_tolerance(three_joints):
    """3-DoF, "minimize": OVF ends within 1°, so no later stage runs (they say why)."""
    result = make_planner("auto", three_joints, attitude="minimize").plan()
    assert result.success and result.extras["planned_by"] == "ovf"
    stages = {t["method"]: t for t in result.extras["portfolio"]}
    assert stages["ovf"]["attitude_final_deg"] == pytest.approx(
        result.trajectory.attitude_figures()["attitude_final_deg"]
    )
    assert stages["ovf"]["attitude_final_deg"] <= 1.0
    assert "shooting" not in stages  # the first success within the tolerance is returned


def test_minimize_refines_a_success_beyond_the_tolerance_with_shooting(three_joints):
    """3-DoF, "minimize" with a 0.001° tolerance: shooting refines OVF's success.

    OVF's success is kept, the later stages before shooting are skipped, shooting runs, and
    the smaller final change is returned.
    """
    auto = make_planner("auto", three_joints, attitude="minimize", attitude_tolerance_deg=0.001)
    result = auto.plan()
    assert result.success
    stages = {t["method"]: t for t in result.extras["portfolio"]}
    assert stages["ovf"]["status"] == "success"
    for skipped in ("apf", "rrt_ovf", "ompl_control"):
        assert stages[skipped]["status"] == "not_run"
        assert "shooting stage looks for a smaller" in stages[skipped]["message"]
    assert "shooting" in stages
    finals = [t["attitude_final_deg"] for t in stages.values() if "attitude_final_deg" in t]
    returned = result.trajectory.attitude_figures()["attitude_final_deg"]
    assert returned == pytest.approx(min(finals))
    assert (
        result.extras["planned_by"]
        == min(
            (t for t in stages.values() if "attitude_final_deg" in t),
            key=lambda t: t["attitude_final_deg"],
        )["method"]
    )


def test_minimize_keeps_its_success_when_the_refinement_cannot_run(three_joints, monkeypatch):
    """A shooting stage that refuses the problem does not lose the field stage's success."""
    from ovf_pin.planners.shooting import ShootingPlanner

    def refuse(self, target):
        raise PlanningInputError("shooting: no final joints for this target")

    monkeypatch.setattr(ShootingPlanner, "_plan", refuse)
    auto = make_planner("auto", three_joints, attitude="minimize", attitude_tolerance_deg=0.001)
    result = auto.plan()
    assert result.success and result.extras["planned_by"] == "ovf"
    stages = {t["method"]: t for t in result.extras["portfolio"]}
    assert stages["shooting"]["status"] == "error"
    assert "no final joints" in stages["shooting"]["message"]
