"""The OMPL planners (extra ``[ompl]``): the fixed-base baseline and the control planners."""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from oracles import links_clear, momentum_drift

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import Status, make_planner
from ovf_pin.planners._ompl import import_ompl
from ovf_pin.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
TOLERANCE = 0.002  # [m], OVF's ε


def _ompl():
    return pytest.importorskip("ompl")


def test_missing_ompl_says_how_to_install(monkeypatch):
    """Without OMPL, building an OMPL planner raises with the install command."""
    monkeypatch.setitem(sys.modules, "ompl", None)
    with pytest.raises(PlanningInputError, match=r"ovf-pin\[ompl\]"):
        import_ompl()
    with pytest.raises(PlanningInputError, match=r"ovf-pin\[ompl\]"):
        make_planner("ompl_control", load_scenario("case1"))


@pytest.fixture(scope="module")
def ur5():
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("the UR5 scenario needs example-robot-data (the [robots] extra)")
    return load_scenario(SCENARIOS / "ur5_satellite.toml")


@pytest.fixture(scope="module")
def fixed_plan(ur5):
    _ompl()
    from ovf_pin.planners.ompl_fixed import FixedBaseOptions, plan_fixed_base

    return plan_fixed_base(ur5, options=FixedBaseOptions(time_limit=5.0, seed=0))


def test_fixed_base_plan_is_valid_for_a_fixed_base(ur5, fixed_plan):
    """The OMPL path reaches the target and is clear when the satellite does not move."""
    assert fixed_plan.status == "success", fixed_plan.message
    assert fixed_plan.fixed_min_clearance_m > 0.0
    fixed = fixed_plan.fixed
    assert np.allclose(fixed.q[:, :7], ur5.initial.q[:7])  # the base held
    assert np.linalg.norm(fixed.ee[-1] - fixed_plan.target) <= TOLERANCE


def test_fixed_base_plan_misses_once_the_base_reacts(ur5, fixed_plan):
    """Replayed at zero momentum the base moves and the hand misses; the oracle agrees.

    The oracle re-integrates the satellite from the joint path in its own model: its base
    matches our replay, its end-effector error is our miss, and it is beyond the tolerance.
    The fixed-base trajectory itself is not a zero-momentum motion (its base disagrees).
    """
    sys.path.insert(0, str(Path(__file__).parent))
    import replay_oracle as ro

    path = SCENARIOS / "ur5_satellite.toml"
    rep = ro.replay(path, fixed_plan.replayed, fixed_plan.target, max_motion=0.005)
    assert rep.base_position_error < 1e-4 and rep.base_rotation_error < 1e-3
    assert abs(rep.ee_error - fixed_plan.miss_after_replay_m) < 1e-4
    assert fixed_plan.miss_after_replay_m > TOLERANCE
    assert fixed_plan.base_rotation_deg > 0.5
    held = ro.replay(path, fixed_plan.fixed, fixed_plan.target, collisions=False)
    assert held.base_rotation_error > 1e-2
    # The checker's verdict on the replay (enlarged boxes) and the oracle's (real meshes).
    assert fixed_plan.collides_after_replay == (fixed_plan.replay_min_clearance_m <= 0.0)
    if rep.penetrations:
        assert fixed_plan.collides_after_replay


def test_control_rrt_reaches_case1():
    """OMPL's control RRT with the zero-momentum propagator plans case 1 within ε.

    Independent checks: total momentum stays zero along the trajectory, and the link
    segments are clear of the real boxes at densely interpolated states.
    """
    _ompl()
    sc = load_scenario("case1")
    result = make_planner("ompl_control", sc, kind="rrt", time_limit=10.0, seed=0).plan()
    assert result.status is Status.SUCCESS, result.message
    traj = result.trajectory
    assert np.linalg.norm(traj.ee[-1] - result.target) <= TOLERANCE
    drift, scale = momentum_drift(sc.robot, traj)
    assert drift <= 1e-9 * max(scale, 1.0)
    model = sc.robot.model
    for a, b in zip(traj.q[:-1], traj.q[1:], strict=True):
        for s in np.linspace(0.0, 1.0, 9):
            assert links_clear(sc.robot, sc.obstacles, pin.interpolate(model, a, b, s))
    assert result.min_clearance_m > 0.0


def test_control_rrt_on_a_mounted_arm_passes_the_oracle(ur5):
    """A short UR5 reach replays clean in the oracle.

    No penetration, the hand within ε of the target and the base as planned.
    """
    _ompl()
    sys.path.insert(0, str(Path(__file__).parent))
    import replay_oracle as ro

    target = ur5.robot.ee_position(ur5.initial.q) + np.array([0.0, 0.06, 0.0])
    planner = make_planner("ompl_control", ur5, kind="rrt", time_limit=10.0, seed=0)
    result = planner.plan(target)
    assert result.status is Status.SUCCESS, result.message
    rep = ro.replay(SCENARIOS / "ur5_satellite.toml", result.trajectory, target, max_motion=0.005)
    assert not rep.penetrations, rep.summary()
    assert rep.ee_error <= TOLERANCE + 1e-9
    assert rep.base_position_error < 1e-4 and rep.base_rotation_error < 1e-3
    assert rep.joint_limit_violation == 0.0


def test_unknown_kind_and_unconstructible_planner_raise():
    """A kind outside the list, or one the bindings cannot construct, says what to use."""
    _ompl()
    sc = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="kind must be one of"):
        make_planner("ompl_control", sc, kind="prm")
    from ompl import control as oc

    from ovf_pin.planners.ompl_control import _constructible

    if not _constructible(oc.SST):
        with pytest.raises(PlanningInputError, match=r"cannot construct control\.SST"):
            make_planner("ompl_control", sc, kind="sst", time_limit=0.1).plan()
