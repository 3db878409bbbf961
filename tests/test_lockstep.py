"""The lock-step engine (planners/_lockstep.py) against the reference loop, target by target.

The engine must give every target the result the reference loop (``field_reference``) gives
it, alone or in a batch of any size, with the compiled batch or the bindings: the same
status, steps, γ set and attempts, and the same end state within 1e-9. Every run
starts its distance queries cold (``geometry.reset_warm_start``), so the results are in fact
bit for bit the same, whatever ran before or beside a target, and that is what is asserted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from field_reference import reference_plan

from ovf_pin import FreeFloatingRobot, Scenario, State, load_scenario
from ovf_pin.backends import LocalBackend, chunk_size, chunks, solve_targets
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import make_planner
from ovf_pin.planners._lockstep import auto_slots

ROOT = Path(__file__).resolve().parents[1]


def _targets(scenario: Scenario, n: int, seed: int = 0) -> list[np.ndarray]:
    """The default target and n - 1 others spread over the scenario's grid."""
    rng = np.random.default_rng(seed)
    t0 = scenario.default_target
    if scenario.grid is None:
        lo, hi = t0 - 0.15, t0 + 0.15
    else:
        lo, hi = scenario.grid.lower, scenario.grid.upper
    return [t0] + [rng.uniform(lo, hi) for _ in range(n - 1)]


def _assert_same(one, many, tol: float) -> None:
    assert many.status == one.status, (one.message, many.message)
    assert many.steps == one.steps
    assert many.message == one.message
    assert many.extras.get("gamma") == one.extras.get("gamma")
    assert many.extras.get("closest_gamma") == one.extras.get("closest_gamma")
    a = [(x["status"], x["steps"], x["label"]) for x in one.extras.get("attempts", [])]
    b = [(x["status"], x["steps"], x["label"]) for x in many.extras.get("attempts", [])]
    assert a == b
    if one.trajectory is None:
        assert many.trajectory is None
        return
    for name in ("q", "v", "ee", "t"):
        x, y = getattr(one.trajectory, name), getattr(many.trajectory, name)
        assert x.shape == y.shape
        np.testing.assert_allclose(y, x, rtol=0.0, atol=tol, err_msg=name)


@pytest.mark.parametrize(
    ("source", "count", "slots"),
    [("case1", 6, 4), ("case3", 2, 16), (ROOT / "scenarios" / "spatial_demo.toml", 4, 3)],
)
def test_lockstep_gives_each_target_the_one_target_result(source, count, slots):
    scenario = load_scenario(source)
    targets = _targets(scenario, count)
    batch = make_planner("ovf", scenario).plan_many(targets, slots=slots)
    assert len(batch) == count
    statuses = set()
    for target, many in zip(targets, batch, strict=True):
        one = reference_plan(make_planner("ovf", scenario), target)
        _assert_same(one, many, tol=0.0)
        np.testing.assert_array_equal(many.target, one.target)
        statuses.add(one.status.value)
    if source == "case1":  # the batch mixed runs that stop for different reasons
        assert {"success", "collision"} <= statuses


def test_one_target_batch_is_bit_for_bit_and_reused_slots_restart_clean():
    """Bit for bit, also on a second call of the same engine (slots reused)."""
    scenario = load_scenario("case1")
    target = scenario.default_target
    one = reference_plan(make_planner("ovf", scenario), target)
    planner = make_planner("ovf", scenario)
    first = planner.plan_many([target])[0]
    _assert_same(one, first, tol=0.0)
    assert first.steps == 396
    other = planner.plan_many([np.array([1.3, -0.4]), target], slots=2)
    _assert_same(one, other[1], tol=0.0)


def test_prechecked_targets_keep_their_place_and_status():
    scenario = load_scenario("case1")
    inside = scenario.obstacles[0].center
    far = np.array([40.0, 0.0])
    targets = [inside, scenario.default_target, far]
    out = make_planner("ovf", scenario).plan_many(targets)
    assert [r.status.value for r in out] == ["target_in_obstacle", "success", "unreachable"]
    for r, t in zip(out, targets, strict=True):
        np.testing.assert_array_equal(r.target, t)
        assert r.planning_time_s >= 0.0


def test_stiffness_guard_slot_takes_the_one_target_step():
    """The 3-DoF arm at g_u = 50 needs sub-steps: that slot gets the one-target result."""
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0, 0, 0], [0.9, -2.3, 0.6])
    sc = Scenario(robot, State(q0, np.zeros(robot.nv)), [], 0.0)
    targets = [np.array([1.2, 0.3]), np.array([0.9, 0.6])]
    batch = make_planner("ovf", sc).plan_many(targets, slots=2)
    for target, many in zip(targets, batch, strict=True):
        one = reference_plan(make_planner("ovf", sc), target)
        assert one.extras.get("substeps", 1) > 1
        assert many.extras["substeps"] == one.extras["substeps"]
        _assert_same(one, many, tol=0.0)


def test_diverging_runs_stop_as_in_the_one_target_loop():
    """A rate bound the field exceeds at once: every γ set ends as diverged, same message."""
    scenario = load_scenario("case1")
    targets = _targets(scenario, 3)
    planner = make_planner("ovf", scenario, max_rate=0.05)
    batch = planner.plan_many(targets, slots=3)
    for target, many in zip(targets, batch, strict=True):
        one = reference_plan(make_planner("ovf", scenario, max_rate=0.05), target)
        assert one.status.value == "diverged"
        _assert_same(one, many, tol=0.0)


@pytest.mark.parametrize("engine", ["bindings", "auto"])
def test_capped_rates_in_lock_step(engine):
    """rate_cap scales θ̇_cmd in the engine as in the reference loop, bit for bit.

    Case 1's default target: uncapped the joint rates peak at about 47 rad/s, capped at
    1 rad/s the run still arrives, later; the second target's run that diverged uncapped
    (526 rad/s) stays within the cap. The commanded rates are capped, the recorded ones
    follow them through the torque loop (within 5 %).
    """
    scenario = load_scenario("case1")
    targets = _targets(scenario, 2, seed=4)
    cap = 1.0
    batch = make_planner("ovf", scenario, rate_cap=cap, engine=engine).plan_many(targets, slots=3)
    free = make_planner("ovf", scenario).plan_many(targets, slots=3)
    nb = scenario.robot.nb
    for target, many, uncapped in zip(targets, batch, free, strict=True):
        one = reference_plan(make_planner("ovf", scenario, rate_cap=cap), target)
        _assert_same(one, many, tol=0.0)
        assert many.steps != uncapped.steps
        assert np.abs(uncapped.trajectory.v[:, nb:]).max() > 20.0 * cap
        assert np.abs(many.trajectory.v[:, nb:]).max() < 1.05 * cap
    assert batch[0].success and free[0].success and batch[0].steps > free[0].steps
    assert free[1].status.value == "diverged" and batch[1].status.value == "max_steps"


def test_rows_of_a_chunk_and_the_automatic_sizes():
    scenario = load_scenario("case1")
    planner = make_planner("ovf", scenario)
    tasks = [(7, (1.3, -0.4)), (2, tuple(scenario.default_target))]
    rows = solve_targets(planner, tasks)
    assert [r["index"] for r in rows] == [7, 2]
    assert rows[1]["status"] == "success" and rows[1]["steps"] == 396
    # APF has no lock-step loop: its rows come from plan(), one by one.
    apf_rows = solve_targets(make_planner("apf", scenario), tasks)
    assert [r["index"] for r in apf_rows] == [7, 2]
    assert chunk_size(4096, 2) == 32 and chunk_size(10, 2) == 1 and chunk_size(0, 1) == 1
    parts = chunks(list(range(10)), 4)
    assert parts == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert auto_slots(3, 3) == 24 and auto_slots(100, 6) == 32 and auto_slots(0, 2) == 1
    assert LocalBackend(1).jobs == 1


def test_smooth_end_game_in_lock_step():
    """The smooth end game (rest rule, velocity damping with its cap) runs in lock step too."""
    scenario = load_scenario("case1")
    targets = _targets(scenario, 3, seed=4)
    batch = make_planner("ovf", scenario, end_game="smooth").plan_many(targets, slots=3)
    for target, many in zip(targets, batch, strict=True):
        one = reference_plan(make_planner("ovf", scenario, end_game="smooth"), target)
        _assert_same(one, many, tol=0.0)
    assert batch[0].success and "at rest" in batch[0].message


@pytest.mark.parametrize("engine", ["bindings", "auto"])
@pytest.mark.parametrize("source", ["case1", ROOT / "scenarios" / "spatial_demo.toml"])
def test_plan_gives_the_reference_loop_result_with_every_engine(source, engine):
    """plan() through the lock-step loop (one slot) is the reference loop's plan, bit for bit."""
    scenario = load_scenario(source)
    planner = make_planner("ovf", scenario, engine=engine)
    engine_of = planner._lockstep_engine(1)
    engine_of._allocate(1)
    if engine == "bindings":
        assert engine_of._batch is None
    reference = make_planner("ovf", scenario)
    for target in _targets(scenario, 3, seed=4):
        _assert_same(reference_plan(reference, target), planner.plan(target), tol=0.0)


def test_engine_option_is_checked():
    scenario = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="option engine must be one of auto, bindings"):
        make_planner("ovf", scenario, engine="gpu")


@pytest.mark.parametrize(
    "source",
    [
        "case1",
        "case3",
        ROOT / "scenarios" / "spatial_demo.toml",
        ROOT / "scenarios" / "ur5_satellite.toml",
    ],
    ids=["case1", "case3", "spatial_demo", "ur5"],
)
def test_apf_in_lock_step_gives_the_reference_loop_result(source):
    """APF runs in lock step too (maps and plan()): its stall test, P_G and repulsions."""
    scenario = load_scenario(source)
    targets = _targets(scenario, 4, seed=2)
    reference = make_planner("apf", scenario)
    batch = make_planner("apf", scenario).plan_many(targets, slots=3)
    single = make_planner("apf", scenario, engine="bindings")
    statuses = set()
    for target, many in zip(targets, batch, strict=True):
        one = reference_plan(reference, target)
        _assert_same(one, many, tol=0.0)
        _assert_same(one, single.plan(target), tol=0.0)
        assert many.extras.get("stall_point") == one.extras.get("stall_point")
        statuses.add(one.status.value)
    if source == "case1":  # the paper's APF stalls at a local minimum on case 1
        assert "local_minimum" in statuses


def test_a_singular_rkmk_solve_marks_the_slot_bad_and_leaves_the_others():
    """A singular stage solve ends that run as ``diverged`` (NaN rates), as the one-target step.

    The lock-step stages catch the solve's LinAlgError per slot: it must not escape the
    batch (the bug this guards against: an inlined raise inside the stage's ``try``).
    """
    from ovf_pin.planners import _lockstep

    slots, nv, nb = 3, 5, 3
    jr = np.tile(np.eye(nv), (slots, 1, 1))
    jr[1] = 0.0  # slot 1: a singular Jr(Ω)
    act = np.arange(slots, dtype=np.int64)
    rng = np.random.default_rng(0)
    v, a, vs = rng.normal(size=(3, slots, nv))
    k, o, bad = np.zeros((slots, nv)), np.zeros((slots, nv)), np.zeros(slots, dtype=bool)
    vs_in = vs.copy()
    _lockstep._stage_next(act, jr, nb, vs, v, a, 0.1, k, o, bad)
    assert bad.tolist() == [False, True, False]
    assert np.isnan(vs[1]).all() and (o[1] == 0.0).all()
    for s in (0, 2):  # Jr = I: k = vs, Ω = h k, v_s = v + h a
        np.testing.assert_array_equal(k[s], vs_in[s])
        np.testing.assert_array_equal(o[s], 0.1 * vs_in[s])
        np.testing.assert_array_equal(vs[s], v[s] + 0.1 * a[s])
    dq, v_next = np.zeros((slots, nv)), np.zeros((slots, nv))
    bad[:] = False
    _lockstep._stage_last(act, jr, nb, vs_in, v, k, k, a, a, a, a, 0.1, dq, v_next, bad)
    assert bad.tolist() == [False, True, False]
    assert np.isnan(v_next[1]).all() and (dq[1] == 0.0).all()
    assert np.isfinite(v_next[[0, 2]]).all()
