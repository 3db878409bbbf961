"""Tests of RRT path shortcutting (ovf_pin.planners.shortcut).

Independent pieces: every edge of the shortcut path is replayed here in fine straight steps
(``robot.propagate`` at 2 mrad, against the planner's 25 mrad sub-steps) and checked with the
exact slab test of :meth:`Box.intersects_segment` against the enlarged obstacles (no Coal).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from oracles import links_clear

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import make_planner
from ovf_pin.planners.shortcut import ShortcutOptions, shortcut
from ovf_pin.retime import joint_path_kind
from ovf_pin.scenario import load_scenario

VERTICES = 2000


@functools.cache
def rrt_plan(case: str):
    sc = load_scenario(case)
    planner = make_planner("rrt", sc, vertices=VERTICES)
    return sc, planner, planner.plan()


@functools.cache
def shortened(case: str, seed: int = 0):
    _, planner, result = rrt_plan(case)
    return shortcut(planner, result.trajectory, result.target, ShortcutOptions(seed=seed))


@pytest.mark.parametrize("case", ["case1", "spatial_demo"])
def test_shortcut_is_certified_and_shorter(case):
    """Shorter path, same start, re-propagated base, every edge clear at fine resolution."""
    sc, planner, result = rrt_plan(case)
    res = shortened(case)
    robot, traj = sc.robot, res.trajectory
    assert res.length_after <= res.length_before + 1e-12
    assert res.accepted >= 1  # a 2000-vertex tree path has detours to cut
    assert len(traj) < len(result.trajectory)
    np.testing.assert_array_equal(traj.q[0], sc.initial.q)
    assert joint_path_kind(traj) == "polyline"
    bound = max(
        planner.options.tolerance, float(np.linalg.norm(result.trajectory.ee[-1] - result.target))
    )
    assert res.final_error_m <= bound + 1e-12
    q = traj.q[0]
    boxes = sc.enlarged_obstacles
    for q_next in traj.q[1:]:
        a, b = q[robot.nbq :], q_next[robot.nbq :]
        m = max(1, math.ceil(np.linalg.norm(b - a) / 0.002))
        for k in range(1, m + 1):
            q, _ = robot.propagate(q, a + (b - a) * (k / m))
            assert links_clear(robot, boxes, q)
        # the stored vertex is where the zero-momentum motion along the edges takes the base
        np.testing.assert_allclose(q, q_next, atol=1e-9)
        q = q_next


def test_shortcut_is_seeded():
    """The same seed gives the same path; the result does not depend on hidden state."""
    _, planner, result = rrt_plan("case1")
    again = shortcut(planner, result.trajectory, result.target, ShortcutOptions(seed=0))
    np.testing.assert_array_equal(again.trajectory.q, shortened("case1").trajectory.q)
    none = shortcut(planner, result.trajectory, result.target, ShortcutOptions(attempts=0))
    assert none.accepted == 0 and none.length_after == pytest.approx(none.length_before)


def test_shortcut_needs_an_rrt():
    """Shortcutting a field planner's path is misuse."""
    sc = load_scenario("case3")
    ovf = make_planner("ovf", sc)
    result = ovf.plan()
    with pytest.raises(PlanningInputError, match="RRTPlanner"):
        shortcut(ovf, result.trajectory, result.target)
    with pytest.raises(PlanningInputError, match="attempts"):
        ShortcutOptions(attempts=-1)
