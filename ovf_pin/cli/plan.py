"""``ovf-pin plan``: plan one trajectory to a target, print its summary, write it retimed.

``ovf-pin plan [SCENARIO] [--method ovf] [--target X Y] [--json] [--out FILE] [--tf SECONDS]
[--time-optimal] [--verify ...]``: SCENARIO is a TOML file or a bundled name (default
``case1``). The written trajectory (``--out``) is the rest-to-rest retiming of the plan within
the URDF's limits (:mod:`ovf_pin.cli.retiming`); its figures are the file's.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovf_pin._limits import check_option_sizes
from ovf_pin.cli.arguments import (
    add_mc_arguments,
    add_planner_args,
    check_mc_arguments,
    check_out,
    check_plot,
    check_tf,
    load_scenario,
    planner_overrides,
    target,
)
from ovf_pin.cli.retiming import (
    plan_timing,
    plan_verification,
    timing_dict,
    timing_lines,
    verify_lines,
)
from ovf_pin.planners.registry import make_planner

if TYPE_CHECKING:
    from ovf_pin.planners.base import PlanResult
    from ovf_pin.scenario import Scenario

__all__ = ["TRAJECTORY_FIGURES", "add_parser", "plan_summary", "run", "written_figures"]

#: The figures of a plan that describe its trajectory (``--json`` keys).
TRAJECTORY_FIGURES = (
    "final_ee",
    "final_error_m",
    "final_joints",
    "final_base",
    "min_clearance_m",
    "attitude_final_deg",
    "attitude_max_deg",
    "orientation_error_deg",  # a pose target only
    "attitude_error_deg",  # a final satellite attitude only (attitude "target", shooting)
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``plan`` subcommand."""
    plan = sub.add_parser(
        "plan",
        help="plan one trajectory to a target",
        description="Plan a trajectory from the scenario's initial state to a target.",
    )
    add_planner_args(plan)
    plan.set_defaults(method=None)  # resolved per scenario: auto on a [satellite], else ovf
    plan.add_argument(
        "--budget",
        type=float,
        metavar="SECONDS",
        help="auto: wall time for all its methods together (default 30 s; 0: no limit)",
    )
    plan.add_argument(
        "--target-rpy-deg",
        nargs="+",
        type=float,
        metavar="DEG",
        help="a pose target: the end-effector frame's orientation at the target, world frame "
        "[deg]: roll pitch yaw (3D) or one angle (planar); default: the scenario's [target]",
    )
    plan.add_argument("--json", action="store_true", help="print one JSON object")
    plan.add_argument(
        "--out",
        type=Path,
        help="write the trajectory retimed to t_f (.csv or .npz by suffix)",
    )
    plan.add_argument("--tf", type=float, help="time of motion t_f [s] of the written trajectory")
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
    add_mc_arguments(plan, "--verify-seed")
    return plan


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


def plan_summary(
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
    if s.get("orientation_error_deg") is not None:
        lines.append(f"  orientation  {s['orientation_error_deg']:.3f} deg from the target's")
    if s.get("attitude_error_deg") is not None:
        lines.append(
            f"  attitude err {s['attitude_error_deg']:.4f} deg from the requested final "
            "satellite attitude"
        )
    lines += [
        f"  steps        {s['steps']}",
        "  clearance    "
        + ("inf (no obstacles)" if clearance is None else f"{clearance:.4f} m")
        + " (min to enlarged obstacles)",
        f"  planning     {s['planning_time_s']:.3f} s",
    ]
    if s.get("compile_time_s", 0.0) >= 0.5:
        lines.append(
            f"  compiling    {s['compile_time_s']:.1f} s before planning (numba kernels, once; "
            "`ovf-pin compile` does it ahead)"
        )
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


def written_figures(
    scenario: Scenario,
    trajectory: Any,
    target: Any,
    rotation: np.ndarray | None = None,
    attitude: np.ndarray | None = None,
) -> dict[str, Any]:
    """The figures of a written trajectory, recomputed from its rows.

    Args:
        scenario: The scenario planned (its checker measures the clearance).
        trajectory: The :class:`~ovf_pin.trajectory.Trajectory` written (``--out``).
        target: P_T (dim,) [m], world frame.
        rotation: R_T (3, 3) of a pose target, world frame: the figures then include
            ``orientation_error_deg`` of the last row [deg].
        attitude: The requested final satellite attitude (3, 3), world frame (attitude
            ``"target"``, the shooting planner): the figures then include
            ``attitude_error_deg`` of the last row [deg].

    Returns:
        ``final_ee``, ``final_error_m`` (|P_ee(last row) - P_T| [m]), ``final_joints``,
        ``final_base``, ``min_clearance_m`` (the smallest distance to the enlarged obstacles
        over the rows [m], ``None`` without obstacles), ``attitude_final_deg`` and
        ``attitude_max_deg`` (the satellite's rotation from its first row [deg]),
        ``trajectory_rows`` and ``trajectory_duration_s`` [s].
    """
    robot = scenario.robot
    ee = robot.ee_position(trajectory.q[-1])
    checker = scenario.checker
    clearance = min((checker.min_clearance(q) for q in trajectory.q), default=math.inf)
    pose: dict[str, float] = {}
    if rotation is not None or attitude is not None:
        from ovf_pin.orientation import orientation_error

        last = trajectory.q[-1]
        if rotation is not None:
            error = orientation_error(robot.ee_rotation(last), rotation, np.empty(3))
            pose["orientation_error_deg"] = math.degrees(error)
        if attitude is not None:
            error = orientation_error(robot.base_rotation(last), attitude, np.empty(3))
            pose["attitude_error_deg"] = math.degrees(error)
    return {
        "final_ee": [float(x) for x in ee],
        "final_error_m": float(np.linalg.norm(ee - np.asarray(target, dtype=float))),
        "final_joints": [float(x) for x in trajectory.joints[-1]],
        "final_base": [float(x) for x in trajectory.base_pose[-1]],
        "min_clearance_m": float(clearance) if math.isfinite(clearance) else None,
        **trajectory.attitude_figures(),
        "trajectory_rows": len(trajectory),
        "trajectory_duration_s": float(trajectory.duration),
        **pose,
    }


def _check_verify_arguments(args: argparse.Namespace) -> None:
    """Fail before planning on a bad ``--plot`` or Monte-Carlo option of ``plan --verify``."""
    if getattr(args, "verify", False):
        check_plot(args.plot)
        check_mc_arguments(args)


def run(args: argparse.Namespace) -> int:
    """``ovf-pin plan``: exit 0 if the plan succeeds (and its ``--out`` file was retimed)."""
    check_out(args.out, (".csv", ".npz"))
    check_tf(args.tf)
    scenario = load_scenario(args.scenario)
    if args.target_rpy_deg is not None:
        scenario = scenario.with_target(orientation=[math.radians(a) for a in args.target_rpy_deg])
    if args.method is None:  # a mounted arm's scene: whichever method finds a plan
        args.method = "auto" if scenario.robot.satellite is not None else "ovf"
    overrides = planner_overrides(args)
    planner = make_planner(args.method, scenario, **overrides)
    check_option_sizes(planner.options.to_dict())
    _check_verify_arguments(args)
    result = planner.plan(target(args))
    written = timing = shortcut_info = verification = None
    if args.out or args.json or args.verify or args.time_optimal:  # rest to rest, limits
        timing, shortcut_info = plan_timing(args, planner, result)
    if args.out is not None and timing is not None and timing.trajectory is not None:
        # The file says the plan's status (RRT's shortcut path does not carry it).
        written = timing.trajectory.with_status(result.status.value, result.message).write(args.out)
    if args.verify:
        verification = plan_verification(args, scenario, planner, result, timing)
    figures = None
    if written is not None:
        producer = getattr(planner, "producer", None) or planner  # auto: who planned
        rotation = getattr(producer, "target_rotation", None)
        attitude = None  # R_T of a final satellite attitude, where the result reports its error
        if result.extras.get("attitude_error_deg") is not None:
            attitude = getattr(producer, "attitude_reference", None)
        figures = written_figures(scenario, timing.trajectory, result.target, rotation, attitude)
    if args.json:
        out = result.summary()
        if figures is not None:  # the file's figures; the planner's path's under their key
            out["planner_path"] = {k: out[k] for k in TRAJECTORY_FIGURES if k in out}
            out.update(figures)
        out["scenario"] = scenario.name
        out["trajectory_file"] = None if written is None else str(written)
        out["timing"] = None if timing is None else timing_dict(timing, shortcut_info)
        if args.verify:
            out["verify"] = verification
        print(json.dumps(_json_ready(out), indent=2, allow_nan=False))
    else:
        print(plan_summary(result, scenario.name, figures))
        for line in timing_lines(timing):
            print(line)
        for line in verify_lines(verification, result.status.value) if args.verify else []:
            print(line)
        if written is not None:
            print(f"  trajectory   {written}")
        elif args.out is not None:
            print("  trajectory   none (nothing was integrated or the timing failed)")
    timed = args.out is None or (timing is not None and timing.ok)
    return 0 if result.success and timed else 1
