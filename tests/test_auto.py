"""``auto``: OVF, then a goal-biased RRT, within a time budget.

The portfolio's plan must be the producing method's own plan (compared with that method run
alone), its successes pass the independent replay (:mod:`replay_oracle`), and the budget
bounds the RRT stage.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("coal")

import arm_scenes
import replay_oracle as ro

from ovf_pin import load_scenario, make_planner
from ovf_pin.cli import main
from ovf_pin.errors import PlanningInputError


@pytest.fixture(scope="module")
def z1_scene(tmp_path_factory):
    """The Z1 scene of arm_scenes: OVF ends in a collision there, the RRT finds a path."""
    return arm_scenes.arm_scene("z1", tmp_path_factory.mktemp("auto"))


def test_a_mounted_arm_plans_with_auto_by_default_and_the_paper_with_ovf(capsys):
    """`ovf-pin plan` on a [satellite] scene runs auto; on the paper's case 1, OVF."""
    assert main(["plan", "ur5_satellite", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "auto" and doc["planned_by"] == "ovf"
    assert main(["plan", "case1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "ovf"


def test_the_portfolio_returns_the_methods_own_plan():
    """On the UR5 scene auto's plan is OVF's, state for state."""
    scenario = load_scenario("ur5_satellite")
    auto = make_planner("auto", scenario).plan()
    alone = make_planner("ovf", scenario).plan()
    assert auto.success and auto.extras["planned_by"] == "ovf"
    np.testing.assert_array_equal(auto.trajectory.q, alone.trajectory.q)
    assert [t["method"] for t in auto.extras["portfolio"]] == ["ovf"]  # it stopped there


def test_where_ovf_fails_the_rrt_stage_plans_and_the_replay_agrees(z1_scene):
    """Z1: OVF collides, the OVF-steered RRT's tree succeeds; the oracle replays it clean."""
    scenario = load_scenario(z1_scene)
    result = make_planner("auto", scenario, budget=0.0, seed=0).plan()
    stages = {t["method"]: t["status"] for t in result.extras["portfolio"]}
    assert stages["ovf"] != "success" and stages["rrt_ovf"] == "success"
    assert result.success and result.extras["planned_by"] == "rrt_ovf"
    report = ro.replay(z1_scene, result.trajectory, result.target, max_motion=0.005)
    assert report.penetrations == () and report.ee_error <= 2e-3 + 1e-9, report.summary()
    assert report.base_position_error < 1e-5 and report.base_rotation_error < 1e-4


def test_the_budget_bounds_the_rrt_stage(z1_scene):
    """The RRT stage gets the time left as its growth limit; the failure names each stage."""
    scenario = load_scenario(z1_scene)
    auto = make_planner("auto", scenario, budget=30.0, vertices=10**6)
    stage = auto._stage("rrt", 0.3)
    assert stage.options.time_limit == 0.3 and stage.options.vertices == 10**6
    assert auto._stage("ompl_control", 0.4).options.time_limit == 0.4
    assert auto._stage("rrt", None).options.time_limit == 0.0
    steered = auto._stage("rrt_ovf", 0.3).options  # OVF has run from the start already
    assert steered.time_limit == 0.3 and steered.vertices == 10**6 and not steered.from_start
    ovf_alone = make_planner("ovf", scenario).plan()
    result = make_planner("auto", scenario, budget=1e-9, vertices=10**6).plan()
    methods = ["ovf", "apf", "rrt_ovf", "ompl_control"]
    assert [entry["method"] for entry in result.extras["portfolio"]] == methods
    assert [entry["status"] for entry in result.extras["portfolio"]][1:] == ["not_run"] * 3
    assert not result.success
    assert "no method succeeded (ovf: " in result.message
    assert ovf_alone.status.value in result.message


def test_rrt_time_limit_stops_the_growth():
    """A 1 000 000-vertex tree with time_limit 0.2 s stops far below its cap."""
    scenario = load_scenario("case1")
    tree = make_planner("rrt", scenario, vertices=1_000_000, time_limit=0.2).build()
    assert 1 < len(tree) < 100_000
    assert tree.samples < 50 * 1_000_000


def test_bad_portfolios_are_refused(capsys):
    """Unknown or repeated methods; a map of auto; --budget without auto."""
    scenario = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="methods"):
        make_planner("auto", scenario, methods=("ovf", "ovf"))
    with pytest.raises(PlanningInputError, match="methods"):
        make_planner("auto", scenario, methods=("apf2",))
    assert main(["map", "case1", "--method", "auto"]) == 2
    assert "map --method auto" in capsys.readouterr().err
    assert main(["plan", "case1", "--budget", "3"]) == 2
    assert "--budget" in capsys.readouterr().err


def test_auto_out_file_of_an_rrt_plan_is_shortcut_and_reaches_the_target(
    tmp_path, z1_scene, capsys
):
    """--out of an RRT-produced auto plan: shortcut, retimed, ends within the tolerance."""
    out = tmp_path / "z1.csv"
    plain = ["--set", 'methods=["ovf", "apf", "rrt"]']  # the goal-biased RRT's tree path
    code = main(["plan", str(z1_scene), "--json", "--budget", "0", *plain, "--out", str(out)])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["planned_by"] == "rrt"
    assert doc["timing"]["shortcut"] is not None
    assert doc["final_error_m"] <= 2e-3


def test_compilation_does_not_spend_the_budget(z1_scene, monkeypatch):
    """OVF compiling for 1000 s (a first run) leaves a 30 s budget to APF and the RRT."""
    from ovf_pin import _compile_time
    from ovf_pin.planners.ovf import OVFPlanner

    plan = OVFPlanner._plan

    def compiling_plan(self, target):
        _compile_time.add(1000.0)
        return plan(self, target)

    monkeypatch.setattr(OVFPlanner, "_plan", compiling_plan)
    result = make_planner("auto", load_scenario(z1_scene), budget=30.0, seed=0).plan()
    stages = [t["status"] for t in result.extras["portfolio"]]
    assert stages[0] != "success" and "not_run" not in stages
    assert result.compile_time_s >= 1000.0


def test_the_sampling_stages_share_the_time_left(z1_scene):
    """Budget 2 s, OVF and APF failing: the tree gets 3/4 of the time left, OMPL the rest."""
    pytest.importorskip("ompl")
    result = make_planner("auto", load_scenario(z1_scene), budget=2.0, seed=0).plan()
    stages = {t["method"]: t for t in result.extras["portfolio"]}
    assert stages["ovf"]["status"] != "success" and stages["apf"]["status"] != "success"
    spent = stages["ovf"]["time_s"] + stages["apf"]["time_s"]
    rrt = stages["rrt_ovf"]
    if rrt["status"] == "not_run":  # a machine so loaded that OVF and APF took it all
        return
    assert 0.0 < rrt["time_limit_s"] <= 0.75 * (2.0 - spent) + 1e-9
    assert rrt["time_limit_s"] > 0.5 * (2.0 - spent)
    ompl = stages.get("ompl_control")
    if ompl is not None and ompl["status"] != "not_run":
        assert 0.0 < ompl["time_limit_s"] <= 2.0 - spent - rrt["time_s"] + 1e-9
