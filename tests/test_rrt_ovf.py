"""The OVF-steered RRT: OVF run from tree vertices reaches targets both OVF and RRT miss."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin import load_scenario, make_planner
from ovf_pin.planners.base import Status


def test_ovf_from_a_vertex_reaches_what_ovf_and_the_tree_miss():
    """Case 1, P_T = [0.8, -0.3]: OVF collides, a 3000-vertex goal-biased tree ends short.

    The OVF-steered RRT (deterministic without a time limit) succeeds from a tree vertex; its
    path keeps the system's centre of mass fixed (Pinocchio's, the zero-momentum check), is
    clear of the enlarged obstacles, and ends within the tolerance.
    """
    sc = load_scenario("case1")
    target = np.array([0.8, -0.3])
    assert make_planner("ovf", sc).plan(target).status is not Status.SUCCESS
    tree = make_planner("rrt", sc, vertices=3000, goal_bias=0.1).plan(target)
    assert tree.status is Status.NO_VERTEX
    result = make_planner("rrt_ovf", sc, vertices=3000).plan(target)
    assert result.status is Status.SUCCESS, result.message
    assert result.extras["stage"] == "ovf from a vertex" and result.extras["vertex"] > 0
    traj = result.trajectory
    model, data = sc.robot.model, sc.robot.model.createData()
    com = np.array([pin.centerOfMass(model, data, q)[:2] for q in traj.q])
    assert np.max(np.abs(com - com[0])) < 1e-6
    assert min(sc.checker.all_clearance(q) for q in traj.q) > 0.0
    assert np.linalg.norm(traj.ee[-1] - target) < 0.002
    # the two runs are the same (no randomness without a seed change, no time limit)
    again = make_planner("rrt_ovf", sc, vertices=3000).plan(target)
    assert np.array_equal(again.trajectory.q, traj.q)


def test_options_are_checked():
    """A share above one, a negative rate cap, a zero step limit: refused with the name."""
    from ovf_pin.errors import PlanningInputError

    sc = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="tree_share"):
        make_planner("rrt_ovf", sc, tree_share=1.5)
    with pytest.raises(PlanningInputError, match="rate_cap"):
        make_planner("rrt_ovf", sc, rate_cap=-1.0)
    with pytest.raises(PlanningInputError, match="capped_steps"):
        make_planner("rrt_ovf", sc, capped_steps=0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(PlanningInputError, match="rate_cap"):
            make_planner("ovf", sc, rate_cap=bad)


def test_with_a_time_limit_ovf_runs_from_more_vertices_than_tries(monkeypatch):
    """tries caps the OVF runs without a time limit; with one, they go on until it is spent.

    OVF from a vertex is replaced by a failure that takes no time, so every spread vertex of
    the tree is tried within the limit.
    """
    from ovf_pin.planners.base import PlanResult
    from ovf_pin.planners.rrt_ovf import OVFSteeredRRTPlanner

    calls = []

    def failing(self, q, target, **options):
        calls.append(q.copy())
        return PlanResult(Status.MAX_STEPS, "ovf", target, None, 0.0, 0, 0.0, "stub", {})

    monkeypatch.setattr(OVFSteeredRRTPlanner, "_ovf_from", failing)
    sc = load_scenario("case1")
    target = np.array([0.8, -0.3])
    options = {"vertices": 400, "tries": 2, "from_start": False, "spread": 0.05}
    capped = make_planner("rrt_ovf", sc, **options).plan(target)
    assert capped.status is not Status.SUCCESS and len(calls) == 2
    calls.clear()
    timed = make_planner("rrt_ovf", sc, time_limit=30.0, **options).plan(target)
    assert timed.status is not Status.SUCCESS
    assert len(calls) > 2
    assert f"OVF from {len(calls)} tree vertices" in timed.message


def test_a_checkpoint_sees_the_tree_so_far_and_can_stop_it():
    """RRTPlanner.build(checkpoint=...): the same tree as without one, cut where it says stop.

    Goal-biased case-1 tree without a time limit (deterministic): a checkpoint that never
    stops leaves the tree as it is; one that stops at its third call leaves a prefix of it,
    and saw views of exactly that prefix.
    """
    sc = load_scenario("case1")
    target = np.array([0.8, -0.3])
    options = {"vertices": 1500, "goal_bias": 0.1, "seed": 3}
    plain = make_planner("rrt", sc, **options).build(target=target)
    seen = []

    def never(ee, joints, q):
        seen.append(len(ee))
        assert ee.shape == (len(ee), 2) and joints.shape == (len(ee), 2) and q.shape[0] == len(ee)
        return False

    watched = make_planner("rrt", sc, **options).build(target=target, checkpoint=never)
    assert np.array_equal(watched.joints, plain.joints)
    assert seen and all(b >= a + 200 for a, b in itertools.pairwise(seen))  # every 200
    calls = []

    def third(ee, joints, q):
        calls.append(np.array(joints))
        return len(calls) == 3

    cut = make_planner("rrt", sc, **options).build(
        target=target, checkpoint=third, checkpoint_every=100
    )
    assert len(calls) == 3 and len(cut) == len(calls[-1]) < len(plain)
    assert np.array_equal(cut.joints, plain.joints[: len(cut)])
    assert np.array_equal(calls[-1], cut.joints)


#: A vertex of the seed-0 goal-biased tree on suite scene 15 (an SO-100 on a satellite's top
#: face), 5.1 mm from an enlarged box, where the tree's straight goal steps stopped: q (nq,).
_AGAINST_A_BOX = [
    1.047065922269391e-07, -2.0743983285592408e-05, 0.00010084244316707107,
    -7.55865960257774e-06, 4.28537809470454e-05, -0.00012253039056299946, 0.9999999915463617,
    -0.01784791468076511, 0.5242291767735578, -1.0679169831914466, -1.9672866530578261,
    -0.763174393613971,
]  # fmt: skip


def test_a_vertex_whose_ovf_run_diverges_gets_a_run_with_capped_rates(tmp_path):
    """From a vertex against a box OVF's repulsion diverges at once; capped, OVF arrives.

    The second run (rate_cap, one γ set, capped_steps) is what the vertex try returns, and
    it ends within the tolerance, clear of every enlarged obstacle.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "suite"))
    import generate

    sc = load_scenario(generate.scene(15, 0, tmp_path))
    target = np.asarray(sc.default_target)
    q = np.array(_AGAINST_A_BOX)
    assert 0.0 < sc.checker.all_clearance(q) < 0.006
    first = make_planner("ovf", sc.at_rest_from(q), epsilon=0.002).plan(target)
    assert first.status is Status.DIVERGED and first.steps < 10
    from ovf_pin.planners.rrt_ovf import _Tries

    planner = make_planner("rrt_ovf", sc)
    tries = _Tries(planner, target)
    assert tries.run(0, q[sc.robot.nbq :], q)
    vertex, result = tries.found
    assert vertex == 0 and result.steps <= planner.options.capped_steps
    assert len(result.extras["attempts"]) == 1
    assert np.linalg.norm(result.trajectory.ee[-1] - target) < 0.002
    assert min(sc.checker.all_clearance(x) for x in result.trajectory.q) > 0.0
    # without the second run the try fails with the first run's divergence
    tries = _Tries(make_planner("rrt_ovf", sc, rate_cap=0.0), target)
    assert not tries.run(0, q[sc.robot.nbq :], q)
    assert tries.best.status is Status.DIVERGED


#: A vertex of the 3000-vertex case-1 goal-biased tree (seed 0, P_T = [0.8, -0.3]), 2.9 mm
#: from an enlarged obstacle: q (nq,).
_NEAR_AN_OBSTACLE = [
    -0.005378771752772902, 0.01818260073096003, 0.8263953336837996, 0.563090359059399,
    -0.9155959166615465, -1.5724380329726158,
]  # fmt: skip


def test_an_ovf_run_whose_centre_of_mass_drifts_is_not_a_success():
    """From a case-1 vertex next to an obstacle, OVF reaches P_T but the CoM moves 9 mm.

    Zero momentum keeps the system's centre of mass fixed; Pinocchio's centerOfMass along the
    run says it moved by millimetres. The OVF-steered RRT's run from that vertex is a
    ``diverged`` failure whose message says so; with a tolerance above the drift it is the
    success OVF reported.
    """
    sc = load_scenario("case1")
    target = np.array([0.8, -0.3])
    q = np.array(_NEAR_AN_OBSTACLE)
    plain = make_planner("ovf", sc.at_rest_from(q), epsilon=0.002).plan(target)
    assert plain.status is Status.SUCCESS
    model, data = sc.robot.model, sc.robot.model.createData()
    com = np.array([pin.centerOfMass(model, data, x) for x in plain.trajectory.q])
    drift = float(np.max(np.linalg.norm(com - com[0], axis=1)))
    assert drift > 1e-3
    checked = make_planner("rrt_ovf", sc)._ovf_from(q, target)
    assert checked.status is Status.DIVERGED
    assert "centre of mass moved" in checked.message and "com_tolerance" in checked.message
    assert np.array_equal(checked.trajectory.q, plain.trajectory.q)  # the run is kept
    lenient = make_planner("rrt_ovf", sc, com_tolerance=2 * drift)._ovf_from(q, target)
    assert lenient.status is Status.SUCCESS


def test_tries_share_ovf_runs_between_nearest_first_and_at_random(monkeypatch):
    """The vertex tries: nearest P_T first with all γ sets, at random with a few, by share.

    OVF from a vertex is replaced by a failure that records its vertex and options and
    reports one run per γ set: 4 with all sets, ``max_attempts`` otherwise. Without a time
    limit the tries are deterministic. A try is random while the random tries have made less
    than ``explore_share`` of the runs: at a share of 1/4 and ``explore_sets = 1``, while the
    random runs are fewer than a third of the others. The tries with all γ sets are the same
    vertices in the same order as with ``explore_share = 0``; the others follow the seed's
    permutation of the tree and keep ``spread`` from every vertex tried before them.
    """
    from ovf_pin.planners.base import PlanResult
    from ovf_pin.planners.rrt_ovf import OVFSteeredRRTPlanner

    calls: list[tuple[np.ndarray, dict]] = []

    def failing(self, q, target, **options):
        calls.append((q.copy(), options))
        runs = [{}] * options.get("max_attempts", 4)
        return PlanResult(
            Status.MAX_STEPS, "ovf", target, None, 0.0, 0, 0.0, "stub", {"attempts": runs}
        )

    monkeypatch.setattr(OVFSteeredRRTPlanner, "_ovf_from", failing)
    sc = load_scenario("case1")
    target = np.array([0.8, -0.3])
    options = {"vertices": 400, "tries": 12, "from_start": False, "every": 10_000}
    make_planner("rrt_ovf", sc, explore_share=0.0, **options).plan(target)
    nearest_only = [q for q, _ in calls]
    assert len(nearest_only) == 12 and all(not o for _, o in calls)
    calls.clear()
    make_planner("rrt_ovf", sc, explore_sets=1, explore_share=0.25, **options).plan(target)
    assert len(calls) == 12
    pattern, nearest, drawn = "", 0, 0
    while len(pattern) < 12:  # the share rule, counted independently
        if 3 * drawn < nearest:
            pattern, drawn = pattern + "R", drawn + 1
        else:
            pattern, nearest = pattern + "N", nearest + 4
    assert pattern == "NRRNRNRNRRNR"
    assert "".join("R" if o else "N" for _, o in calls) == pattern
    assert all(o == {"max_attempts": 1} for _, o in calls if o)
    full = [q for q, o in calls if not o]
    for a, b in zip(full, nearest_only, strict=False):
        assert np.array_equal(a, b)
    tree = make_planner("rrt", sc, vertices=400, goal_bias=0.1).build(target=target)
    index = {tuple(q): i for i, q in enumerate(tree.q)}
    ranks = np.argsort(np.random.default_rng(0).permutation(len(tree)))  # vertex -> position
    positions = [int(ranks[index[tuple(q)]]) for q, o in calls if o]
    assert positions == sorted(positions)
    nb = sc.robot.nbq
    tried = [q[nb:] for q, _ in calls]
    for k, (q, o) in enumerate(calls):
        if o:
            assert all(np.linalg.norm(q[nb:] - other) >= 0.3 for other in tried[:k])


def test_explore_and_centre_of_mass_options_are_checked():
    """explore_sets 0, explore_share 1, com_tolerance 0: refused with the option's name."""
    from ovf_pin.errors import PlanningInputError

    sc = load_scenario("case1")
    with pytest.raises(PlanningInputError, match="explore_sets"):
        make_planner("rrt_ovf", sc, explore_sets=0)
    for bad in (1.0, -0.1):
        with pytest.raises(PlanningInputError, match="explore_share"):
            make_planner("rrt_ovf", sc, explore_share=bad)
    with pytest.raises(PlanningInputError, match="com_tolerance"):
        make_planner("rrt_ovf", sc, com_tolerance=0.0)
