"""``ovf-pin show``: view a scenario and a trajectory in the browser (meshcat), or as HTML.

The trajectory is planned (``--method``) or read from a file (``--traj``); ``--html`` writes
one self-contained HTML file that plays offline (:mod:`ovf_pin.viz.meshcat_view`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ovf_pin._limits import check_option_sizes
from ovf_pin.cli.arguments import (
    add_planner_args,
    check_out,
    check_tf,
    load_scenario,
    parse_override,
    target,
)
from ovf_pin.errors import OvfPinError
from ovf_pin.planners.registry import make_planner

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``show`` subcommand."""
    sh = sub.add_parser(
        "show",
        help="view a scenario and a trajectory in the browser (meshcat)",
        description=(
            "Open a meshcat scene of the scenario, animated along a planned trajectory "
            "(--method) or one read from a file (--traj); --html writes one self-contained "
            "HTML file instead, which plays offline."
        ),
    )
    add_planner_args(sh, method=None, rrt=())
    sh.add_argument("--traj", type=Path, help="trajectory file (.npz or .csv) to animate")
    sh.add_argument("--html", type=Path, help="write a self-contained HTML file")
    sh.add_argument("--tf", type=float, help="animation length t_f [s] (default: 10)")
    sh.add_argument(
        "--segments",
        action="store_true",
        help="draw the arm as segments between its joints, not its URDF visual meshes",
    )
    return sh


def run(args: argparse.Namespace) -> int:
    """``ovf-pin show``: write the HTML file, or serve the scene until Ctrl-C (exit 0)."""
    from ovf_pin.trajectory import Trajectory
    from ovf_pin.viz.meshcat_view import export_html, show

    if args.traj is not None and args.method is not None:
        raise OvfPinError("give either --traj FILE or --method, not both")
    check_tf(args.tf)
    check_out(args.html, (".html", ".htm"), "--html")
    scenario = load_scenario(args.scenario)
    t_f = 10.0 if args.tf is None else args.tf
    goal = target(args)
    trajectory = None
    if args.traj is not None:
        trajectory = Trajectory.read(args.traj)
        trajectory.check_robot(scenario.robot)
        if args.tf is not None:
            trajectory = trajectory.time_scaled(t_f)
    elif args.method is not None or goal is not None:
        overrides = dict(parse_override(t) for t in args.overrides)
        planner = make_planner(args.method or "ovf", scenario, **overrides)
        check_option_sizes(planner.options.to_dict())
        result = planner.plan(goal)
        print(f"{result.method.upper()}: {result.status.value} ({result.message})")
        goal = result.target
        if result.trajectory is not None:
            trajectory = result.trajectory.time_scaled(t_f)
    if goal is None:
        goal = scenario.default_target
    style = "segments" if args.segments else "auto"
    if args.html is not None:
        path = export_html(scenario, args.html, trajectory, goal, robot_style=style)
        print(f"wrote {path} (self-contained; open it in any browser)")
        return 0
    _, url = show(scenario, trajectory, goal, robot_style=style)
    print(f"meshcat: {url}  (Ctrl-C to quit)")
    try:
        import time

        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 0
