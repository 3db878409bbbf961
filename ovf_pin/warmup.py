"""Compile the planners' numba kernels ahead of the first plan (``ovf-pin compile``).

The field engine, the field laws, the RRT edge kernel, the zero-momentum propagation and the
retimer are numba functions compiled with ``cache=True``: the first process that runs them
compiles them (about 2 min on a 2-core machine) and writes numba's disk cache, from which
every later process loads them in a fraction of a second. :func:`compile_kernels` runs a
short job of each kind on the bundled scenarios, so that the compilation happens here, once,
and the user's first ``ovf-pin plan`` loads compiled code. It is idempotent: with a warm
cache it only loads (a few seconds).

Each job is small (a few field steps, a tree of a few vertices, one retimed plan) and its
result is discarded: what matters is that it reaches every compiled function. The jobs cover
the planar and spatial field engine (point and pose targets, the attitude modes, the
certified steps), both field laws, the RRT edge kernel on segments and on meshes, the
collision checker's motion certificate, the shooting planner's propagation and the retimer.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["CompileReport", "compile_kernels"]


@dataclass
class CompileReport:
    """What :func:`compile_kernels` did.

    Attributes:
        compile_s: Wall time spent compiling (numba and, if it was stale, the C++ batch) [s].
        total_s: Wall time of the whole warm-up, loading included [s].
        jobs: (name, compile time [s]) of each job, in the order they ran.
    """

    compile_s: float = 0.0
    total_s: float = 0.0
    jobs: list[tuple[str, float]] = field(default_factory=list)


def _jobs() -> list[tuple[str, Callable[[], object]]]:
    """(name, job) pairs; each job runs a small plan that reaches one family of kernels."""
    from ovf_pin import load_scenario, make_planner
    from ovf_pin.geometry.certificate import ARC_MARGIN

    load_scenario = functools.cache(load_scenario)  # each bundled scene is loaded once

    def planar_fields() -> None:
        case1 = load_scenario("case1")
        target = case1.default_target
        make_planner("ovf", case1, k_step=20).plan(target)
        make_planner("ovf", case1, k_step=20, certify_steps=True).plan(target)
        make_planner("apf", case1, k_step=20).plan(target)
        make_planner("ovf", case1, k_step=20, attitude="hold").plan(target)
        make_planner("ovf", case1, k_step=20).plan_many([target, target], slots=2)

    def planar_rrt() -> None:
        case1 = load_scenario("case1")
        make_planner("rrt", case1, vertices=20, seed=0).build()

    def spatial_fields() -> None:
        ur5 = load_scenario("ur5_satellite")
        target = ur5.default_target
        make_planner("ovf", ur5, k_step=10).plan(target)
        make_planner("apf", ur5, k_step=10).plan(target)
        make_planner("ovf", ur5, k_step=10, target_orientation=(3.14, 0.0, -1.57)).plan(target)
        make_planner("ovf", ur5, k_step=10, attitude="minimize").plan(target)

    def spatial_rrt() -> None:
        ur5 = load_scenario("ur5_satellite")
        make_planner("rrt", ur5, vertices=5, seed=0).build()
        checker = ur5.checker  # its motion certificate, as shooting and certified steps call it
        clear, witness = checker.clearance_and_witness(ur5.initial.q)
        checker.certifies(clear, witness, clear, witness, ARC_MARGIN)
        checker.motion_bound(witness, witness)
        checker.body_motion_bounds(witness, witness)
        demo = load_scenario("spatial_demo")
        make_planner("rrt", demo, vertices=5, seed=0).build()

    def retiming() -> None:
        from ovf_pin.retime import retime

        case1 = load_scenario("case1")
        result = make_planner("ovf", case1).plan(case1.default_target)
        retime(case1.robot, result.trajectory, 20.0)

    return [
        ("planar field engine, OVF and APF laws", planar_fields),
        ("planar RRT edges", planar_rrt),
        ("spatial field engine, pose and attitude tasks", spatial_fields),
        ("spatial RRT edges on meshes and boxes", spatial_rrt),
        ("retimer", retiming),
    ]


def compile_kernels(progress: Callable[[str], None] | None = None) -> CompileReport:
    """Compile (or load from numba's cache) every numba kernel of the planners.

    Args:
        progress: Called with one line per job as it finishes (e.g. ``print``).

    Returns:
        The compile time of each job and in all.
    """
    from ovf_pin import _compile_time

    report = CompileReport()
    start = time.perf_counter()
    for name, job in _jobs():
        before = _compile_time.total()
        job()
        spent = _compile_time.total() - before
        report.jobs.append((name, spent))
        if progress is not None:
            progress(f"  {name}: {spent:.1f} s compiling")
    report.compile_s = sum(s for _, s in report.jobs)
    report.total_s = time.perf_counter() - start
    return report
