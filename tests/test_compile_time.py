"""Compilation is counted apart from planning: ``compile_time_s`` beside ``planning_time_s``.

The first plan of a fresh installation compiles the numba kernels; that time must not be
reported as planning, nor spend a portfolio's budget.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from ovf_pin import _compile_time, load_scenario, make_planner
from ovf_pin.planners.ovf import OVFPlanner


def test_a_numba_compilation_is_counted_once():
    """A new njit function's first call grows the counter; its second call does not."""
    watch = _compile_time.Stopwatch()

    @njit(cache=False)
    def poly(x):
        total = 0.0
        for k in range(7):
            total += x**k / (k + 1.0)
        return total

    assert poly(0.5) == pytest.approx(sum(0.5**k / (k + 1.0) for k in range(7)))
    first = watch.compile_s
    assert first > 0.0
    poly(0.25)
    assert watch.compile_s == first


def test_planning_time_excludes_what_the_plan_compiled(monkeypatch):
    """1000 s of compilation inside a plan: compile_time_s has it, planning_time_s not."""
    plan = OVFPlanner._plan

    def compiling_plan(self, target):
        _compile_time.add(1000.0)
        return plan(self, target)

    monkeypatch.setattr(OVFPlanner, "_plan", compiling_plan)
    scenario = load_scenario("case1")
    result = make_planner("ovf", scenario).plan()
    assert result.success
    assert 1000.0 <= result.compile_time_s < 1000.0 + 60.0
    assert 0.0 <= result.planning_time_s < 1000.0
    assert result.summary()["compile_time_s"] == result.compile_time_s
    assert np.isfinite(result.summary()["planning_time_s"])


def test_a_tree_build_time_excludes_compilation(monkeypatch):
    """The RRT tree's build_time_s leaves out compilation during the growth."""
    from ovf_pin.planners.rrt import RRTPlanner

    kernel = RRTPlanner._kernel

    def compiling_kernel(self):
        _compile_time.add(1000.0)
        return kernel(self)

    monkeypatch.setattr(RRTPlanner, "_kernel", compiling_kernel)
    tree = make_planner("rrt", load_scenario("case1"), vertices=50).build()
    assert len(tree) == 50
    assert 0.0 <= tree.build_time_s < 1000.0
