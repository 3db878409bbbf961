"""Tests of OVF's geometric γ order (option ``gamma_order="geometric"``, issue 13 item 5)."""

from __future__ import annotations

import numpy as np
import pytest

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import Status, make_planner
from ovf_pin.planners._gamma import geometric_gamma_order
from ovf_pin.planners.ovf import gamma_sets
from ovf_pin.scenario import load_scenario


def test_geometric_order_is_a_permutation_led_by_the_favoured_sides():
    """All 2^m sets once each; the first passes each obstacle on the side the line favours.

    Line from (0, 0) to (2, 0): an obstacle centred above it (y > 0, to its left) is passed
    below, turning counter-clockwise around it (γ = +1); one below it, clockwise (γ = -1).
    The next sets flip the obstacle nearest the line first.
    """
    centers = [(0.5, 0.3), (1.0, -0.05), (1.5, -0.6)]
    sets = gamma_sets(3)
    order = geometric_gamma_order(sets, (0.0, 0.0), (2.0, 0.0), centers)
    assert sorted(order) == sorted(sets)
    assert len(set(order)) == 8
    assert order[0] == (1, -1, -1)
    assert order[1] == (1, 1, -1)  # flips obstacle 2, 0.05 m from the line
    assert order[-1] == (-1, 1, 1)  # flips all three
    # Mirrored start and target: every favoured side flips.
    back = geometric_gamma_order(sets, (2.0, 0.0), (0.0, 0.0), centers)
    assert back[0] == (-1, 1, 1)


def test_ties_keep_the_paper_order():
    """Obstacles on the line itself cost nothing to flip: the paper's order is kept."""
    sets = gamma_sets(2)
    order = geometric_gamma_order(sets, (0.0, 0.0), (1.0, 0.0), [(0.3, 0.0), (0.6, 0.0)])
    assert order == sets


def test_plan_with_geometric_order_and_default_unchanged():
    """case 1, P_T = [1, -0.25]: the paper order (default) still gives the 396-step plan.

    The geometric order also succeeds, and tries its own first set first.
    """
    sc = load_scenario("case1")
    target = np.array([1.0, -0.25])
    paper = make_planner("ovf", sc).plan(target)
    assert paper.status is Status.SUCCESS
    assert paper.steps == 396
    assert paper.extras["gamma"] == [-1, -1, -1]
    geo = make_planner("ovf", sc, gamma_order="geometric")
    r = geo.plan(target)
    assert r.status is Status.SUCCESS
    start = sc.robot.ee_position(sc.initial.q)
    first = geometric_gamma_order(gamma_sets(3), start, target, [b.center for b in sc.obstacles])
    assert r.extras["attempts"][0]["label"] == list(first[0])


def test_bad_gamma_order_is_refused():
    """An unknown order name raises PlanningInputError naming the option."""
    with pytest.raises(PlanningInputError, match="gamma_order"):
        make_planner("ovf", load_scenario("case1"), gamma_order="random")
