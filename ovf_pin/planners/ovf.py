"""The obstacle vector field (OVF) planner: T. Rybus (2022), Section 3, Algorithm 1.

Each obstacle's FIRAS potential (eq. 25) only gives a direction: the unit vector η̂ away from
the obstacle and its perpendicular ζ̂ (eq. 27), turned one way or the other by γ_i = ±1. Their
weighted sum v̂ (eq. 30) drives the closest point of the arm around the obstacle with the
force F_R (eq. 31); the target pulls the end effector with F_A (eq. 24). Joint rates follow
from eq. (32) and torques from eq. (33); the free-floating dynamics are integrated with RK4.
The 2^m γ sets are tried in the order of eq. (29) until one reaches the target.

Readings of the paper that reproduce its numbers (see the README):
    * η̂_i points from the obstacle's closest point P_D to the arm's closest point P_r, away
      from the obstacle (eq. 26 calls it the gradient of U; eq. 30 needs this sign).
    * J_Di of a point on link j (eq. 32): columns of joints 1..j of the generalized Jacobian at
      P_r, pseudo-inverted; joints after j get no rate from that term.
    * J_Di is expressed in the world frame, so no extra rotation T_γ(φ_i) is applied to F_R.
    * "Γ_i lies between P_ee and P_T" is tested against the enlarged obstacle.
    * F_A (eq. 24) is zero exactly when some obstacle is within d_a of the arm and meets the
      segment P_ee -> P_T; otherwise it takes the first case's value.
    * γ sets follow eq. (29): z = 1 is (-1, -1, ..., -1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._field import Field, FieldOptions, FieldPlanner, StepContext
from ovf_pin.planners._gamma import geometric_gamma_order
from ovf_pin.planners._planar import Approach, pinv_apply
from ovf_pin.planners.base import Attempt, PlanResult, Status

__all__ = [
    "OVFOptions",
    "OVFPlanner",
    "attraction_blocked",
    "attractive_force",
    "away_from_obstacle",
    "firas",
    "firas_gradient",
    "gamma_set",
    "gamma_sets",
    "perpendicular",
    "repulsive_direction",
    "repulsive_gain",
]


@dataclass(frozen=True)
class OVFOptions(FieldOptions):
    """OVF parameters; defaults are those of Section 4.3 ("selected by trial and error").

    Attributes:
        d_a: Distance below which a blocking obstacle switches F_A off, eq. (24) [m].
        g_P: FIRAS gain of eq. (25) [m^2].
        d_0: FIRAS range of eq. (25) [m].
        g_w: Steepness of the arctangent switch of eq. (30) [1/m].
        g_h: Weight of the tangential direction ζ̂ in eq. (30).
        d_v: Distance at which v_i turns from repulsive to attractive, eq. (30) [m].
        g_R1: Repulsive gain of eq. (31).
        g_R2: Repulsive exponent rate of eq. (31) [1/m].
        g_R3: Repulsive offset of eq. (31).
        gamma: Force one γ set (a tuple of ±1, one per obstacle) instead of trying all.
        try_all: Run every γ set even after one succeeds (their outcomes go in ``attempts``;
            the first success is returned).
        gamma_order: Order in which the 2^m sets are tried: ``"paper"`` (eq. 29) or
            ``"geometric"`` (see :func:`geometric_gamma_order`). Which targets are solved
            does not depend on it, only how many sets are tried first.
    """

    d_a: float = 0.1
    g_P: float = 0.005
    d_0: float = 10.0
    g_w: float = 1.0e4
    g_h: float = 2.0
    d_v: float = 0.02
    g_R1: float = 0.5
    g_R2: float = 50.0
    g_R3: float = 1.0
    gamma: tuple[int, ...] | None = None
    try_all: bool = False
    gamma_order: str = "paper"

    def validate(self) -> None:
        """Check ranges, the forced γ set and the γ order."""
        super().validate()
        if self.gamma_order not in ("paper", "geometric"):
            raise PlanningInputError(
                f"option gamma_order must be 'paper' or 'geometric', got {self.gamma_order!r}"
            )
        self._positive("d_0", "g_P")
        self._nonnegative("d_a", "g_h", "g_w")
        if self.gamma is not None:
            values = self.gamma if isinstance(self.gamma, (list, tuple)) else None
            if values is None or any(
                isinstance(g, bool) or not isinstance(g, (int, np.integer)) or g not in (-1, 1)
                for g in values
            ):
                raise PlanningInputError(
                    f"option gamma must be a list of +1 and -1 (one per obstacle), "
                    f"got {self.gamma!r}"
                )
            object.__setattr__(self, "gamma", tuple(int(g) for g in values))


# ---------------------------------------------------------------------- the field, eqs. 24-31
def gamma_set(z: int, m: int) -> tuple[int, ...]:
    """The z-th set of γ coefficients for m obstacles, eq. (29), z in 1..2^m.

    γ_i = (-1)^floor((z + 2^(i-1) - 1) / 2^(i-1)); z = 1 gives (-1, ..., -1).
    """
    if not 1 <= z <= 2**m:
        raise PlanningInputError(f"γ set index z={z} not in 1..{2**m}")
    return tuple(-1 if ((z + 2 ** (i - 1) - 1) // 2 ** (i - 1)) % 2 else 1 for i in range(1, m + 1))


def gamma_sets(m: int) -> list[tuple[int, ...]]:
    """All 2^m γ sets in the order of Algorithm 1 (eq. 29)."""
    return [gamma_set(z, m) for z in range(1, 2**m + 1)]


def firas(d: float, g_P: float, d_0: float) -> float:
    """FIRAS potential U at distance d [m] from the obstacle, eq. (25)."""
    if 0.0 < d < d_0:
        x = 1.0 / d - 1.0 / d_0
        return 0.5 * g_P * x * x
    return 0.0


def firas_gradient(p: np.ndarray, p_d: np.ndarray, g_P: float, d_0: float) -> np.ndarray:
    """Gradient of U with respect to the point p, for the closest obstacle point p_d, eq. (26).

    ∇U = -g_P (1/d - 1/d_0) / d^2 * (p - p_d) / d: it points towards the obstacle. The OVF
    direction η̂ is the opposite unit vector (see the module notes).
    """
    diff = np.asarray(p, dtype=float) - np.asarray(p_d, dtype=float)
    d = float(np.linalg.norm(diff))
    if not 0.0 < d < d_0:
        return np.zeros_like(diff)
    return -g_P * (1.0 / d - 1.0 / d_0) / (d * d) * diff / d


Vec2 = tuple[float, float]


def perpendicular(eta: Sequence[float], gamma: int) -> Vec2:
    """ζ = T_γ(γ π/2) η, eqs. (27)-(28): η turned by +90° (γ = 1) or -90° (γ = -1)."""
    x, y = eta
    return (-y, x) if gamma == 1 else (y, -x)


def attraction_blocked(distances: Sequence[float], blocks: Sequence[bool], d_a: float) -> bool:
    """The switch of eq. (24): whether F_A is zero.

    True exactly when some obstacle is both within d_a of the arm (d_i <= d_a) and meets the
    segment P_ee -> P_T. The paper's two cases do not cover every situation; in all others F_A
    takes the first case's value (the reading "F_A only when every obstacle is far and none
    blocks" fails case 1 and halves the effectiveness).

    Args:
        distances: d_i from the arm to each obstacle [m].
        blocks: Whether each obstacle meets the segment P_ee -> P_T.
        d_a: The switching distance [m].
    """
    return any(b and d <= d_a for b, d in zip(blocks, distances, strict=True))


def attractive_force(
    error: Sequence[float], blocked_near: bool, g_A1: float, g_A2: float, g_A3: float
) -> Vec2:
    """F_A of eq. (24).

    Args:
        error: P_T - P_ee (x, y) [m].
        blocked_near: Whether some obstacle is within d_a of the arm and meets P_ee -> P_T.
        g_A1: Gain.
        g_A2: Exponent rate [1/m].
        g_A3: Offset.

    Returns:
        Zero if ``blocked_near``, else g_A1 (e^(-g_A2 |e|) + g_A3) e / |e|.
    """
    ex, ey = error
    dist = math.sqrt(ex * ex + ey * ey)
    if blocked_near or dist == 0.0:
        return (0.0, 0.0)
    mag = g_A1 * (math.exp(-g_A2 * dist) + g_A3) / dist
    return (mag * ex, mag * ey)


def repulsive_direction(
    eta: Sequence[float],
    zeta: Sequence[float],
    d: float,
    blocks: bool,
    g_h: float,
    g_w: float,
    d_v: float,
) -> Vec2:
    """v̂_i, the unit direction of the repulsive force, eq. (30).

    Args:
        eta: η̂_i, unit vector away from the obstacle.
        zeta: ζ̂_i, its perpendicular for this γ_i.
        d: Distance d_i from the arm to the obstacle [m].
        blocks: Whether the obstacle meets the segment P_ee -> P_T.
        g_h: Weight of ζ̂.
        g_w: Steepness of the arctangent switch [1/m].
        d_v: Distance where the switch changes sign [m].
    """
    weight = -math.atan(g_w * (d - d_v)) / (0.5 * math.pi) if blocks else 1.0
    vx = weight * eta[0] + g_h * zeta[0]
    vy = weight * eta[1] + g_h * zeta[1]
    norm = math.sqrt(vx * vx + vy * vy)
    return (vx / norm, vy / norm) if norm > 0.0 else (vx, vy)


def repulsive_gain(distance: float, g_R1: float, g_R2: float, g_R3: float) -> float:
    """The factor g_R1 (-e^(-g_R2 |P_T - P_ee|) + g_R3) of eq. (31); (F_R)_i = gain U_i v̂_i.

    Args:
        distance: |P_T - P_ee| [m].
        g_R1: Gain.
        g_R2: Exponent rate [1/m].
        g_R3: Offset.
    """
    return g_R1 * (-math.exp(-g_R2 * distance) + g_R3)


def away_from_obstacle(approach: Approach) -> Vec2:
    """η̂_i: the unit vector from the obstacle's closest point P_D to the arm's P_r."""
    _, rx, ry, dx, dy, _, _ = approach
    ux, uy = rx - dx, ry - dy
    norm = math.sqrt(ux * ux + uy * uy)
    return (ux / norm, uy / norm)


# ---------------------------------------------------------------------- the planner
class OVFPlanner(FieldPlanner):
    """Obstacle vector field planner (Rybus 2022, Algorithm 1) for planar systems.

    ``plan(target)`` tries the γ sets of eq. (29) in order (or only ``options.gamma``) and
    returns the first that succeeds; ``extras["gamma"]`` is that set and
    ``extras["attempts"]`` the outcome of every set tried. When none succeeds the result
    carries the status and trajectory of the attempt that ended closest to the target.
    """

    name = "ovf"
    Options = OVFOptions

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        m = len(self.scenario.obstacles)
        if self.options.gamma is not None and len(self.options.gamma) != m:
            raise PlanningInputError(
                f"option gamma has {len(self.options.gamma)} entries; the scenario has {m} "
                "obstacles"
            )

    def _gamma_order(self, target: np.ndarray) -> list[tuple[int, ...]]:
        if self.options.gamma is not None:
            return [self.options.gamma]
        if self.options.gamma_order == "geometric":
            sc = self.scenario
            start = sc.robot.ee_position(sc.initial.q)
            centers = [b.center for b in sc.obstacles]
            return geometric_gamma_order(gamma_sets(len(centers)), start, target, centers)
        return gamma_sets(len(self.scenario.obstacles))

    def _field(self, gammas: Sequence[int]) -> Field:
        """The OVF joint-rate law (eqs. 24-32) for one γ set."""
        o = self.options
        g_v = o.g_v
        n = self.scenario.robot.n_joints
        d_a, g_P, d_0 = o.d_a, o.g_P, o.d_0

        def rates(ctx: StepContext) -> list[float]:
            out = [0.0] * n
            frame = ctx.frame
            approaches = frame.approaches
            blocked = attraction_blocked([a[0] for a in approaches], ctx.blocks, d_a)
            if not blocked:
                fx, fy = attractive_force(ctx.error, False, o.g_A1, o.g_A2, o.g_A3)
                jx, jy = frame.jd(n - 1, *ctx.ee)
                for i, r in enumerate(pinv_apply(jx, jy, n, g_v * fx, g_v * fy)):
                    out[i] += r
            scale = repulsive_gain(ctx.distance, o.g_R1, o.g_R2, o.g_R3)  # eq. (31)
            for a, b, gamma in zip(approaches, ctx.blocks, gammas, strict=True):
                u_i = firas(a[0], g_P, d_0)
                if u_i == 0.0:
                    continue
                eta = away_from_obstacle(a)
                vx, vy = repulsive_direction(
                    eta, perpendicular(eta, gamma), a[0], b, o.g_h, o.g_w, o.d_v
                )
                f = scale * u_i * g_v
                link = a[5]
                jx, jy = frame.jd(link, a[1], a[2])  # J_Di of a (link+1)-DoF arm, eq. (32)
                for i, r in enumerate(pinv_apply(jx, jy, link + 1, f * vx, f * vy)):
                    out[i] += r
            return out

        return rates

    def _plan(self, target: np.ndarray) -> PlanResult:
        attempts: list[Attempt] = []
        best: Any = None
        best_gamma: tuple[int, ...] = ()
        success = None
        for gammas in self._gamma_order(target):
            run = self._run(target, self._field(gammas))
            attempts.append(
                Attempt(run.status, run.steps, run.final_distance, run.min_clearance, list(gammas))
            )
            if run.status is Status.SUCCESS and success is None:
                success = (run, gammas)
                if not self.options.try_all:
                    break
            if best is None or run.final_distance < best.final_distance:
                best, best_gamma = run, gammas
        if success is not None:
            run, gammas = success
            return self._result(target, run, attempts, {"gamma": list(gammas)})
        return self._result(
            target, best, attempts, {"gamma": None, "closest_gamma": list(best_gamma)}
        )
