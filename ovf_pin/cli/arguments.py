"""Arguments several subcommands share, and the checks that run on them before any work.

Checks raise :class:`~ovf_pin.errors.OvfPinError` with a message that names the flag; the
command line prints it and exits 2 (see :mod:`ovf_pin.cli`).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovf_pin.errors import OvfPinError
from ovf_pin.planners.registry import available_planners, check_scenario_options

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

if TYPE_CHECKING:
    from ovf_pin.scenario import Scenario
    from ovf_pin.verify import VerifyOptions

__all__ = [
    "PLOT_SUFFIXES",
    "add_mc_arguments",
    "add_planner_args",
    "check_mc_arguments",
    "check_out",
    "check_plot",
    "check_tf",
    "load_scenario",
    "mc_options",
    "parse_override",
    "planner_overrides",
    "target",
]

#: File suffixes of a ``--plot`` of the Monte-Carlo histograms.
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def load_scenario(name: str) -> Scenario:
    """The scenario file or bundled name, its ``[planner.*]`` tables checked before any work."""
    from ovf_pin.scenario import load_scenario as load_file  # Pinocchio: not for --help

    scenario = load_file(name)
    check_scenario_options(scenario)
    return scenario


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (number, bool, array); bare words stay strings."""
    if "=" not in text:
        raise OvfPinError(f"--set expects KEY=VALUE, got {text!r}")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:  # tomllib recurses per nested array
        raise OvfPinError(
            f"--set {key}: the value nests arrays too deeply; give a flat list such as [-1, 1]"
        ) from None
    return key, value


def add_planner_args(
    p: argparse.ArgumentParser,
    *,
    method: str | None = "ovf",
    target: bool = True,
    rrt: tuple[str, ...] = ("--vertices", "--seed"),
) -> None:
    """The arguments of a subcommand that plans: what, with which method, and to where.

    The scenario, ``--method``, ``--set KEY=VALUE``, ``--target`` and the RRT flags
    (:func:`planner_overrides` reads them).

    Args:
        p: The subcommand's parser.
        method: The default of ``--method``; ``None``: plan only when asked (``show``).
        target: Add ``--target``.
        rrt: The RRT flags to add, of ``--vertices`` and ``--seed``.
    """
    p.add_argument(
        "scenario",
        nargs="?",
        default="case1",
        help="scenario TOML file or bundled name (case1, case2, case3); default: case1",
    )
    p.add_argument(
        "--method",
        default=method,
        choices=available_planners(),
        help="planner (default: ovf)" if method == "ovf" else "plan with this method",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a planner option, e.g. --set k_step=3000 --set 'gamma=[-1,1,1]'",
    )
    if target:
        p.add_argument(
            "--target",
            nargs="+",
            type=float,
            metavar="X",
            help="target P_T [m], world frame (X Y, or X Y Z); default: the scenario's",
        )
    helps = {"--vertices": "number of tree vertices", "--seed": "seed of the joint-space sampler"}
    for flag in rrt:
        p.add_argument(flag, type=int, help=f"RRT: {helps[flag]}")


def planner_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Planner option overrides from --set and the dedicated flags."""
    overrides = dict(parse_override(t) for t in args.overrides)
    if getattr(args, "tf", None) is not None:
        overrides["t_f"] = args.tf
    for name in ("vertices", "seed"):
        value = getattr(args, name, None)  # the flags a subcommand has (add_planner_args)
        if value is not None:
            if args.method not in ("rrt", "auto"):
                raise OvfPinError(f"--{name} is an RRT option; add --method rrt (or auto)")
            overrides[name] = value
    budget = getattr(args, "budget", None)
    if budget is not None:
        if args.method != "auto":
            raise OvfPinError("--budget is an option of --method auto")
        if not math.isfinite(budget) or budget < 0.0:
            raise OvfPinError(f"--budget must be a time >= 0 [s] (0: no limit), got {budget}")
        overrides["budget"] = budget
    seed = overrides.get("seed")
    if isinstance(seed, int) and not isinstance(seed, bool) and not 0 <= seed < 2**63:
        raise OvfPinError(f"--seed must be an integer from 0 to 2**63 - 1, got {seed}")
    return overrides


def target(args: argparse.Namespace) -> np.ndarray | None:
    """``--target`` P_T [m] as a vector, or ``None`` for the scenario's."""
    return None if args.target is None else np.array(args.target, dtype=float)


def check_out(path: Path | None, suffixes: tuple[str, ...], flag: str = "--out") -> None:
    """Fail before planning if the output file cannot be written."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise OvfPinError(f"{flag} {path}: use a file name ending in {' or '.join(suffixes)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OvfPinError(f"{flag} {path}: directory {parent} does not exist")
    if path.is_dir():
        raise OvfPinError(f"{flag} {path} is a directory; give a file name")


def check_tf(t_f: float | None) -> None:
    """Fail before planning on a ``--tf`` that is not a positive finite time [s]."""
    if t_f is not None and not (math.isfinite(t_f) and t_f > 0.0):
        raise OvfPinError(
            f"--tf: the time of motion t_f must be a positive finite time [s], got {t_f}"
        )


def add_mc_arguments(p: argparse.ArgumentParser, seed_flag: str) -> None:
    """The Monte-Carlo options of ``verify`` and ``plan --verify``; ``seed_flag`` sets its seed."""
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


def check_plot(path: Path | None) -> None:
    """Fail before planning if the --plot file cannot be written (as the --out check)."""
    check_out(path, PLOT_SUFFIXES, "--plot")


def mc_options(args: argparse.Namespace) -> VerifyOptions:
    """The Monte-Carlo options of :func:`add_mc_arguments` (samples, sigma, payload, seed)."""
    from ovf_pin.verify import VerifyOptions

    return VerifyOptions(
        samples=args.samples, sigma=args.sigma, payload=args.payload, seed=args.mc_seed
    )


def check_mc_arguments(args: argparse.Namespace) -> None:
    """Fail before planning on bad Monte-Carlo options (samples, sigma, payload, seed)."""
    mc_options(args)
