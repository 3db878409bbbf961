"""The artificial potential field (APF) baseline: Rybus (2022), Section 4.2, after ref. [25].

The target's attraction is eq. (24) without the switch to zero. Each obstacle repels the arm's
closest point P_r with a potential built on a superquadric that envelops the enlarged rectangle
(Volpe and Khosla, refs. [42], [45]):

    K(p) = ((|x| / A)^(2n) + (|y| / B)^(2n))^(1/(2n)) - 1,

with (x, y) the point in the obstacle frame, A = a 2^(1/(2n)), B = b 2^(1/(2n)) and (a, b) the
enlarged half sizes, so that the superellipse K = 0 passes through the rectangle's corners and
contains it. A 3D box (beyond the paper) gets the superquadric

    K(p) = ((|x| / A)^(2n) + (|y| / B)^(2n) + (|z| / C)^(2n))^(1/(2n)) - 1,

with A = a 3^(1/(2n)), B = b 3^(1/(2n)), C = c 3^(1/(2n)): K = 0 passes through its eight
corners. K is 0 on the envelope and grows outwards; the potential is

    U(K) = e^(-α K) / K - e^(-α K_0) / K_0   for 0 < K < K_0,   0 beyond,

and the force on P_r is g_R U(K) n̂ (its magnitude is the potential value, as OVF's eq. (31)
uses U). Its direction n̂ is not the local gradient but halfway between the unit vectors
P_D -> P_G (P_G the geometric centre of that link: the centre of the bounding box of the arm
object that carries P_r) and P_D -> P_r, which ref. [25] shows lowers
the risk of local minima. Joint rates follow eq. (32), torques eq. (33), as for OVF.

Defaults: 2n = 8 (the envelope lies at most 9 % of a half size outside the rectangle, at the
middle of each face), α = 0.5, range K_0 = 1 (one envelope size), g_R = 1.6. Weaker or
shorter-ranged repulsion lets the arm, which tracks the commanded rates with a lag of
I_eff / g_u ~ 10-30 ms at up to ~5 m/s, run into the safe zone of Γ1 in case 1 (g_R <= 0.4
collides); g_R = 0.8-1.2 makes it bounce off into a joint limit.

APF stops at local minima. A stall is declared when, over the last ``stall_window`` steps,
the end effector moved less than ``stall_progress`` and got no closer to the target than that;
the result is ``local_minimum`` and ``extras["stall_point"]`` is the end-effector position.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._attitude import ATTITUDE_MODES
from ovf_pin.planners._field import FieldOptions, FieldPlanner
from ovf_pin.planners._kernel import add_force_rates, field_parts, norm
from ovf_pin.planners.base import Status
from ovf_pin.planners.field_law import GO, LAW_STOP, field_law
from ovf_pin.planners.ovf import _attractive_force

__all__ = [
    "K_MIN",
    "APFOptions",
    "APFPlanner",
    "repulsion_direction",
    "superquadric_k",
    "superquadric_potential",
]


@dataclass(frozen=True)
class APFOptions(FieldOptions):
    """APF parameters. Attraction and integration as OVF (Section 4.3 values).

    Attributes:
        g_R: Repulsive gain.
        sq_exponent: Superquadric exponent 2n (even; 2 is an ellipse, large is a rectangle).
        sq_alpha: Decay rate α of the potential with K.
        sq_range: Range K_0 of the potential (dimensionless, in envelope sizes).
        stall_window: Steps over which the stall test looks back.
        stall_progress: The end effector is stalled if, over the window, it moved less than
            this and its distance to the target fell by less than this [m].
    """

    g_R: float = 1.6
    sq_exponent: float = 8.0
    sq_alpha: float = 0.5
    sq_range: float = 1.0
    stall_window: int = 200
    stall_progress: float = 1.0e-4

    def validate(self) -> None:
        """Positive gains, exponent at least 2, a window of at least one step."""
        super().validate()
        self._positive("sq_range", "stall_window")
        self._nonnegative("g_R", "sq_alpha", "stall_progress")
        if self.sq_exponent < 2.0:
            raise PlanningInputError(
                f"option sq_exponent must be >= 2 (2 is an ellipse), got {self.sq_exponent}"
            )


@njit(cache=True, inline="always")
def _superquadric_k(p_local: np.ndarray, half: np.ndarray, exponent: float) -> float:
    # pragma: no cover - compiled
    dim = p_local.shape[0]
    scale = float(dim) ** (1.0 / exponent)
    big = 0.0
    x = np.empty(dim)
    for r in range(dim):
        x[r] = abs(p_local[r]) / (half[r] * scale)
        big = max(big, x[r])
    if big == 0.0:
        return -1.0
    # Factor out the larger term to keep the power finite for large exponents.
    acc = 0.0
    for r in range(dim):
        acc += (x[r] / big) ** exponent
    return big * acc ** (1.0 / exponent) - 1.0


def superquadric_k(p_local: Sequence[float], half: Sequence[float], exponent: float) -> float:
    """Superquadric pseudo-distance K of a point in the obstacle frame (0 on the envelope).

    Args:
        p_local: The point (dim,) in the obstacle frame [m].
        half: Half sizes (a, b) or (a, b, c) of the (enlarged) box [m].
        exponent: 2n.
    """
    p = np.asarray(p_local, dtype=float)
    h = np.asarray(half, dtype=float)
    if p.shape != h.shape:
        raise PlanningInputError(f"{p.shape=} but {h.shape=}: one half size per axis")
    return float(_superquadric_k(p, h, float(exponent)))


#: Smallest K used in the potential: inside the envelope (K <= 0, possible near the middle of
#: a face, outside the rectangle) the potential keeps its value at this K instead of vanishing.
K_MIN = 1.0e-3


@njit(cache=True, inline="always")
def _superquadric_potential(k: float, alpha: float, k_0: float) -> float:
    # pragma: no cover - compiled
    if k >= k_0:
        return 0.0
    k = max(k, K_MIN)
    return math.exp(-alpha * k) / k - math.exp(-alpha * k_0) / k_0


def superquadric_potential(k: float, alpha: float, k_0: float) -> float:
    """U(K) = e^(-α K)/K - e^(-α K_0)/K_0 for K < K_0 (K clamped below at K_MIN), else 0."""
    return float(_superquadric_potential(float(k), float(alpha), float(k_0)))


@njit(cache=True, inline="always")
def _unit_from(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    for r in range(a.shape[0]):
        out[r] = a[r] - b[r]
    n = norm(out)
    if n > 0.0:
        for r in range(a.shape[0]):
            out[r] = out[r] / n


@njit(cache=True, inline="always")
def _repulsion_direction(
    p_r: np.ndarray, p_d: np.ndarray, p_g: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    dim = p_r.shape[0]
    g = np.empty(dim)
    r = np.empty(dim)
    _unit_from(p_g, p_d, g)
    _unit_from(p_r, p_d, r)
    for i in range(dim):
        out[i] = g[i] + r[i]
    n = norm(out)
    if n > 0.0:
        for i in range(dim):
            out[i] = out[i] / n


def repulsion_direction(
    p_r: Sequence[float], p_d: Sequence[float], p_g: Sequence[float]
) -> np.ndarray:
    """Unit vector (dim,) halfway between P_D -> P_G and P_D -> P_r (ref. [25])."""
    a = np.asarray(p_r, dtype=float)
    out = np.empty_like(a)
    _repulsion_direction(a, np.asarray(p_d, dtype=float), np.asarray(p_g, dtype=float), out)
    return out


@njit(cache=True)
def _apf_rates(
    jac: np.ndarray,
    ee: np.ndarray,
    error: np.ndarray,
    dist: float,
    p_r: np.ndarray,
    p_d: np.ndarray,
    p_g: np.ndarray,
    columns: np.ndarray,
    centers: np.ndarray,
    rotations: np.ndarray,
    halves: np.ndarray,
    ee_columns: int,
    par: np.ndarray,
    out: np.ndarray,
    work: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Eq. (32) with the attraction of eq. (24) and the superquadric repulsions.

    par: g_A1, g_A2, g_A3, g_v, g_R, 2n, α, K_0, σ_ε, λ_max. work: scratch of
    :func:`~ovf_pin.planners._kernel.field_work`.
    """
    dim = ee.shape[0]
    g_v, sig, lam = par[3], par[8], par[9]
    out[:] = 0.0
    parts = field_parts(work, dim, out.shape[0])
    f, local, nhat = parts[1], parts[2], parts[3]
    _attractive_force(error, dist, par[0], par[1], par[2], f)
    add_force_rates(jac, ee, ee_columns, g_v, f, sig, lam, parts, out)
    for i in range(p_r.shape[0]):
        for r in range(dim):  # P_r in the obstacle frame: R^T (P_r - c)
            acc = 0.0
            for c in range(dim):
                acc += rotations[i, c, r] * (p_r[i, c] - centers[i, c])
            local[r] = acc
        u_val = _superquadric_potential(_superquadric_k(local, halves[i], par[5]), par[6], par[7])
        if u_val == 0.0:
            continue
        _repulsion_direction(p_r[i], p_d[i], p_g[i], nhat)
        add_force_rates(jac, p_r[i], columns[i], par[4] * u_val * g_v, nhat, sig, lam, parts, out)


#: APF's stop code: the stall test fired (a local minimum).
STALLED = LAW_STOP


@field_law
def apf_law(
    s, j, jac, ee, target, error, dist, m_d, p_r, p_d, columns, best, pair_link, ends,
    centres_g, centers, rotations, halves, gammas, axes, v, nb, ee_columns, par, ratio,
    rec_ee, rec_dist, aux, out, work,
):  # fmt: skip  # pragma: no cover - compiled
    """APF's field law (:mod:`~ovf_pin.planners.field_law`): the stall test, then eq. (32).

    Stalled (:data:`STALLED`, aux = |P_T - P_ee|) when, over the last ``par[10]`` steps, the
    end effector moved less than ``par[11]`` [m] and got no closer than that. Otherwise
    :func:`_apf_rates` with P_G the centre of each obstacle's nearest arm object (a link
    segment's midpoint).
    """
    dim = ee.shape[1]
    rec_dist[s, j] = dist
    window, progress = int(par[10]), par[11]
    if j >= window:
        back = j - window
        step = np.empty(dim)
        for r in range(dim):
            step[r] = ee[s, r] - rec_ee[s, back, r]
        if rec_dist[s, back] - dist < progress and norm(step) < progress:
            aux[s] = dist
            return STALLED
    m = m_d.shape[0]
    p_g = np.empty((m, dim))
    for i in range(m):  # P_G of the arm object nearest obstacle i
        b = best[s, i]
        link = pair_link[b]
        for r in range(dim):
            if link >= 0:  # a link segment: its midpoint
                p_g[i, r] = 0.5 * (ends[s, link, r] + ends[s, link + 1, r])
            else:
                p_g[i, r] = centres_g[s, b, r]
    _apf_rates(
        jac[s], ee[s], error, dist, p_r, p_d[s], p_g, columns, centers, rotations, halves,
        ee_columns, par, out, work,
    )  # fmt: skip
    return GO


class APFPlanner(FieldPlanner):
    """Artificial potential field planner with superquadric obstacle potentials (2D and 3D)."""

    name = "apf"
    Options = APFOptions
    law = apf_law
    attitude_modes = ATTITUDE_MODES  # the field law's attitude task (_attitude.py)
    law_centres = True  # P_G of the real-geometry arm objects

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        o = self.options
        #: The gains of :func:`_apf_rates`, then the stall test's window and progress.
        self._par = np.array(
            [
                o.g_A1,
                o.g_A2,
                o.g_A3,
                o.g_v,
                o.g_R,
                o.sq_exponent,
                o.sq_alpha,
                o.sq_range,
                o.damping_sigma,
                o.damping_lambda,
                int(o.stall_window),
                o.stall_progress,
            ],
            dtype=float,
        )

    def law_stop(
        self, code: int, aux: float, j: int, ee: np.ndarray
    ) -> tuple[Status, str, dict[str, Any]]:
        """The stall of :func:`apf_law`: a local minimum, where the end effector stopped."""
        o = self.options
        return (
            Status.LOCAL_MINIMUM,
            f"stalled {aux:.4f} m from the target at step {j} "
            f"(progress < {o.stall_progress:g} m over {int(o.stall_window)} steps)",
            {"stall_point": ee.tolist()},
        )
