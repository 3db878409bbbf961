"""Tests of OVF's geometric γ order (option ``gamma_order="geometric"``)."""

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


# ---------------------------------------------------------------------- lazy sets
def _eager_paper_sets(m):
    """The eq. (29) list as it was built before the sets became lazy (the reference)."""
    return [
        tuple(-1 if ((z + 2 ** (i - 1) - 1) // 2 ** (i - 1)) % 2 else 1 for i in range(1, m + 1))
        for z in range(1, 2**m + 1)
    ]


def _eager_geometric(sets, start, target, centers):
    """The geometric order as a sort over all 2^m sets by (cost, z): the reference."""
    import math

    dx, dy = target[0] - start[0], target[1] - start[1]
    norm = math.hypot(dx, dy) or 1.0
    offsets = [(dx * (c[1] - start[1]) - dy * (c[0] - start[0])) / norm for c in centers]
    favoured = [1 if s > 0.0 else -1 for s in offsets]

    def cost(item):
        z, gammas = item
        flipped = sum(abs(s) for s, g, f in zip(offsets, gammas, favoured, strict=True) if g != f)
        return flipped, z

    return [g for _, g in sorted(enumerate(sets), key=cost)]


def test_lazy_orders_equal_the_eager_lists_up_to_ten_obstacles():
    """For m <= 10 both lazy orders equal the old eager lists, set for set.

    Centres are random, on the line (zero cost, ties by z), on a few repeated offsets (ties
    of equal cost) and on a coarse lattice (float ties that depend on the summation order).
    """
    rng = np.random.default_rng(7)
    for m in range(11):
        assert list(gamma_sets(m)) == _eager_paper_sets(m)
        for kind in range(5):
            if kind == 0:
                centers = rng.uniform(-1.0, 2.0, (m, 2))
            elif kind == 1:
                centers = np.column_stack([rng.uniform(-1, 2, m), np.zeros(m)])
            elif kind == 2:
                centers = np.column_stack(
                    [rng.uniform(-1, 2, m), rng.choice([-0.3, 0.0, 0.1, 0.3], m)]
                )
            elif kind == 3:
                centers = np.column_stack(
                    [rng.uniform(-1, 2, m), rng.choice([0.1, 0.2, 0.30000000000000004, -0.1], m)]
                )
            else:
                centers = rng.integers(-3, 4, (m, 2)) * 0.1
            centers = [tuple(float(x) for x in c) for c in centers]
            target = (2.0, 0.0) if kind < 4 else (1.0, 0.7)
            lazy = geometric_gamma_order(gamma_sets(m), (0.0, 0.0), target, centers)
            eager = _eager_geometric(_eager_paper_sets(m), (0.0, 0.0), target, centers)
            assert len(lazy) == 2**m
            assert list(lazy) == eager, (m, kind)
            k = min(5, 2**m)
            assert [lazy[i] for i in range(k)] == eager[:k]


def test_first_sets_of_thirty_obstacles_are_cheap():
    """m = 30 (2^30 sets): the first 200 sets of either order cost little memory (lazy)."""
    import tracemalloc

    rng = np.random.default_rng(3)
    centers = [tuple(c) for c in rng.uniform(-1.0, 2.0, (30, 2))]
    tracemalloc.start()
    paper = gamma_sets(30)
    geo = geometric_gamma_order(paper, (0.0, 0.0), (2.0, 0.0), centers)
    first = [geo[k] for k in range(200)]
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(paper) == 2**30 and len(geo) == 2**30
    assert paper[0] == (-1,) * 30 and paper[-1] == (1,) * 30
    assert paper[5] == (1, -1, 1) + (-1,) * 27
    assert len(set(first)) == 200
    assert peak < 20e6  # [bytes]


def _with_far_obstacles(sc, count):
    """case 1 plus ``count`` small boxes beyond the FIRAS range d_0 = 10 m (inert)."""
    import dataclasses

    from ovf_pin.obstacles import Box

    far = [Box.planar([-30.0 - 0.5 * i, 30.0], 0.1, 0.1, 0.0, f"far{i}") for i in range(count)]
    return dataclasses.replace(sc, obstacles=(*sc.obstacles, *far), name="case1_far")


def test_thirty_obstacles_plan_as_fast_as_three():
    """case 1 with 27 inert boxes added (30 obstacles, 2^30 γ sets) plans case 1's result.

    The first set of eq. (29) succeeds: the same 396 steps after one attempt (the sets are
    not listed in full first, which would never end for 30 obstacles); the far boxes keep
    γ = -1. ``max_attempts`` bounds the sets a failing target tries.
    """
    sc = load_scenario("case1")
    target = np.array([1.0, -0.25])
    three = make_planner("ovf", sc).plan(target)
    big = _with_far_obstacles(sc, 27)
    r = make_planner("ovf", big).plan(target)
    assert r.status is Status.SUCCESS and three.status is Status.SUCCESS
    assert r.steps == three.steps == 396
    assert r.extras["gamma"] == [-1] * 30
    np.testing.assert_allclose(r.final_joints, three.final_joints, atol=1e-9)
    assert len(r.extras["attempts"]) == 1
    capped = make_planner("ovf", big, max_attempts=2, k_step=20).plan(target)
    assert capped.status is not Status.SUCCESS
    assert len(capped.extras["attempts"]) == 2
    assert [a["label"] for a in capped.extras["attempts"]] == [list(s) for s in gamma_sets(30)[:2]]


def test_max_attempts_must_be_positive():
    """max_attempts = 0 tries nothing: refused with the option's name."""
    with pytest.raises(PlanningInputError, match="max_attempts"):
        make_planner("ovf", load_scenario("case1"), max_attempts=0)
