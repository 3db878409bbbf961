"""``ovf-pin map``: the effectiveness map of a method over a grid of targets (eq. 34).

Plans to every target of the scenario's grid on local worker processes or Ray actors
(:mod:`ovf_pin.backends`), writes results as they arrive, a summary JSON with δ and a map
PNG (:func:`ovf_pin.study.run_map`); ``--resume`` finishes a killed run.
"""

from __future__ import annotations

import argparse
import math
import re
import shlex
import sys
from pathlib import Path
from typing import Any

from ovf_pin.cli.arguments import add_planner_args, load_scenario, planner_overrides
from ovf_pin.errors import OvfPinError

__all__ = ["add_parser", "name_slug", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``map`` subcommand."""
    mp = sub.add_parser(
        "map",
        help="effectiveness map over a grid of targets (eq. 34)",
        description=(
            "Plan to every target of the scenario's grid; write results as they arrive, a "
            "summary JSON with the effectiveness δ and a map PNG. --resume finishes a killed "
            "run without recomputing finished targets."
        ),
    )
    add_planner_args(mp, target=False)
    mp.add_argument("--grid", type=int, metavar="N", help="N x N targets over the grid's area")
    mp.add_argument(
        "--attitude-limit",
        type=float,
        metavar="DEG",
        help="also report δ counting only successes whose satellite turned at most DEG",
    )
    mp.add_argument("--jobs", type=int, help="worker processes / Ray actors (default: all CPUs)")
    mp.add_argument("--backend", choices=["local", "ray"], default="local")
    mp.add_argument(
        "--address", help="Ray cluster address ('auto' or HOST:PORT); default: start a local one"
    )
    mp.add_argument(
        "--out", type=Path, help="study directory (default: maps/<scenario>_<method>_<N>)"
    )
    mp.add_argument("--resume", action="store_true", help="finish the study in --out")
    mp.add_argument("--no-progress", action="store_true", help="no progress bar")
    mp.add_argument("--no-plot", action="store_true", help="do not write map.png")
    return mp


def name_slug(name: str) -> str:
    """A safe folder-name fragment of a scenario name: letters, digits, ``.``, ``_``, ``-``.

    Anything else (``/``, ``..``, spaces, newlines, NUL, ...) becomes ``_``; leading dots and
    separators are dropped, so the result is never absolute, never ``..`` and never empty
    (``"scenario"`` then). At most 80 characters.
    """
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._-")[:80].rstrip("._-")
    return slug or "scenario"


def _resume_command(args: argparse.Namespace, out: Path) -> str:
    """The ``ovf-pin map`` command line that finishes an interrupted study."""
    parts = ["ovf-pin", "map", str(args.scenario), "--method", args.method]
    if args.grid is not None:
        parts += ["--grid", str(args.grid)]
    for text in args.overrides:
        parts += ["--set", text]
    for name in ("vertices", "seed", "jobs"):
        if getattr(args, name) is not None:
            parts += [f"--{name}", str(getattr(args, name))]
    if args.backend != "local":
        parts += ["--backend", args.backend]
    if args.address:
        parts += ["--address", args.address]
    parts += ["--resume", "--out", str(out)]
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    """``ovf-pin map``: exit 0 when the study is complete, 1 when interrupted."""
    from ovf_pin.backends import make_backend
    from ovf_pin.study import run_map

    if args.attitude_limit is not None and not (
        math.isfinite(args.attitude_limit) and args.attitude_limit >= 0.0
    ):
        raise OvfPinError(f"--attitude-limit must be >= 0 [deg], got {args.attitude_limit}")
    if args.method == "auto":
        raise OvfPinError(
            "map --method auto is not available: a map measures one method (ovf, apf or rrt)"
        )
    scenario = load_scenario(args.scenario)
    overrides = planner_overrides(args)
    grid = scenario.grid
    if grid is None:
        raise OvfPinError(f"scenario {scenario.name!r} has no [grid]; add one to the file")
    if args.grid is not None:
        if args.grid < 1:
            raise OvfPinError(f"--grid must be at least 1, got {args.grid}")
        grid = grid.with_shape(args.grid)
    # The scenario's name is free text: only its slug may choose a folder under ./maps.
    out = args.out or Path("maps") / f"{name_slug(scenario.name)}_{args.method}_{grid.shape[0]}"
    backend = make_backend(args.backend, args.jobs, args.address)
    try:
        summary = run_map(
            scenario,
            args.method,
            out,
            grid=grid,
            backend=backend,
            resume=args.resume,
            overrides=overrides,
            progress=not args.no_progress,
            plot=not args.no_plot,
            attitude_limit_deg=args.attitude_limit,
        )
    except KeyboardInterrupt:
        print(
            f"\novf-pin: interrupted. The results written so far in {out} are intact; finish "
            f"the study with:\n  {_resume_command(args, out)}",
            file=sys.stderr,
        )
        return 1
    _print_summary(summary, out)
    return 0


def _print_summary(summary: dict[str, Any], out: Path) -> None:
    """The printout of a finished map: δ, status counts, times, the satellite's rotation."""
    counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items())
    mean = summary["mean_planning_time_success_s"]
    delta, delta_real = summary["delta"], summary["delta_real"]
    if delta is None:
        head = f"δ undefined: {summary['delta_note']}"
    else:
        real = "undefined" if delta_real is None else f"{delta_real:.4f}"
        head = f"δ = {delta:.4f} (Π_Γ: targets in enlarged obstacles; {real} with the real ones)"
    print(
        f"{summary['method'].upper()} on {summary['scenario']}, {summary['targets']} targets: "
        f"{head}\n"
        f"  {counts}\n"
        f"  mean planning time of solved targets "
        f"{'-' if mean is None else f'{mean:.3f} s'}; wall time {summary['wall_time_s']:.1f} s "
        f"({summary['computed_this_run']} computed, {summary['resumed_with']} resumed)\n"
        f"  results in {out}"
    )
    median = summary.get("median_attitude_final_deg_success")
    if median is not None:
        print(
            f"  satellite rotation of solved targets: median {median:.3f} deg at the end, "
            f"{summary['max_attitude_max_deg_success']:.3f} deg at most"
            + (
                ""
                if summary.get("delta_attitude") is None
                else f"; δ within {summary['attitude_limit_deg']:g} deg: "
                f"{summary['delta_attitude']:.4f}"
            )
        )
