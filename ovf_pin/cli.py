"""The ``ovf-pin`` command line.

``ovf-pin plan [SCENARIO] [--method ovf] [--target X Y] [--json] [--out FILE] [--tf SECONDS]``
plans one trajectory; SCENARIO is a TOML file or a bundled name (default ``case1``).

Exit status: 0 when the plan succeeds, 1 when planning ends with a failure status (the reason
is printed), 2 on invalid input (the message says what to fix).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin import __version__
from ovf_pin.errors import OvfPinError
from ovf_pin.planners import available_planners, make_planner
from ovf_pin.planners.base import PlanResult
from ovf_pin.scenario import load_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["build_parser", "main"]


def _parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (number, bool, array); bare words stay strings."""
    if "=" not in text:
        raise OvfPinError(f"--set expects KEY=VALUE, got {text!r}")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _add_planner_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        default="case1",
        help="scenario TOML file or bundled name (case1, case2, case3); default: case1",
    )
    p.add_argument(
        "--method",
        default="ovf",
        choices=available_planners(),
        help="planner (default: ovf)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a planner option, e.g. --set k_step=3000 --set 'gamma=[-1,1,1]'",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ovf-pin``."""
    parser = argparse.ArgumentParser(
        prog="ovf-pin",
        description=(
            "Collision-free trajectory planning for manipulators on free-floating satellites "
            "(obstacle vector field method of Rybus 2022, with APF and RRT baselines)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"ovf-pin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    plan = sub.add_parser(
        "plan",
        help="plan one trajectory to a target",
        description="Plan a trajectory from the scenario's initial state to a target.",
    )
    _add_planner_args(plan)
    plan.add_argument(
        "--target",
        nargs="+",
        type=float,
        metavar="X",
        help="target P_T [m], world frame (X Y, or X Y Z); default: the scenario's",
    )
    plan.add_argument("--json", action="store_true", help="print one JSON object")
    plan.add_argument("--vertices", type=int, help="RRT: number of tree vertices")
    plan.add_argument("--seed", type=int, help="RRT: seed of the joint-space sampler")
    plan.add_argument(
        "--out",
        type=Path,
        help="write the trajectory retimed to t_f (.csv or .npz by suffix)",
    )
    plan.add_argument("--tf", type=float, help="time of motion t_f [s] of the written trajectory")
    return parser


def _fmt(vec: Sequence[float] | None, digits: int = 4) -> str:
    if vec is None:
        return "-"
    return "[" + ", ".join(f"{x:.{digits}f}" for x in vec) + "]"


def _human_summary(result: PlanResult, scenario_name: str) -> str:
    s = result.summary()
    lines = [
        f"{result.method.upper()} on {scenario_name}: {result.status.value}"
        + (f" ({result.message})" if result.message else ""),
        f"  target       {_fmt(s['target'])} m",
        f"  final ee     {_fmt(s['final_ee'])} m  (error {s['final_error_m'] or 0:.2e} m)",
        f"  final joints {_fmt(s['final_joints'])} rad",
        f"  final base   {_fmt(s['final_base'])} (x, y [m], yaw [rad])",
        f"  gamma        {s['gamma']}",
        f"  steps        {s['steps']}",
        f"  clearance    {s['min_clearance_m'] if s['min_clearance_m'] is not None else 'inf'} m"
        " (min to enlarged obstacles)",
        f"  planning     {s['planning_time_s']:.3f} s",
    ]
    return "\n".join(lines)


def _check_out(path: Path | None, suffixes: tuple[str, ...]) -> None:
    """Fail before planning if the output file cannot be written."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise OvfPinError(f"--out {path}: use a file name ending in {' or '.join(suffixes)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OvfPinError(f"--out {path}: directory {parent} does not exist")


def _cmd_plan(args: argparse.Namespace) -> int:
    _check_out(args.out, (".csv", ".npz"))
    scenario = load_scenario(args.scenario)
    overrides = dict(_parse_override(t) for t in args.overrides)
    if args.tf is not None:
        overrides["t_f"] = args.tf
    for name in ("vertices", "seed"):
        value = getattr(args, name)
        if value is not None:
            if args.method != "rrt":
                raise OvfPinError(f"--{name} is an RRT option; add --method rrt")
            overrides[name] = value
    planner = make_planner(args.method, scenario, **overrides)
    target = None if args.target is None else np.array(args.target, dtype=float)
    result = planner.plan(target)
    written = None
    if args.out is not None and result.trajectory is not None:
        t_f = float(planner.options.to_dict().get("t_f", result.trajectory.duration or 1.0))
        written = result.trajectory.retimed(t_f).write(args.out)
    if args.json:
        out = result.summary()
        out["scenario"] = scenario.name
        out["trajectory_file"] = None if written is None else str(written)
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(_human_summary(result, scenario.name))
        if written is not None:
            print(f"  trajectory   {written}")
        elif args.out is not None:
            print("  trajectory   none (nothing was integrated)")
    return 0 if result.success else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ovf-pin`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "plan":
            return _cmd_plan(args)
    except OvfPinError as exc:
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an output file that cannot be written
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command}")  # pragma: no cover
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
