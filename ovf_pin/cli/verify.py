"""``ovf-pin verify``: closed-loop Monte-Carlo of a retimed plan under model error.

``ovf-pin verify SCENARIO --method ovf [--samples 100] [--sigma 0.1] [--payload KG] [--seed 0]
[--json] [--plot out.png]`` plans, retimes rest to rest within the URDF limits and tracks the
plan on perturbed models (:mod:`ovf_pin.verify`); ``--traj FILE`` verifies a written
trajectory instead of planning.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ovf_pin.cli.arguments import (
    add_mc_arguments,
    add_planner_args,
    check_mc_arguments,
    check_plot,
    load_scenario,
    planner_overrides,
    target,
)
from ovf_pin.cli.retiming import (
    plan_timing,
    plan_verification,
    run_verification,
    timing_dict,
    timing_lines,
    verify_lines,
)
from ovf_pin.errors import OvfPinError
from ovf_pin.planners.registry import make_planner

if TYPE_CHECKING:
    from ovf_pin.scenario import Scenario

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``verify`` subcommand."""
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
    add_planner_args(vp, rrt=("--vertices",))
    vp.add_argument("--tf", type=float, help="time of motion t_f [s] of the tracked plan")
    vp.add_argument("--time-optimal", action="store_true", help="track the time-optimal plan")
    vp.add_argument("--json", action="store_true", help="print one JSON object")
    vp.add_argument(
        "--traj",
        type=Path,
        help="verify this trajectory file (.csv or .npz, e.g. from 'plan --out') instead of "
        "planning; a file whose plan did not succeed is refused",
    )
    add_mc_arguments(vp, "--seed")
    return vp


def run(args: argparse.Namespace) -> int:
    """``ovf-pin verify``: plan, retime, Monte-Carlo; exit 0 if the plan succeeded."""
    check_plot(args.plot)
    check_mc_arguments(args)
    scenario = load_scenario(args.scenario)
    if args.traj is not None:
        return _verify_file(args, scenario)
    planner = make_planner(args.method, scenario, **planner_overrides(args))
    result = planner.plan(target(args))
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
    from ovf_pin._validation import as_vector
    from ovf_pin.retime import retime
    from ovf_pin.trajectory import Trajectory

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
    goal = target(args)
    if goal is None:
        goal = scenario.default_target
    if goal is None:
        raise OvfPinError(f"scenario {scenario.name!r} has no default target; give --target")
    goal = as_vector(goal, scenario.robot.dim, "--target P_T [m]", error=OvfPinError)
    t_f = None if args.time_optimal else (args.tf if args.tf is not None else traj.duration)
    timing = retime(scenario.robot, traj, t_f)
    doc = None
    if timing.ok:
        doc = run_verification(args, scenario, timing, goal)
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
