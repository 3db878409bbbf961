"""``ovf-pin figures``: the paper's figures (Figs. 4-11 of Rybus 2022) for a scenario."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ovf_pin._limits import check_option_sizes
from ovf_pin.cli.arguments import load_scenario, target
from ovf_pin.errors import OvfPinError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``figures`` subcommand."""
    fg = sub.add_parser(
        "figures",
        help="the paper's figures (Figs. 4-11) for a scenario",
        description="Write Figs. 4-11 of Rybus (2022) for a planar scenario.",
    )
    fg.add_argument("scenario", nargs="?", default="case1", help="scenario file or bundled name")
    fg.add_argument("--out", type=Path, default=Path("figures"), help="output directory")
    fg.add_argument("--target", nargs="+", type=float, metavar="X", help="target P_T [m]")
    fg.add_argument("--format", choices=["png", "svg", "pdf"], default="png")
    fg.add_argument("--vertices", type=int, help="RRT tree size (default 100000)")
    return fg


def run(args: argparse.Namespace) -> int:
    """``ovf-pin figures``: write the figures, print their paths (exit 0)."""
    from ovf_pin._validation import as_vector
    from ovf_pin.viz.figures import make_figures

    check_option_sizes({"vertices": args.vertices})
    if args.vertices is not None and args.vertices < 2:
        raise OvfPinError(
            f"--vertices must be at least 2 (the root and one more), got {args.vertices}"
        )
    scenario = load_scenario(args.scenario)
    goal = target(args)
    if goal is not None:
        goal = as_vector(goal, scenario.robot.dim, "--target P_T [m]", error=OvfPinError)
    files = make_figures(scenario, args.out, goal, args.format, args.vertices)
    for f in files:
        print(f)
    return 0
