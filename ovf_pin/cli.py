"""The ``ovf-pin`` command line.

``ovf-pin plan [SCENARIO] [--method ovf] [--target X Y] [--json] [--out FILE] [--tf SECONDS]``
plans one trajectory; SCENARIO is a TOML file or a bundled name (default ``case1``).

Exit status: 0 when the plan succeeds, 1 when planning ends with a failure status (the reason
is printed) or a run is interrupted (Ctrl-C), 2 on invalid input (the message says what to
fix). No other status: an unexpected error in ovf-pin itself prints a one-line message asking
to report it (exit 1); ``--debug`` or ``OVF_PIN_DEBUG=1`` adds its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin import __version__, _jit_cache, _native, cli_extra
from ovf_pin._limits import check_option_sizes
from ovf_pin.errors import OvfPinError
from ovf_pin.planners import available_planners, check_scenario_options, make_planner
from ovf_pin.planners.base import PlanResult
from ovf_pin.scenario import Scenario
from ovf_pin.scenario import load_scenario as _load_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["build_parser", "main"]


def load_scenario(name: str) -> Scenario:
    """The scenario file or bundled name, its ``[planner.*]`` tables checked before any work."""
    scenario = _load_file(name)
    check_scenario_options(scenario)
    return scenario


def _parse_override(text: str) -> tuple[str, Any]:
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
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the Python traceback of an unexpected error (or set OVF_PIN_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    plan = sub.add_parser(
        "plan",
        help="plan one trajectory to a target",
        description="Plan a trajectory from the scenario's initial state to a target.",
    )
    _add_planner_args(plan)
    plan.set_defaults(method=None)  # resolved per scenario: auto on a [satellite], else ovf
    plan.add_argument(
        "--budget",
        type=float,
        metavar="SECONDS",
        help="auto: wall time for all its methods together (default 30 s; 0: no limit)",
    )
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
    cli_extra.add_plan_arguments(plan)
    cli_extra.add_verify_parser(sub)
    mp = sub.add_parser(
        "map",
        help="effectiveness map over a grid of targets (eq. 34)",
        description=(
            "Plan to every target of the scenario's grid; write results as they arrive, a "
            "summary JSON with the effectiveness δ and a map PNG. --resume finishes a killed "
            "run without recomputing finished targets."
        ),
    )
    _add_planner_args(mp)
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
    mp.add_argument("--vertices", type=int, help="RRT: number of tree vertices")
    mp.add_argument("--seed", type=int, help="RRT: seed of the joint-space sampler")
    mp.add_argument("--no-progress", action="store_true", help="no progress bar")
    mp.add_argument("--no-plot", action="store_true", help="do not write map.png")

    sh = sub.add_parser(
        "show",
        help="view a scenario and a trajectory in the browser (meshcat)",
        description=(
            "Open a meshcat scene of the scenario, animated along a planned trajectory "
            "(--method) or one read from a file (--traj); --html writes one self-contained "
            "HTML file instead, which plays offline."
        ),
    )
    sh.add_argument("scenario", nargs="?", default="case1", help="scenario file or bundled name")
    sh.add_argument("--method", choices=available_planners(), help="plan with this method")
    sh.add_argument("--target", nargs="+", type=float, metavar="X", help="target P_T [m]")
    sh.add_argument("--traj", type=Path, help="trajectory file (.npz or .csv) to animate")
    sh.add_argument("--html", type=Path, help="write a self-contained HTML file")
    sh.add_argument("--tf", type=float, help="animation length t_f [s] (default: 10)")
    sh.add_argument(
        "--segments",
        action="store_true",
        help="draw the arm as segments between its joints, not its URDF visual meshes",
    )
    sh.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")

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
    return parser


def _fmt(vec: Sequence[float] | None, digits: int = 4) -> str:
    """``[x, y, ...]`` with ``digits`` decimals; scientific notation from 1e6 on."""
    if vec is None:
        return "-"
    return (
        "[" + ", ".join(f"{x:.{digits}f}" if abs(x) < 1e6 else f"{x:.{digits}e}" for x in vec) + "]"
    )


def _base_line(pose: Any, dim: int) -> str:
    """A base pose with its units: planar (x, y, yaw), spatial position + roll/pitch/yaw."""
    if pose is None:
        return "-"
    pose = np.asarray(pose, dtype=float)
    if dim == 2:
        return f"{_fmt(pose)} (x, y [m], yaw [rad])"
    import pinocchio as pin

    x, y, z, w = pose[3:7]
    rpy = pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())
    return f"{_fmt(pose[:3])} m (x, y, z), roll/pitch/yaw {_fmt(rpy)} rad"


def _human_summary(
    result: PlanResult, scenario_name: str, written: dict[str, Any] | None = None
) -> str:
    """The printout of ``plan``; ``written``: the figures of the file written (``--out``)."""
    raw = result.summary()  # the planner's path
    s = {**raw, **(written or {})}
    clearance = s["min_clearance_m"]
    if s["final_ee"] is None:
        final = "  final ee     none (nothing was integrated)"
    else:
        final = f"  final ee     {_fmt(s['final_ee'])} m  (error {s['final_error_m']:.2e} m)"
    lines = [
        f"{result.method.upper()} on {scenario_name}: {result.status.value}"
        + (f" ({result.message})" if result.message else ""),
        f"  target       {_fmt(s['target'])} m",
        final,
    ]
    if s["final_joints"] is not None:
        lines.append(f"  final joints {_fmt(s['final_joints'])} rad")
        lines.append(f"  final base   {_base_line(s['final_base'], result.target.shape[0])}")
        lines.append(
            f"  attitude     {s['attitude_final_deg']:.3f} deg at the end, "
            f"{s['attitude_max_deg']:.3f} deg at most (satellite rotation from its start)"
        )
    if s["gamma"] is not None:
        lines.append(f"  gamma        {s['gamma']}")
    elif s.get("closest_gamma") is not None:
        tried = len(s.get("attempts") or [])
        lines.append(
            f"  gamma        none succeeded ({tried} γ set(s) tried; the closest run had "
            f"{s['closest_gamma']})"
        )
    lines += [
        f"  steps        {s['steps']}",
        "  clearance    "
        + ("inf (no obstacles)" if clearance is None else f"{clearance:.4f} m")
        + " (min to enlarged obstacles)",
        f"  planning     {s['planning_time_s']:.3f} s",
    ]
    if written is not None:
        lines.append(
            f"  written file {written['trajectory_rows']} rows over "
            f"{written['trajectory_duration_s']:.6g} s; final ee, joints, base and clearance "
            "above are the file's (the planner's path: error "
            f"{raw['final_error_m']:.2e} m, clearance "
            + ("inf" if raw["min_clearance_m"] is None else f"{raw['min_clearance_m']:.4f} m")
            + ")"
        )
    return "\n".join(lines)


def _json_ready(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (JSON has no inf or NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic):
        return _json_ready(value.item())
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    return value


def _check_out(path: Path | None, suffixes: tuple[str, ...], flag: str = "--out") -> None:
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


def _check_tf(t_f: float | None) -> None:
    if t_f is not None and not (math.isfinite(t_f) and t_f > 0.0):
        raise OvfPinError(
            f"--tf: the time of motion t_f must be a positive finite time [s], got {t_f}"
        )


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Planner option overrides from --set and the dedicated flags."""
    overrides = dict(_parse_override(t) for t in args.overrides)
    if getattr(args, "tf", None) is not None:
        overrides["t_f"] = args.tf
    for name in ("vertices", "seed"):
        value = getattr(args, name)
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


def _cmd_map(args: argparse.Namespace) -> int:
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
    overrides = _overrides(args)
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
    return 0


def _target(args: argparse.Namespace) -> np.ndarray | None:
    return None if args.target is None else np.array(args.target, dtype=float)


def _cmd_show(args: argparse.Namespace) -> int:
    from ovf_pin.trajectory import Trajectory
    from ovf_pin.viz.meshcat_view import export_html, show

    if args.traj is not None and args.method is not None:
        raise OvfPinError("give either --traj FILE or --method, not both")
    _check_tf(args.tf)
    _check_out(args.html, (".html", ".htm"), "--html")
    scenario = load_scenario(args.scenario)
    t_f = 10.0 if args.tf is None else args.tf
    target = _target(args)
    trajectory = None
    if args.traj is not None:
        trajectory = Trajectory.read(args.traj)
        trajectory.check_robot(scenario.robot)
        if args.tf is not None:
            trajectory = trajectory.time_scaled(t_f)
    elif args.method is not None or target is not None:
        overrides = dict(_parse_override(t) for t in args.overrides)
        planner = make_planner(args.method or "ovf", scenario, **overrides)
        check_option_sizes(planner.options.to_dict())
        result = planner.plan(target)
        print(f"{result.method.upper()}: {result.status.value} ({result.message})")
        target = result.target
        if result.trajectory is not None:
            trajectory = result.trajectory.time_scaled(t_f)
    if target is None:
        target = scenario.default_target
    style = "segments" if args.segments else "auto"
    if args.html is not None:
        path = export_html(scenario, args.html, trajectory, target, robot_style=style)
        print(f"wrote {path} (self-contained; open it in any browser)")
        return 0
    _, url = show(scenario, trajectory, target, robot_style=style)
    print(f"meshcat: {url}  (Ctrl-C to quit)")
    try:
        import time

        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 0


def _cmd_figures(args: argparse.Namespace) -> int:
    from ovf_pin._validation import as_vector
    from ovf_pin.viz.figures import make_figures

    check_option_sizes({"vertices": args.vertices})
    if args.vertices is not None and args.vertices < 2:
        raise OvfPinError(
            f"--vertices must be at least 2 (the root and one more), got {args.vertices}"
        )
    scenario = load_scenario(args.scenario)
    target = _target(args)
    if target is not None:
        target = as_vector(target, scenario.robot.dim, "--target P_T [m]", error=OvfPinError)
    files = make_figures(scenario, args.out, target, args.format, args.vertices)
    for f in files:
        print(f)
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    _check_out(args.out, (".csv", ".npz"))
    _check_tf(args.tf)
    scenario = load_scenario(args.scenario)
    if args.method is None:  # a mounted arm's scene: whichever method finds a plan
        args.method = "auto" if scenario.robot.satellite is not None else "ovf"
    overrides = _overrides(args)
    planner = make_planner(args.method, scenario, **overrides)
    check_option_sizes(planner.options.to_dict())
    cli_extra.check_plan_arguments(args)
    result = planner.plan(_target(args))
    written = timing = shortcut_info = verification = None
    if args.out or args.json or args.verify or args.time_optimal:  # rest to rest, limits
        timing, shortcut_info = cli_extra.plan_timing(args, planner, result)
    if args.out is not None and timing is not None and timing.trajectory is not None:
        # The file says the plan's status (RRT's shortcut path does not carry it).
        written = timing.trajectory.with_status(result.status.value, result.message).write(args.out)
    if args.verify:
        verification = cli_extra.plan_verification(args, scenario, planner, result, timing)
    figures = None
    if written is not None:
        figures = cli_extra.written_figures(scenario, timing.trajectory, result.target)
    if args.json:
        out = result.summary()
        if figures is not None:  # the file's figures; the planner's path's under their key
            out["planner_path"] = {k: out[k] for k in cli_extra.TRAJECTORY_FIGURES}
            out.update(figures)
        out["scenario"] = scenario.name
        out["trajectory_file"] = None if written is None else str(written)
        out["timing"] = None if timing is None else cli_extra.timing_dict(timing, shortcut_info)
        if args.verify:
            out["verify"] = verification
        print(json.dumps(_json_ready(out), indent=2, allow_nan=False))
    else:
        print(_human_summary(result, scenario.name, figures))
        for line in cli_extra.timing_lines(timing):
            print(line)
        for line in (
            cli_extra.verify_lines(verification, result.status.value) if args.verify else []
        ):
            print(line)
        if written is not None:
            print(f"  trajectory   {written}")
        elif args.out is not None:
            print("  trajectory   none (nothing was integrated or the timing failed)")
    timed = args.out is None or (timing is not None and timing.ok)
    return 0 if result.success and timed else 1


_COMMANDS = {
    "plan": _cmd_plan,
    "map": _cmd_map,
    "show": _cmd_show,
    "figures": _cmd_figures,
    "verify": lambda args: cli_extra.cmd_verify(args),
}


def _tolerant_output() -> None:
    """Let stdout and stderr write what their encoding lacks (δ, Π_Γ) as escapes.

    Under ``PYTHONIOENCODING=ascii`` or a Latin-1 terminal, printing a finished map's summary
    would otherwise raise UnicodeEncodeError after the work is done.
    """
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is None or getattr(stream, "errors", "strict") != "strict":
            continue
        try:
            reconfigure(errors="backslashreplace")
        except (ValueError, OSError):  # a closed or detached stream: leave it as it is
            pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ovf-pin`` console script.

    Returns:
        The exit status: 0, 1 or 2 (see the module docstring). Argument errors exit 2 through
        ``argparse`` (``SystemExit``).
    """
    _tolerant_output()
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("OVF_PIN_DEBUG", "") not in ("", "0")
    try:
        _native.mode()  # a bad OVF_PIN_NATIVE is refused before any work
        return _COMMANDS[args.command](args)
    except OvfPinError as exc:
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an output file that cannot be written
        print(f"ovf-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\novf-pin: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug in ovf_pin itself: say so, keep the exit status 1
        cache = _jit_cache.cache_error_message(exc)
        if cache is not None:  # a damaged numba cache, not a bug: the message says what to do
            print(f"ovf-pin: error: {cache}", file=sys.stderr)
            return 2
        if debug:
            traceback.print_exc()
        text = str(exc).splitlines()[0][:300] if str(exc) else ""
        print(
            f"ovf-pin: internal error: {type(exc).__name__}: {text}\n"
            "  This is a bug in ovf-pin; please report it with the command line"
            + (
                " and the traceback above."
                if debug
                else " (add --debug, or set OVF_PIN_DEBUG=1, for the traceback)."
            ),
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
