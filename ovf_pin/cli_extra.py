"""Command-line pieces of retiming and verification.

* ``ovf-pin plan ... [--time-optimal] [--verify ...]``: the written trajectory (``--out``) is
  the rest-to-rest retiming within the URDF's joint velocity and effort limits
  (:func:`ovf_pin.retime.retime`; RRT paths are shortcut first), of time of motion ``--tf``
  (the planner's ``t_f``) or time-optimal; ``--json`` gains a ``"timing"`` object.
* ``ovf-pin verify SCENARIO --method ovf [--samples 100] [--sigma 0.1] [--payload KG]
  [--seed 0] [--json] [--plot out.png]``: closed-loop Monte-Carlo of the retimed plan on
  perturbed models (:mod:`ovf_pin.verify`).

:mod:`ovf_pin.cli` registers these parsers and calls :func:`plan_timing` in its ``plan``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ovf_pin.errors import OvfPinError
from ovf_pin.planners import make_planner
from ovf_pin.planners.base import Planner, PlanResult
from ovf_pin.scenario import Scenario

if TYPE_CHECKING:  # toppra imports matplotlib: load ovf_pin.retime only when it is used
    from ovf_pin.retime import RetimeResult

__all__ = [
    "add_plan_arguments",
    "add_verify_parser",
    "check_plan_arguments",
    "cmd_verify",
    "plan_timing",
    "plan_verification",
    "timing_dict",
    "timing_lines",
    "verify_lines",
    "written_figures",
]

_PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def _add_mc_arguments(p: argparse.ArgumentParser, seed_flag: str) -> None:
    p.add_argument("--samples", type=int, default=100, help="Monte-Carlo samples (default 100)")
    p.add_argument(
        "--sigma",
        type=float,
        default=0.1,
        help="relative std of every body's mass and inertia (normal, default 0.1)",
    )
    p.add_argument("--payload", type=float, default=0.0, metavar="KG", help="payload at the EE")
    p.add_argument(seed_flag, dest="mc_seed", type=int, default=0, help="Monte-Carlo seed")
    p.add_argument("--plot", type=Path, help="write histograms (.png, .svg or .pdf)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_plan_arguments(plan: argparse.ArgumentParser) -> None:
    """``--time-optimal`` and ``--verify`` (with its Monte-Carlo options) for ``plan``."""
    plan.add_argument(
        "--time-optimal",
        action="store_true",
        help="write the time-optimal rest-to-rest trajectory within the URDF limits "
        "(default: rest to rest in --tf)",
    )
    plan.add_argument(
        "--verify",
        action="store_true",
        help="track the retimed plan in closed loop on perturbed models (see 'verify')",
    )
    _add_mc_arguments(plan, "--verify-seed")


def add_verify_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``verify`` subcommand."""
    from ovf_pin.cli import _add_planner_args

    vp = sub.add_parser(
        "verify",
        help="closed-loop Monte-Carlo of a retimed plan under model error",
        description=(
            "Plan, retime rest to rest within the URDF limits, then track the plan with the "
            "full free-floating dynamics on models whose masses and inertias are perturbed "
            "(computed torque on the nominal reduced dynamics plus joint PD). Reports the "
            "distributions of end-effector miss, minimum clearance and peak torque."
        ),
    )
    _add_planner_args(vp)
    vp.add_argument("--target", nargs="+", type=float, metavar="X", help="target P_T [m]")
    vp.add_argument("--tf", type=float, help="time of motion t_f [s] of the tracked plan")
    vp.add_argument("--time-optimal", action="store_true", help="track the time-optimal plan")
    vp.add_argument("--vertices", type=int, help="RRT: number of tree vertices")
    vp.add_argument("--json", action="store_true", help="print one JSON object")
    vp.add_argument(
        "--traj",
        type=Path,
        help="verify this trajectory file (.csv or .npz, e.g. from 'plan --out') instead of "
        "planning; a file whose plan did not succeed is refused",
    )
    _add_mc_arguments(vp, "--seed")
    return vp


def _check_plot(path: Path | None) -> None:
    """Fail before planning if the --plot file cannot be written (the CLI's --out check)."""
    from ovf_pin.cli import _check_out

    _check_out(path, _PLOT_SUFFIXES, "--plot")


def plan_timing(
    args: argparse.Namespace, planner: Planner, result: PlanResult
) -> tuple[RetimeResult | None, dict[str, Any] | None]:
    """The rest-to-rest retiming of a plan (RRT: shortcut first), or (None, None).

    Time of motion: the planner's ``t_f`` option (``--tf``), or time-optimal with
    ``--time-optimal``. Returns the retiming and the shortcut summary (RRT) or ``None``.
    """
    from ovf_pin.retime import retime

    if result.trajectory is None:
        return None, None
    traj, shortcut_info = result.trajectory, None
    producer = getattr(planner, "producer", None) or planner  # auto: the method that planned
    if producer.name == "rrt":
        from ovf_pin.planners.shortcut import shortcut

        short = shortcut(producer, traj, result.target)
        traj, shortcut_info = short.trajectory, short.to_dict()
    t_f = None
    if not getattr(args, "time_optimal", False):
        t_f = float(planner.options.to_dict().get("t_f", 20.0))
    return retime(planner.scenario.robot, traj, t_f), shortcut_info


#: The figures of a plan that describe its trajectory (``--json`` keys).
TRAJECTORY_FIGURES = (
    "final_ee",
    "final_error_m",
    "final_joints",
    "final_base",
    "min_clearance_m",
    "attitude_final_deg",
    "attitude_max_deg",
)


def written_figures(scenario: Scenario, trajectory: Any, target: Any) -> dict[str, Any]:
    """The figures of a written trajectory, recomputed from its rows.

    Args:
        scenario: The scenario planned (its checker measures the clearance).
        trajectory: The :class:`~ovf_pin.trajectory.Trajectory` written (``--out``).
        target: P_T (dim,) [m], world frame.

    Returns:
        ``final_ee``, ``final_error_m`` (|P_ee(last row) - P_T| [m]), ``final_joints``,
        ``final_base``, ``min_clearance_m`` (the smallest distance to the enlarged obstacles
        over the rows [m], ``None`` without obstacles), ``attitude_final_deg`` and
        ``attitude_max_deg`` (the satellite's rotation from its first row [deg]),
        ``trajectory_rows`` and ``trajectory_duration_s`` [s].
    """
    import math

    import numpy as np

    robot = scenario.robot
    ee = robot.ee_position(trajectory.q[-1])
    checker = scenario.checker
    clearance = min((checker.min_clearance(q) for q in trajectory.q), default=math.inf)
    return {
        "final_ee": [float(x) for x in ee],
        "final_error_m": float(np.linalg.norm(ee - np.asarray(target, dtype=float))),
        "final_joints": [float(x) for x in trajectory.joints[-1]],
        "final_base": [float(x) for x in trajectory.base_pose[-1]],
        "min_clearance_m": float(clearance) if math.isfinite(clearance) else None,
        **trajectory.attitude_figures(),
        "trajectory_rows": len(trajectory),
        "trajectory_duration_s": float(trajectory.duration),
    }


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


def plan_verification(
    args: argparse.Namespace,
    scenario: Scenario,
    planner: Planner,
    result: PlanResult,
    timing: RetimeResult | None,
) -> dict[str, Any] | None:
    """Run the Monte-Carlo of ``--verify`` on a retimed plan; its JSON summary or None."""
    from ovf_pin.verify import VerifyOptions, plot_verification, verify

    if timing is None or not timing.ok or not result.success:
        return None  # a failed plan is not verified: its "collision-free" would mislead
    opts = VerifyOptions(
        samples=args.samples, sigma=args.sigma, payload=args.payload, seed=args.mc_seed
    )
    o = planner.options.to_dict()
    eps = float(o.get("epsilon", o.get("tolerance", 0.002)))
    res = verify(scenario, timing, result.target, opts, epsilon=eps, progress=not args.no_progress)
    doc = res.to_dict()
    if args.plot is not None:
        doc["plot"] = str(plot_verification(res, args.plot))
    return doc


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


def cmd_verify(args: argparse.Namespace) -> int:
    """``ovf-pin verify``: plan, retime, Monte-Carlo; exit 0 if the plan succeeded."""
    from ovf_pin.cli import _parse_override, _target, load_scenario

    _check_plot(args.plot)
    _check_mc_arguments(args)
    scenario = load_scenario(args.scenario)
    if args.traj is not None:
        return _verify_file(args, scenario)
    overrides = dict(_parse_override(t) for t in args.overrides)
    if args.tf is not None:
        overrides["t_f"] = args.tf
    if args.vertices is not None:
        if args.method != "rrt":
            raise OvfPinError("--vertices is an RRT option; add --method rrt")
        overrides["vertices"] = args.vertices
    planner = make_planner(args.method, scenario, **overrides)
    result = planner.plan(_target(args))
    timing, shortcut_info = plan_timing(args, planner, result)
    doc = plan_verification(args, scenario, planner, result, timing)
    if args.json:
        out = {
            "scenario": scenario.name,
            "method": result.method,
            "plan_status": result.status.value,
            "timing": None if timing is None else timing_dict(timing, shortcut_info),
            "verify": doc,
        }
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(f"{result.method.upper()} on {scenario.name}: {result.status.value}")
        print("\n".join([*timing_lines(timing), *verify_lines(doc, result.status.value)]))
    return 0 if result.success and doc is not None else 1


def _verify_file(args: argparse.Namespace, scenario: Scenario) -> int:
    """``verify --traj FILE``: the Monte-Carlo of a trajectory file's path, retimed rest to rest.

    Refuses (exit 2) a file whose plan did not succeed; a file without a status (format
    version 1) is verified with a warning. The target is ``--target``, else the scenario's.
    """
    from ovf_pin.cli import _target
    from ovf_pin.retime import retime
    from ovf_pin.trajectory import Trajectory
    from ovf_pin.verify import VerifyOptions, plot_verification, verify

    for flag, value in (("--set", args.overrides), ("--vertices", args.vertices)):
        if value:
            raise OvfPinError(f"{flag} sets planner options; with --traj nothing is planned")
    traj = Trajectory.read(args.traj)
    traj.check_robot(scenario.robot)
    if traj.status is not None and traj.status != "success":
        raise OvfPinError(
            f"--traj {args.traj}: the plan of this trajectory did not succeed "
            f"({traj.status}{': ' + traj.message if traj.message else ''}); verify a "
            "successful plan"
        )
    target = _target(args)
    if target is None:
        target = scenario.default_target
    if target is None:
        raise OvfPinError(f"scenario {scenario.name!r} has no default target; give --target")
    from ovf_pin._validation import as_vector

    target = as_vector(target, scenario.robot.dim, "--target P_T [m]", error=OvfPinError)
    t_f = None if args.time_optimal else (args.tf if args.tf is not None else traj.duration)
    timing = retime(scenario.robot, traj, t_f)
    doc = None
    if timing.ok:
        opts = VerifyOptions(
            samples=args.samples, sigma=args.sigma, payload=args.payload, seed=args.mc_seed
        )
        res = verify(scenario, timing, target, opts, progress=not args.no_progress)
        doc = res.to_dict()
        if args.plot is not None:
            doc["plot"] = str(plot_verification(res, args.plot))
    status = traj.status or "unknown"
    if args.json:
        out = {
            "scenario": scenario.name,
            "trajectory_file": str(args.traj),
            "plan_status": traj.status,
            "timing": timing_dict(timing, None),
            "verify": doc,
        }
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(f"{args.traj} on {scenario.name}: plan status {status}")
        if traj.status is None:
            print("  warning      the file does not say whether its plan succeeded (version 1)")
        print("\n".join([*timing_lines(timing), *verify_lines(doc)]))
    return 0 if doc is not None else 1


def _check_mc_arguments(args: argparse.Namespace) -> None:
    """Fail before planning on bad Monte-Carlo options (samples, sigma, payload, seed)."""
    from ovf_pin.verify import VerifyOptions

    VerifyOptions(samples=args.samples, sigma=args.sigma, payload=args.payload, seed=args.mc_seed)


def check_plan_arguments(args: argparse.Namespace) -> None:
    """Fail before planning on a bad ``--plot`` or Monte-Carlo option of ``plan --verify``."""
    if getattr(args, "verify", False):
        _check_plot(args.plot)
        _check_mc_arguments(args)
