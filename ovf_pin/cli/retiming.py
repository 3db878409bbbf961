"""The retiming and closed-loop verification of a plan, and their lines: what plan and verify share.

* ``ovf-pin plan ... [--time-optimal] [--verify ...]``: the written trajectory (``--out``) is
  the rest-to-rest retiming within the URDF's joint velocity and effort limits
  (:func:`ovf_pin.retime.retime`; RRT paths are shortcut first), of time of motion ``--tf``
  (the planner's ``t_f``) or time-optimal; ``--json`` gains a ``"timing"`` object.
* ``ovf-pin verify``: closed-loop Monte-Carlo of the retimed plan on perturbed models
  (:mod:`ovf_pin.verify`).

toppra (through :mod:`ovf_pin.retime`) imports matplotlib: both load only when a plan is
retimed.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from ovf_pin.cli.arguments import mc_options

if TYPE_CHECKING:
    import numpy as np

    from ovf_pin.planners.base import Planner, PlanResult
    from ovf_pin.retime import RetimeResult
    from ovf_pin.scenario import Scenario

__all__ = [
    "plan_timing",
    "plan_verification",
    "run_verification",
    "timing_dict",
    "timing_lines",
    "verify_lines",
]


def plan_timing(
    args: argparse.Namespace, planner: Planner, result: PlanResult
) -> tuple[RetimeResult | None, dict[str, Any] | None]:
    """The rest-to-rest retiming of a plan (RRT: shortcut first), or (None, None).

    A planner whose paths can be shortened (``Planner.shortcuts_paths``) has them shortcut
    before the retiming.

    Time of motion: the planner's ``t_f`` option (``--tf``), or time-optimal with
    ``--time-optimal``. Returns the retiming and the shortcut summary (RRT) or ``None``.
    """
    from ovf_pin.retime import retime

    if result.trajectory is None:
        return None, None
    traj, shortcut_info = result.trajectory, None
    producer = getattr(planner, "producer", None) or planner  # auto: the method that planned
    if producer.shortcuts_paths:
        from ovf_pin.planners.shortcut import shortcut

        short = shortcut(producer, traj, result.target)
        traj, shortcut_info = short.trajectory, short.to_dict()
    t_f = None
    if not getattr(args, "time_optimal", False):
        t_f = float(planner.options.to_dict().get("t_f", 20.0))
    return retime(planner.scenario.robot, traj, t_f), shortcut_info


def plan_verification(
    args: argparse.Namespace,
    scenario: Scenario,
    planner: Planner,
    result: PlanResult,
    timing: RetimeResult | None,
) -> dict[str, Any] | None:
    """Run the Monte-Carlo of ``--verify`` on a retimed plan; its JSON summary or None."""
    if timing is None or not timing.ok or not result.success:
        return None  # a failed plan is not verified: its "collision-free" would mislead
    o = planner.options.to_dict()
    eps = float(o.get("epsilon", o.get("tolerance", 0.002)))
    return run_verification(args, scenario, timing, result.target, eps)


def run_verification(
    args: argparse.Namespace,
    scenario: Scenario,
    timing: RetimeResult,
    target: np.ndarray,
    epsilon: float = 0.002,
) -> dict[str, Any]:
    """The Monte-Carlo of ``--samples`` etc. on a retimed path; its JSON summary.

    Args:
        args: The Monte-Carlo arguments (:func:`~ovf_pin.cli.arguments.add_mc_arguments`);
            ``--plot`` adds the histograms' path under ``"plot"``.
        scenario: The scenario the path was planned in.
        timing: A successful retiming of the path.
        target: P_T (dim,) [m], world frame.
        epsilon: End-effector error of a hit [m].
    """
    from ovf_pin.verify import plot_verification, verify

    progress = not args.no_progress
    res = verify(scenario, timing, target, mc_options(args), epsilon=epsilon, progress=progress)
    doc = res.to_dict()
    if args.plot is not None:
        doc["plot"] = str(plot_verification(res, args.plot))
    return doc


def timing_dict(timing: RetimeResult, shortcut_info: dict[str, Any] | None) -> dict[str, Any]:
    """The JSON ``"timing"`` object."""
    out = timing.to_dict()
    out["shortcut"] = shortcut_info
    return out


def timing_lines(timing: RetimeResult | None) -> list[str]:
    """Human-readable lines about the retiming."""
    if timing is None:
        return []
    if not timing.ok:
        return [f"  timing       {timing.status.value}: {timing.message}"]
    peaks = ", ".join(
        f"{name} {r:.3g}/{vl:.3g} rad/s {t:.3g}/{el:.3g} N m"
        for name, r, vl, t, el in zip(
            timing.limits.joint_names,
            timing.peak_rate,
            timing.limits.velocity,
            timing.peak_torque,
            timing.limits.effort,
            strict=True,
        )
    )
    optimal = (
        f"time-optimal {timing.optimal_duration_s:.4f} s"
        if math.isfinite(timing.optimal_duration_s)
        else "no time-optimal motion: no joint has a velocity or effort limit"
    )
    return [
        f"  timing       rest to rest in {timing.duration_s:.6g} s "
        f"({optimal}, {timing.stops} piece(s))",
        f"  peaks        {peaks} (peak/limit)",
    ]


def verify_lines(doc: dict[str, Any] | None, plan_status: str = "success") -> list[str]:
    """Human-readable lines of a verification summary."""
    if doc is None and plan_status != "success":
        return [f"  verify       not run: the plan did not succeed ({plan_status})"]
    if doc is None:
        return ["  verify       not run (no successful retiming)"]
    miss, clear = doc["miss_m"], doc["min_clearance_real_m"]

    def mm(x: float | None) -> str:
        return "-" if x is None else f"{x * 1e3:.2f}"

    lines = [
        f"  verify       {doc['samples']} samples, sigma {doc['sigma']:g}, payload "
        f"{doc['payload_kg']:g} kg: miss p50 {mm(miss['p50'])} p95 {mm(miss['p95'])} max "
        f"{mm(miss['max'])} mm (nominal {mm(doc['nominal']['miss_m'])} mm, "
        f"{doc['within_epsilon']:.0%} within ε)",
        f"               clearance to the real obstacles min {mm(clear['min'])} p5 "
        f"{mm(clear['p5'])} mm; collision-free {doc['collision_free_real']:.0%}",
    ]
    if "plot" in doc:
        lines.append(f"  plot         {doc['plot']}")
    return lines
