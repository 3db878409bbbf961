"""Limit-aware rest-to-rest retiming of planned paths.

At zero momentum the satellite's motion depends on the joint path, not on its timing: the base
velocity is v_b = G(θ) θ̇ with G = -M_bb^-1 M_bm (Rybus 2022, eq. 15), linear in θ̇. Any time
law along a joint path θ(s) therefore keeps the base path. This module takes a planned
:class:`~ovf_pin.trajectory.Trajectory` of any planner, builds its geometric joint path θ(s)
and times it with TOPP-RA (``toppra``, Pham and Pham 2018) so that the motion starts and ends
at rest within the URDF's joint velocity limits (``model.velocityLimit``) and effort limits
(``model.effortLimit``).

Torques are those of the *reduced* free-floating dynamics seen by the joints (zero base wrench,
zero momentum, zero gravity). The base rows of M(q) v̇ + c(q, v) = [0; τ] give the base
acceleration a_b = -M_bb^-1 (M_bm θ̈ + c_b); the joint rows then give

    τ = H*(θ) θ̈ + c*(θ, θ̇),   H* = M_mm - M_mb M_bb^-1 M_bm,   c* = c_m - M_mb M_bb^-1 c_b,

with c = ``pin.nonLinearEffects`` at v = [G θ̇; θ̇] (quadratic in θ̇) and M = ``pin.crba``. In
the base-frame velocity convention neither depends on the base pose, so τ depends on the joints
alone (:class:`ReducedDynamics`).

Geometric paths:
    * ``"hermite"`` (OVF, APF: states of an integrated ODE): the piecewise-cubic Hermite curve
      through the planned joint positions with the planned joint rates as tangents, the path
      parameter s being the planner's own time [s]. It is C1, passes through every planned
      state, and has the planned direction of motion at each of them.
    * ``"polyline"`` (RRT: straight certified edges): the straight segments between vertices.
      A polyline has corners, which no finite torque can turn at speed, so the motion stops at
      every corner (each segment is timed rest to rest); shortcut RRT paths first
      (:mod:`ovf_pin.planners.shortcut`) to have few corners.

The output trajectory samples the time law at the TOPP-RA grid points; its base poses are
re-propagated along the output joint path at zero momentum by RKMK4 sub-steps (the same scheme
as :meth:`~ovf_pin.model.FreeFloatingRobot.propagate`, on curved pieces too), not interpolated.

Modes: time-optimal (``t_f=None``), or a given time of motion t_f: the slowest uniform scaling
of the time-optimal law that ends at t_f (time by k = t_f / T*, rates by 1/k, torques by 1/k^2
since c* is quadratic in θ̇ and there is no gravity). A t_f shorter than the optimum is the
status ``tf_too_short``. A joint whose limit is zero, negative or missing is "unlimited" for
that quantity; it is reported in :attr:`RetimeResult.unlimited`. TOPP-RA sees velocity bounds
of at most 1e5 rad/s (an unlimited joint's too, when efforts are limited): its solver fails on
larger ones.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Literal

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint
from scipy.interpolate import CubicHermiteSpline
from scipy.linalg.lapack import dgesv as _dgesv
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

from ovf_pin.errors import TrajectoryError
from ovf_pin.model import FreeFloatingRobot
from ovf_pin.trajectory import Trajectory

__all__ = [
    "JointLimits",
    "ReducedDynamics",
    "RetimeOptions",
    "RetimeResult",
    "RetimeStatus",
    "TimeLaw",
    "joint_path_kind",
    "propagate_along",
    "retime",
]

_ARG1 = pin.ArgumentPosition.ARG1
#: Stand-in for "no limit" inside TOP-RA (it needs finite bounds) [rad/s] or [N m].
_BIG = 1.0e9
#: Path speed used to shape the law when nothing is limited and only t_f is given [rad/s].
_UNIT_RATE = 1.0

#: Largest velocity bound given to TOPP-RA [rad/s], also the bound of a joint without a
#: velocity limit (when efforts are limited): its seidel solver fails from about 1e6 rad/s on
#: (a URDF velocity of 1e6 or 0 gave limits_infeasible), and no joint moves at 1e5 rad/s.
_MAX_RATE_BOUND = 1.0e5
PathKind = Literal["hermite", "polyline"]


class RetimeStatus(str, Enum):
    """How a retiming ended."""

    OK = "ok"  #: rest to rest within the limits
    TF_TOO_SHORT = "tf_too_short"  #: the requested t_f is shorter than the time-optimal law
    LIMITS_INFEASIBLE = "limits_infeasible"  #: TOPP-RA found no law within the limits
    NO_LIMITS = "no_limits"  #: nothing bounds the speed: no time-optimal law exists; give t_f

    def __str__(self) -> str:
        return self.value


# ---------------------------------------------------------------------------------- dynamics
class ReducedDynamics:
    """The free-floating dynamics seen by the joints at zero momentum and zero base wrench.

    With M = [[M_bb, M_bm], [M_mb, M_mm]] (``pin.crba``, base-frame base velocity) and
    c(q, v) = ``pin.nonLinearEffects`` (gravity is zero):

        G = -M_bb^-1 M_bm                       (eq. 15, v_b = G θ̇)
        H* = M_mm - M_mb M_bb^-1 M_bm            (n, n) [kg m^2]
        τ = H* θ̈ + c_m - M_mb M_bb^-1 c_b       at v = [G θ̇; θ̇]  [N m]

    It owns a ``pin.Data`` of its own, so it does not disturb the robot's.

    Args:
        robot: The robot (its ``model`` is read, never written).
    """

    def __init__(self, robot: FreeFloatingRobot):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.nb = robot.nb
        self.nbq = robot.nbq
        self.n = robot.n_joints
        self._q = pin.neutral(self.model)

    def _config(self, theta: np.ndarray) -> np.ndarray:
        q = self._q
        q[self.nbq :] = theta
        return q

    def _mass_and_solve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M (nv, nv) at θ (Pinocchio's Python crba fills the whole matrix), M_bb^-1 M_bm."""
        M = pin.crba(self.model, self.data, self._config(theta))
        nb = self.nb
        return M, _solve(M[:nb, :nb], M[:nb, nb:])

    def reaction(self, theta: np.ndarray) -> np.ndarray:
        """G (nb, n) with v_b = G θ̇ (base-frame base velocity), eq. (15)."""
        return -self._mass_and_solve(np.asarray(theta, dtype=float))[1]

    def mass(self, theta: np.ndarray) -> np.ndarray:
        """H*(θ) (n, n) [kg m^2 or kg]: the joint-space inertia at zero base wrench."""
        M, bb_bm = self._mass_and_solve(np.asarray(theta, dtype=float))
        nb = self.nb
        return M[nb:, nb:] - M[nb:, :nb] @ bb_bm

    def inverse(self, theta: np.ndarray, rates: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Joint torques τ (n,) [N m] for joint accelerations ``acc`` at zero momentum.

        Args:
            theta: Joint positions (n,) [rad].
            rates: Joint rates θ̇ (n,) [rad/s]; the base moves at v_b = G θ̇.
            acc: Joint accelerations θ̈ (n,) [rad/s^2].
        """
        theta = np.asarray(theta, dtype=float)
        rates = np.asarray(rates, dtype=float)
        acc = np.asarray(acc, dtype=float)
        M, bb_bm = self._mass_and_solve(theta)
        nb = self.nb
        v = np.concatenate([-bb_bm @ rates, rates])
        c = pin.nonLinearEffects(self.model, self.data, self._config(theta), v)
        a_b = -bb_bm @ acc - _solve(M[:nb, :nb], c[:nb])
        return M[nb:, :nb] @ a_b + M[nb:, nb:] @ acc + c[nb:]

    def path_coefficients(
        self, theta: np.ndarray, d1: np.ndarray, d2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """a = H* θ', b = H* θ'' + c*(θ, θ') (n,): τ = a s̈ + b ṡ² along a path θ(s)."""
        M, bb_bm = self._mass_and_solve(theta)
        nb = self.nb
        h = M[nb:, nb:] - M[nb:, :nb] @ bb_bm
        v = np.concatenate([-bb_bm @ d1, d1])
        c = pin.nonLinearEffects(self.model, self.data, self._config(theta), v)
        c_star = c[nb:] - M[nb:, :nb] @ _solve(M[:nb, :nb], c[:nb])
        return h @ d1, h @ d2 + c_star


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b for a small dense matrix (LAPACK dgesv, little overhead)."""
    _, _, x, info = _dgesv(a, b)
    if info != 0:
        raise TrajectoryError(f"singular base inertia in the reduced dynamics (LAPACK {info})")
    return x


# ---------------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class JointLimits:
    """Joint velocity and effort limits; ``inf`` where a joint is unlimited.

    Attributes:
        velocity: |θ̇| bounds (n,) [rad/s] (m/s for a prismatic joint).
        effort: |τ| bounds (n,) [N m] (N for a prismatic joint).
        joint_names: Names of the n joints.
    """

    velocity: np.ndarray
    effort: np.ndarray
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("velocity", "effort"):
            x = np.array(getattr(self, name), dtype=float).reshape(-1)
            if x.shape != (n,):
                raise TrajectoryError(f"{name} limits have shape {x.shape}; need ({n},)")
            x = np.where(np.isfinite(x) & (x > 0.0), x, np.inf)  # zero/missing: unlimited
            x.setflags(write=False)
            object.__setattr__(self, name, x)

    @classmethod
    def from_robot(cls, robot: FreeFloatingRobot) -> JointLimits:
        """The URDF's limits: ``model.velocityLimit`` and ``model.effortLimit`` of the joints."""
        nb = robot.nb
        return cls(
            robot.model.velocityLimit[nb:].copy(),
            robot.model.effortLimit[nb:].copy(),
            robot.joint_names,
        )

    def unlimited(self) -> dict[str, list[str]]:
        """Names of the joints without a velocity or an effort limit."""
        names = self.joint_names
        return {
            "velocity": [names[k] for k in np.flatnonzero(~np.isfinite(self.velocity))],
            "effort": [names[k] for k in np.flatnonzero(~np.isfinite(self.effort))],
        }

    @property
    def any_finite(self) -> bool:
        """Whether at least one limit bounds the motion."""
        return bool(np.isfinite(self.velocity).any() or np.isfinite(self.effort).any())


@dataclass(frozen=True)
class RetimeOptions:
    """Options of :func:`retime`.

    Attributes:
        margin: Fraction of every limit kept in reserve for what happens between grid points
            (TOPP-RA enforces the limits at its grid points only).
        subdivisions: Grid points per planned step of a Hermite path (1: the planned states).
        stall_fraction: A planned state whose |θ̇| is at most this fraction of the largest
            one is a stop of the Hermite path (the motion comes to rest there): near-stops
            make the path parameter's speed span many decades, which TOPP-RA cannot solve.
        refinements: How often intervals whose midpoint exceeds a limit are halved.
        max_grid_step: Largest joint-space length of a grid interval on a polyline [rad].
        min_segment_points: Fewest grid intervals per rest-to-rest piece.
        max_substep: Largest joint-space length of one RKMK4 sub-step of the base
            re-propagation [rad].
        corner_tolerance: Consecutive polyline segments whose directions differ by less than
            this angle [rad] are merged (no stop between them).
    """

    margin: float = 0.02
    subdivisions: int = 1
    stall_fraction: float = 1e-3
    refinements: int = 16
    max_grid_step: float = 0.01
    min_segment_points: int = 20
    max_substep: float = 0.01
    corner_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        if not 0.0 <= self.margin < 1.0:
            raise TrajectoryError(f"retime margin must be in [0, 1), got {self.margin}")
        if self.subdivisions < 1 or self.min_segment_points < 1:
            raise TrajectoryError("retime subdivisions and min_segment_points must be >= 1")
        if not (self.max_grid_step > 0.0 and self.max_substep > 0.0):
            raise TrajectoryError("retime max_grid_step and max_substep must be positive [rad]")


# ---------------------------------------------------------------------------------- paths
class _Path(toppra.interpolator.AbstractGeometricPath):
    """A joint path θ(s) (toppra's geometric-path interface), s in [0, s_end]."""

    def __init__(self, dof: int, s_end: float):
        self._dof = dof
        self._s_end = float(s_end)

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self._s_end])


class _LinePath(_Path):
    """θ(s) = θ_a + s (θ_b - θ_a), s in [0, 1]."""

    def __init__(self, theta_a: np.ndarray, theta_b: np.ndarray):
        super().__init__(len(theta_a), 1.0)
        self.a = np.array(theta_a, dtype=float)
        self.delta = np.array(theta_b, dtype=float) - self.a

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:
        s_arr = np.asarray(s, dtype=float)
        if order == 0:
            out = self.a + np.multiply.outer(s_arr, self.delta)
        elif order == 1:
            out = np.broadcast_to(self.delta, (*s_arr.shape, self._dof)).copy()
        else:
            out = np.zeros((*s_arr.shape, self._dof))
        return out


class _HermitePath(_Path):
    """Piecewise-cubic Hermite θ(s) through (s_k, θ_k) with tangents θ'_k."""

    def __init__(self, s: np.ndarray, theta: np.ndarray, tangent: np.ndarray):
        super().__init__(theta.shape[1], s[-1] - s[0])
        self.knots = s - s[0]
        self._spline = CubicHermiteSpline(self.knots, theta, tangent, axis=0)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:
        f = (self._spline, self._d1, self._d2)[order]
        return np.asarray(f(np.clip(np.asarray(s, dtype=float), 0.0, self._s_end)))


def joint_path_kind(trajectory: Trajectory) -> PathKind:
    """``"polyline"`` if the rates are the chords' slopes (RRT's convention), else ``"hermite"``.

    An RRT path trajectory stores, at each vertex, the constant rate of its outgoing straight
    edge and zero at the end; an integrated plan (OVF, APF) stores the rates of its ODE.
    """
    th, t, rates = trajectory.joints, trajectory.t, trajectory.joint_rates
    if len(t) < 2:
        return "polyline"
    slopes = np.diff(th, axis=0) / np.diff(t)[:, None]
    scale = max(1.0, float(np.abs(slopes).max()))
    chords = np.allclose(rates[:-1], slopes, rtol=0.0, atol=1e-9 * scale)
    return "polyline" if chords and np.allclose(rates[-1], 0.0) else "hermite"


def _polyline_vertices(joints: np.ndarray, tol: float) -> np.ndarray:
    """Vertices of the polyline with repeated points and straight-through vertices removed."""
    keep = [joints[0]]
    for p in joints[1:]:
        if np.linalg.norm(p - keep[-1]) > 1e-12:
            keep.append(p)
    out = [keep[0]]
    for k in range(1, len(keep) - 1):
        d0 = keep[k] - out[-1]
        d1 = keep[k + 1] - keep[k]
        cos = float(d0 @ d1) / (np.linalg.norm(d0) * np.linalg.norm(d1))
        if math.acos(min(1.0, max(-1.0, cos))) > tol:
            out.append(keep[k])
    if len(keep) > 1:
        out.append(keep[-1])
    return np.array(out)


# ---------------------------------------------------------------------------------- time law
@dataclass(frozen=True)
class _Piece:
    """One rest-to-rest piece of the time law: a path and TOPP-RA's grid solution."""

    path: _Path
    s: np.ndarray  # (K+1,) grid points
    sd: np.ndarray  # (K+1,) path velocities
    sdd: np.ndarray  # (K,) path accelerations, constant over each interval
    t: np.ndarray  # (K+1,) absolute times [s]

    def scaled(self, k: float, t0: float) -> _Piece:
        """The law slowed down uniformly by k >= 1, starting at t0."""
        return _Piece(
            self.path, self.s, self.sd / k, self.sdd / k / k, t0 + (self.t - self.t[0]) * k
        )


@dataclass(frozen=True)
class TimeLaw:
    """A time law s(t) along one or more path pieces, each from rest to rest.

    Call :meth:`sample` for the joint reference θ(t), θ̇(t), θ̈(t) at any time.
    """

    pieces: tuple[_Piece, ...]

    @property
    def duration(self) -> float:
        """Time of motion [s]."""
        return float(self.pieces[-1].t[-1]) if self.pieces else 0.0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions (n,) [rad], rates [rad/s] and accelerations [rad/s^2] at time t [s].

        Before 0 and after the end the arm is at rest at the first or last position.
        """
        pieces = self.pieces
        t = float(t)
        for piece in pieces:
            if t <= piece.t[-1]:
                break
        if t <= piece.t[0] or t >= piece.t[-1]:  # at rest at an end of the motion
            s_end = piece.s[0] if t <= piece.t[0] else piece.s[-1]
            zero = np.zeros(piece.path.dof)
            return piece.path(s_end, 0), zero, zero
        i = int(np.clip(np.searchsorted(piece.t, t, side="right") - 1, 0, len(piece.sdd) - 1))
        return _sample_in(piece, i, t)

    def sample_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at many times (K,) at once: θ, θ̇, θ̈ as (K, n) arrays."""
        times = np.asarray(times, dtype=float)
        n = self.pieces[0].path.dof
        th = np.empty((len(times), n))
        rate = np.zeros((len(times), n))
        acc = np.zeros((len(times), n))
        th[:] = self.pieces[0].path(self.pieces[0].s[0], 0)
        for piece in self.pieces:
            inside = (times > piece.t[0]) & (times < piece.t[-1])
            after = times >= piece.t[-1]
            th[after] = piece.path(piece.s[-1], 0)
            if not inside.any():
                continue
            t_in = times[inside]
            i = np.clip(np.searchsorted(piece.t, t_in, side="right") - 1, 0, len(piece.sdd) - 1)
            tau = t_in - piece.t[i]
            u = piece.sdd[i]
            s_in = piece.s[i] + piece.sd[i] * tau + 0.5 * u * tau * tau
            sd = piece.sd[i] + u * tau
            d1 = piece.path(s_in, 1)
            th[inside] = piece.path(s_in, 0)
            rate[inside] = d1 * sd[:, None]
            acc[inside] = piece.path(s_in, 2) * (sd * sd)[:, None] + d1 * u[:, None]
        return th, rate, acc


class _TorqueCoefficients:
    """τ(s) = a(s) s̈ + b(s) ṡ² along one path, cached by path parameter.

    From the reduced dynamics: a = H*(θ) θ', b = H*(θ) θ'' + c*(θ, θ') (c* is quadratic in
    the rates, and there is no gravity, so τ has no ṡ-free term). Grid refinement only adds
    points, so each point's coefficients are computed once.
    """

    def __init__(self, path: _Path, dyn: ReducedDynamics):
        self.path = path
        self.dyn = dyn
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a, b (K, n) at the parameters s (K,)."""
        s = np.asarray(s, dtype=float)
        todo = np.array([x for x in s.tolist() if x not in self._cache])
        if todo.size:
            th, d1, d2 = self.path(todo, 0), self.path(todo, 1), self.path(todo, 2)
            for x, t0, t1, t2 in zip(todo.tolist(), th, d1, d2, strict=True):
                self._cache[x] = self.dyn.path_coefficients(t0, t1, t2)
        pairs = [self._cache[x] for x in s.tolist()]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


class _ReducedTorqueConstraint(toppra.constraint.LinearConstraint):
    """|τ_j| <= τ_max,j with τ from the reduced free-floating dynamics (TOPP-RA constraint)."""

    def __init__(self, coefficients: _TorqueCoefficients, tlim: np.ndarray):
        super().__init__()
        self.coefficients = coefficients
        self.tlim = np.asarray(tlim, dtype=float)
        self.dof = len(self.tlim)
        self.identical = True
        self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)

    def compute_constraint_params(self, path: Any, gridpoints: np.ndarray, *args: Any, **kw: Any):
        """TOPP-RA's canonical form a u + b x + c = w, F w <= g, interpolation scheme."""
        a, b = self.coefficients.at(gridpoints)
        eye = np.eye(self.dof)
        F = np.vstack([eye, -eye])
        g = np.concatenate([self.tlim, self.tlim])
        return canlinear_colloc_to_interpolate(
            a, b, np.zeros_like(a), F, g, None, None, gridpoints, identical=True
        )


def _interval_peaks(
    piece: _Piece, coefficients: _TorqueCoefficients
) -> tuple[np.ndarray, np.ndarray]:
    """|θ̇| and |τ| (K, n) at the midpoint in time of every grid interval of a piece."""
    tm = 0.5 * (piece.t[:-1] + piece.t[1:])
    tau = tm - piece.t[:-1]
    u = piece.sdd
    s = piece.s[:-1] + piece.sd[:-1] * tau + 0.5 * u * tau * tau
    sd = piece.sd[:-1] + u * tau
    rates = piece.path(s, 1) * sd[:, None]
    a, b = coefficients.at(s)
    return np.abs(rates), np.abs(a * u[:, None] + b * (sd * sd)[:, None])


def _toppra_piece(
    path: _Path,
    grid: np.ndarray,
    vlim: np.ndarray,
    tlim: np.ndarray,
    coefficients: _TorqueCoefficients,
) -> _Piece | None:
    """Time-optimal rest-to-rest law on one path; None if TOPP-RA finds none."""
    constraints = [toppra.constraint.JointVelocityConstraint(np.column_stack([-vlim, vlim]))]
    if np.any(tlim < _BIG):
        constraints.append(_ReducedTorqueConstraint(coefficients, tlim))
    algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    x = np.maximum(np.asarray(sd, dtype=float), 0.0) ** 2
    x[0] = x[-1] = 0.0
    ds = np.diff(grid)
    sd = np.sqrt(x)
    u = np.diff(x) / (2.0 * ds)  # x_{i+1} = x_i + 2 Δs u_i (TOPP-RA's model)
    dt = 2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-300)
    return _Piece(path, grid, sd, u, np.concatenate([[0.0], np.cumsum(dt)]))


def _refined_piece(
    path: _Path,
    grid: np.ndarray,
    vlim: np.ndarray,
    tlim: np.ndarray,
    coefficients: _TorqueCoefficients,
    limits: JointLimits,
    refinements: int,
) -> tuple[_Piece | None, str]:
    """TOPP-RA on ``grid``, refined where an interval midpoint exceeds the true limits.

    TOPP-RA enforces the (margin-reduced) limits at the grid points only; intervals whose
    midpoint exceeds the URDF limits are halved, up to ``refinements`` times.
    """
    vmax = np.where(np.isfinite(limits.velocity), limits.velocity, np.inf)
    tmax = np.where(np.isfinite(limits.effort), limits.effort, np.inf)
    for _ in range(refinements + 1):
        piece = _toppra_piece(path, grid, vlim, tlim, coefficients)
        if piece is None:
            return None, "TOPP-RA found no rest-to-rest law within the limits"
        rates, torques = _interval_peaks(piece, coefficients)
        bad = np.flatnonzero(np.any(rates > vmax, axis=1) | np.any(torques > tmax, axis=1))
        if bad.size == 0:
            return piece, ""
        grid = np.sort(np.concatenate([grid, 0.5 * (grid[bad] + grid[bad + 1])]))
    return None, (
        f"{bad.size} grid intervals still exceed the limits between grid points after "
        f"{refinements} refinements; raise the margin"
    )


# ---------------------------------------------------------------------------------- base
def propagate_along(
    robot: FreeFloatingRobot,
    q_start: np.ndarray,
    path: Any,
    s: np.ndarray,
    max_substep: float = 0.01,
    reaction: Any = None,
) -> np.ndarray:
    """Move the joints along θ(s) through the parameters ``s`` at zero momentum.

    The base follows dq_b/ds = ξ(s) = G(θ(s)) θ'(s) (eq. 15, base-frame twist), integrated by
    RKMK4 steps in s (configuration q_b exp(Ω), Ω' = dexp^-1(Ω) ξ), as
    :meth:`FreeFloatingRobot.propagate` does on one straight segment. Each interval of ``s``
    is split so that no sub-step moves the joints more than ``max_substep`` [rad].

    Args:
        robot: The robot.
        q_start: Configuration (nq,) at s[0] (its joints are replaced by θ(s[0])).
        path: Callable ``path(s, order)``, vectorised: θ(s) (order 0), θ'(s) (order 1).
        s: Increasing path parameters (K+1,).
        max_substep: Largest joint-space length of one RKMK4 step [rad].
        reaction: Callable θ -> G (nb, n); ``robot.reaction`` by default.

    Returns:
        Configurations (K+1, nq) at the parameters ``s``.
    """
    model, nb, nbq = robot.model, robot.nb, robot.nbq
    g_of = robot.reaction if reaction is None else reaction
    s = np.asarray(s, dtype=float)
    th = path(s, 0)
    lengths = np.linalg.norm(np.diff(th, axis=0), axis=1)
    subs = np.maximum(1, np.ceil(lengths / max_substep).astype(int))
    # All sub-step boundaries and midpoints at once: one vectorised path evaluation.
    nodes = [s[:1]]
    for k, m in enumerate(subs):
        nodes.append(s[k] + (s[k + 1] - s[k]) * np.arange(1, 2 * m + 1) / (2 * m))
    nodes = np.concatenate(nodes)
    th_n, d1_n = path(nodes, 0), path(nodes, 1)
    xi = np.array([g_of(a) @ b for a, b in zip(th_n, d1_n, strict=True)])  # (2M+1, nb)
    omega = np.zeros(model.nv)
    step = np.zeros(model.nv)

    def dexpinv(q0: np.ndarray, omega_b: np.ndarray, vel: np.ndarray) -> np.ndarray:
        omega[:nb] = omega_b
        return np.linalg.solve(pin.dIntegrate(model, q0, omega, _ARG1)[:nb, :nb], vel)

    out = np.empty((len(s), robot.nq))
    q = np.array(q_start, dtype=float)
    q[nbq:] = th[0]
    out[0] = q
    j = 0  # index of the current sub-step start in nodes
    for k, m in enumerate(subs):
        h = (s[k + 1] - s[k]) / m
        for _ in range(m):
            k1, xm, xb = xi[j], xi[j + 1], xi[j + 2]
            k2 = dexpinv(q, 0.5 * h * k1, xm)
            k3 = dexpinv(q, 0.5 * h * k2, xm)
            k4 = dexpinv(q, h * k3, xb)
            step[:nb] = h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
            q = pin.integrate(model, q, step)
            j += 2
            q[nbq:] = th_n[j]
        q[nbq:] = th[k + 1]  # the grid point itself, no round-off drift
        out[k + 1] = q
    return out


# ---------------------------------------------------------------------------------- result
@dataclass(frozen=True)
class RetimeResult:
    """What :func:`retime` returns.

    Attributes:
        status: :attr:`RetimeStatus.OK` or the named failure.
        mode: ``"time_optimal"`` or ``"t_f"``.
        path_kind: ``"hermite"`` or ``"polyline"``.
        trajectory: The rest-to-rest trajectory (base re-propagated), or ``None`` on failure.
        duration_s: Its time of motion [s] (NaN on failure).
        optimal_duration_s: Time of the time-optimal law [s] (NaN if there is none).
        limits: The limits used (``inf``: unlimited).
        peak_rate: max |θ̇| per joint (n,) [rad/s] over the grid points and interval midpoints.
        peak_torque: max |τ| per joint (n,) [N m], reduced dynamics, same points (both
            one-sided values at each grid point).
        torques: τ (N, n) [N m] at the output samples (the interval that starts there).
        accelerations: θ̈ (N, n) [rad/s^2] at the output samples, same convention.
        stops: Number of rest-to-rest pieces; the arm stops between them (corners of a
            polyline, near-stops of a Hermite path).
        message: A human-readable reason.
        law: The time law (for tracking), or ``None``.
    """

    status: RetimeStatus
    mode: str
    path_kind: str
    trajectory: Trajectory | None
    duration_s: float
    optimal_duration_s: float
    limits: JointLimits
    peak_rate: np.ndarray
    peak_torque: np.ndarray
    torques: np.ndarray
    accelerations: np.ndarray
    stops: int
    message: str = ""
    law: TimeLaw | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """Whether the retiming succeeded."""
        return self.status is RetimeStatus.OK

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: duration, per-joint peaks against limits, status."""

        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        joints = []
        for k, name in enumerate(self.limits.joint_names):
            vl, el = self.limits.velocity[k], self.limits.effort[k]
            joints.append(
                {
                    "joint": name,
                    "peak_rate_rad_s": num(self.peak_rate[k]),
                    "velocity_limit_rad_s": num(vl),
                    "peak_torque_nm": num(self.peak_torque[k]),
                    "effort_limit_nm": num(el),
                    "rate_fraction": num(self.peak_rate[k] / vl),
                    "torque_fraction": num(self.peak_torque[k] / el),
                }
            )
        traj = self.trajectory
        return {
            "status": self.status.value,
            "mode": self.mode,
            "path": self.path_kind,
            "duration_s": num(self.duration_s),
            "optimal_duration_s": num(self.optimal_duration_s),
            "rest_to_rest": bool(
                traj is not None
                and np.all(traj.joint_rates[0] == 0.0)
                and np.all(traj.joint_rates[-1] == 0.0)
            ),
            "stops": self.stops,
            "samples": 0 if traj is None else len(traj),
            "unlimited": self.limits.unlimited(),
            "joints": joints,
            "message": self.message,
        }


def _failure(
    status: RetimeStatus, mode: str, kind: str, limits: JointLimits, message: str, t_opt: float
) -> RetimeResult:
    n = len(limits.joint_names)
    nan = np.full(n, np.nan)
    return RetimeResult(
        status, mode, kind, None, math.nan, t_opt, limits, nan, nan, np.empty((0, n)),
        np.empty((0, n)), 0, message,
    )  # fmt: skip


# ---------------------------------------------------------------------------------- retime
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


def _paths_and_grids(
    trajectory: Trajectory, kind: str, o: RetimeOptions, speed_scale: float = 1.0
) -> list[tuple[_Path, np.ndarray]]:
    """The rest-to-rest pieces of the geometric path and their TOPP-RA grid points."""
    th = trajectory.joints
    if kind == "polyline":
        verts = _polyline_vertices(th, o.corner_tolerance)
        out = []
        for a, b in itertools.pairwise(verts):
            length = float(np.linalg.norm(b - a))
            k = max(o.min_segment_points, math.ceil(length / o.max_grid_step))
            out.append((_LinePath(a, b), np.linspace(0.0, 1.0, k + 1)))
        return out
    t, rates = trajectory.t, trajectory.joint_rates
    if len(t) < 2 or np.all(np.abs(np.diff(th, axis=0)) < 1e-14):
        return []
    speed = np.linalg.norm(rates, axis=1)
    slow = speed <= o.stall_fraction * speed.max()
    slow[0] = slow[-1] = True
    # Stops at the first and last state of every run of slow states: a run is one piece.
    edges = np.flatnonzero(np.diff(slow.astype(np.int8)) != 0)
    stops = np.unique(np.concatenate([[0, len(t) - 1], edges, edges + 1]))
    out = []
    for a, b in itertools.pairwise(stops):
        seg = slice(a, b + 1)
        if np.all(np.abs(th[b] - th[a : b + 1]) < 1e-14):
            continue  # no motion between two stops
        # Parameter s = alpha (t - t_a): the same curve, with its largest |θ'| equal to
        # ``speed_scale`` so that TOPP-RA's path velocity stays near 1 (its solver has
        # absolute tolerances and fails when x = ds/dt^2 spans many decades).
        alpha = max(float(speed[seg].max()), 1e-300) / speed_scale
        path = _HermitePath(alpha * (t[seg] - t[a]), th[seg], rates[seg] / alpha)
        knots = path.knots
        m = max(o.subdivisions, math.ceil(o.min_segment_points / (b - a)))
        fractions = np.arange(m) / m  # (m,) grid points per planned step
        grid = (knots[:-1, None] + np.diff(knots)[:, None] * fractions[None, :]).reshape(-1)
        out.append((path, np.append(grid, knots[-1])))
    return out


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


def _sample_in(piece: _Piece, i: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, θ̇, θ̈ at time t inside interval i of one piece."""
    tau = t - piece.t[i]
    u = piece.sdd[i]
    s = piece.s[i] + piece.sd[i] * tau + 0.5 * u * tau * tau
    sd = piece.sd[i] + u * tau
    p = piece.path
    d1 = p(s, 1)
    return p(s, 0), d1 * sd, p(s, 2) * sd * sd + d1 * u
