"""TOPP-RA on one path piece: the time-optimal law within joint velocity and torque limits."""

from __future__ import annotations

from typing import Any

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

from ovf_pin.retime.dynamics import ReducedDynamics
from ovf_pin.retime.limits import JointLimits
from ovf_pin.retime.paths import _Path
from ovf_pin.retime.time_law import _Piece

#: Stand-in for "no limit" inside TOP-RA (it needs finite bounds) [rad/s] or [N m].
_BIG = 1.0e9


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
    s, sd, u = piece.at(np.arange(len(piece.sdd)), tm)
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
