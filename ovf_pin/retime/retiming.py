"""Rest-to-rest retiming of a planned trajectory within the joint limits: :func:`retime`."""

from __future__ import annotations

import logging
import math

import numpy as np

from ovf_pin.errors import TrajectoryError
from ovf_pin.model import FreeFloatingRobot
from ovf_pin.model.propagation import propagate_along
from ovf_pin.retime.dynamics import ReducedDynamics
from ovf_pin.retime.limits import JointLimits, RetimeOptions
from ovf_pin.retime.paths import PathKind, _paths_and_grids, joint_path_kind
from ovf_pin.retime.result import RetimeResult, RetimeStatus, _failure
from ovf_pin.retime.time_law import TimeLaw, _Piece
from ovf_pin.retime.toppra_adapter import (
    _BIG,
    _interval_peaks,
    _refined_piece,
    _TorqueCoefficients,
)
from ovf_pin.trajectory import Trajectory

__all__ = ["retime"]

#: Path speed used to shape the law when nothing is limited and only t_f is given [rad/s].
_UNIT_RATE = 1.0

#: Largest velocity bound given to TOPP-RA [rad/s], also the bound of a joint without a
#: velocity limit (when efforts are limited): its seidel solver fails from about 1e6 rad/s on
#: (a URDF velocity of 1e6 or 0 gave limits_infeasible), and no joint moves at 1e5 rad/s.
_MAX_RATE_BOUND = 1.0e5


def retime(
    robot: FreeFloatingRobot,
    trajectory: Trajectory,
    t_f: float | None = None,
    *,
    limits: JointLimits | None = None,
    path_kind: PathKind | None = None,
    options: RetimeOptions | None = None,
) -> RetimeResult:
    """Time a planned path rest to rest within the joint velocity and effort limits.

    Args:
        robot: The robot the trajectory belongs to.
        trajectory: A planned trajectory (any planner); only its joint path is used (and its
            first configuration, the base start pose).
        t_f: Time of motion [s]; ``None`` for the time-optimal law.
        limits: Limits to respect; the URDF's (:meth:`JointLimits.from_robot`) by default.
        path_kind: ``"hermite"`` or ``"polyline"``; by default :func:`joint_path_kind`.
        options: Grid, margin and propagation settings.

    Returns:
        A :class:`RetimeResult`; an impossible request is a status, not an exception.

    Raises:
        TrajectoryError: A trajectory of another robot, a non-positive or non-finite t_f, or an
            unknown path kind.
    """
    trajectory.check_robot(robot)
    o = options or RetimeOptions()
    limits = limits or JointLimits.from_robot(robot)
    if t_f is not None:
        t_f = float(t_f)
        if not np.isfinite(t_f) or t_f <= 0.0:
            raise TrajectoryError(f"t_f must be a positive time [s], got {t_f}")
    kind = path_kind or joint_path_kind(trajectory)
    if kind not in ("hermite", "polyline"):
        raise TrajectoryError(f"unknown path kind {kind!r}; use 'hermite' or 'polyline'")
    mode = "time_optimal" if t_f is None else "t_f"
    dyn = ReducedDynamics(robot)
    n = robot.n_joints
    shaped_only = not limits.any_finite
    if shaped_only and t_f is None:
        return _failure(
            RetimeStatus.NO_LIMITS, mode, kind, limits,
            "no joint has a velocity or effort limit: the time-optimal motion is instantaneous;"
            " give a time of motion t_f", math.nan,
        )  # fmt: skip
    keep = 1.0 - o.margin
    if shaped_only:
        vlim, tlim = np.full(n, _UNIT_RATE), np.full(n, _BIG)
    else:
        vlim = np.minimum(
            np.where(np.isfinite(limits.velocity), keep * limits.velocity, _MAX_RATE_BOUND),
            _MAX_RATE_BOUND,
        )
        tlim = np.where(np.isfinite(limits.effort), keep * limits.effort, _BIG)

    finite_v = vlim[vlim < _BIG]
    speed_scale = float(finite_v.min()) if finite_v.size else _UNIT_RATE
    paths_grids = _paths_and_grids(trajectory, kind, o, speed_scale)
    if not paths_grids:  # no motion: one state at rest
        q0 = trajectory.q[0]
        out = Trajectory.from_states(
            robot, [0.0], q0[None], np.zeros((1, robot.nv)), robot.ee_position(q0)[None]
        ).with_status(trajectory.status, trajectory.message)
        zero = np.zeros(n)
        return RetimeResult(
            RetimeStatus.OK, mode, kind, out, 0.0, 0.0, limits, zero, zero,
            np.zeros((1, n)), np.zeros((1, n)), 1, "the path does not move: at rest",
            TimeLaw(()),
        )  # fmt: skip
    logging.getLogger("toppra").setLevel(logging.ERROR)
    pieces: list[_Piece] = []
    coefficient_sets: list[_TorqueCoefficients] = []
    t0 = 0.0
    for path, grid in paths_grids:
        coefficients = _TorqueCoefficients(path, dyn)
        piece, why = _refined_piece(path, grid, vlim, tlim, coefficients, limits, o.refinements)
        if piece is None:
            return _failure(
                RetimeStatus.LIMITS_INFEASIBLE, mode, kind, limits,
                f"piece {len(pieces)} of {len(paths_grids)}: {why}", math.nan,
            )  # fmt: skip
        piece = piece.scaled(1.0, t0)
        pieces.append(piece)
        coefficient_sets.append(coefficients)
        t0 = float(piece.t[-1])
    t_opt = t0
    message = "time-optimal within the limits"
    if t_f is not None:
        if t_f < t_opt * (1.0 - 1e-12) and not shaped_only:
            return _failure(
                RetimeStatus.TF_TOO_SHORT, mode, kind, limits,
                f"t_f = {t_f:g} s is shorter than the time-optimal {t_opt:.6g} s within the "
                "limits; give a longer t_f or ask for the time-optimal law", t_opt,
            )  # fmt: skip
        k = t_f / t_opt
        scaled, t0 = [], 0.0
        for piece in pieces:
            scaled.append(piece.scaled(k, t0))
            t0 = float(scaled[-1].t[-1])
        pieces = scaled
        message = (
            f"uniformly scaled to t_f = {t_f:g} s (unit-rate shape: no limits)"
            if shaped_only
            else f"time-optimal {t_opt:.6g} s scaled by {k:.6g} to t_f = {t_f:g} s"
        )
        if shaped_only:
            t_opt = math.nan
    law = TimeLaw(tuple(pieces))
    out, acc, tau, peak_rate, peak_tau = _sample(
        robot, dyn, trajectory.q[0], law, coefficient_sets, o
    )
    out = out.with_status(trajectory.status, trajectory.message)  # the plan's, kept
    return RetimeResult(
        RetimeStatus.OK, mode, kind, out, law.duration, t_opt, limits, peak_rate, peak_tau,
        tau, acc, len(pieces), message, law,
    )  # fmt: skip


def _sample(
    robot: FreeFloatingRobot,
    dyn: ReducedDynamics,
    q_start: np.ndarray,
    law: TimeLaw,
    coefficient_sets: list[_TorqueCoefficients],
    o: RetimeOptions,
) -> tuple[Trajectory, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Output trajectory at the grid points, its θ̈ and τ, and the peak |θ̇| and |τ|."""
    n = robot.n_joints
    qs, ts, rates_all, accs, taus = [], [], [], [], []
    peak_rate = np.zeros(n)
    peak_tau = np.zeros(n)
    q = np.array(q_start, dtype=float)
    for j, (piece, coefficients) in enumerate(zip(law.pieces, coefficient_sets, strict=True)):
        p, sd, u = piece.path, piece.sd, piece.sdd
        d1, d2 = p(piece.s, 1), p(piece.s, 2)
        rates = d1 * sd[:, None]
        rates[0] = rates[-1] = 0.0  # exactly at rest at both ends of every piece
        u_right = np.append(u, u[-1])[:, None]
        u_left = np.insert(u, 0, u[0])[:, None]
        x = (sd * sd)[:, None]
        acc_r = d2 * x + d1 * u_right
        a, b = coefficients.at(piece.s)
        tau_r = a * u_right + b * x
        tau_l = a * u_left + b * x
        mid_rates, mid_tau = _interval_peaks(piece, coefficients)
        peak_rate = np.max([peak_rate, *np.abs(rates), *mid_rates], axis=0)
        peak_tau = np.max([peak_tau, *np.abs(tau_r), *np.abs(tau_l), *mid_tau], axis=0)
        q_piece = propagate_along(robot, q, p, piece.s, o.max_substep, dyn.reaction)
        q = q_piece[-1]
        first = 0 if j == 0 else 1  # a piece starts where the previous one ended, at rest
        qs.append(q_piece[first:])
        ts.append(piece.t[first:])
        rates_all.append(rates[first:])
        accs.append(acc_r[first:])
        taus.append(tau_r[first:])
    qs_a, rates_a = np.concatenate(qs), np.concatenate(rates_all)
    vs = np.empty((len(qs_a), robot.nv))
    ees = np.empty((len(qs_a), robot.dim))
    for k, (qk, rk) in enumerate(zip(qs_a, rates_a, strict=True)):
        kin = robot.kinematics(qk)
        vs[k, : robot.nb] = kin.reaction @ rk
        vs[k, robot.nb :] = rk
        ees[k] = kin.points[-1]
    traj = Trajectory.from_states(robot, np.concatenate(ts), qs_a, vs, ees)
    return traj, np.concatenate(accs), np.concatenate(taus), peak_rate, peak_tau
