"""The obstacle vector field (OVF) planner: T. Rybus (2022), Section 3, Algorithm 1.

Each obstacle's FIRAS potential (eq. 25) only gives a direction: the unit vector η̂ away from
the obstacle and its perpendicular ζ̂ (eq. 27), turned one way or the other by γ_i = ±1. Their
weighted sum v̂ (eq. 30) drives the closest point of the arm around the obstacle with the
force F_R (eq. 31); the target pulls the end effector with F_A (eq. 24). Joint rates follow
from eq. (32) and torques from eq. (33); the free-floating dynamics are integrated with RK4.
The 2^m γ sets are tried in the order of eq. (29) until one reaches the target.

Readings of the paper that reproduce its numbers (docs/readings.md):
    * η̂_i points from the obstacle's closest point P_D to the arm's closest point P_r, away
      from the obstacle (eq. 26 calls it the gradient of U; eq. 30 needs this sign).
    * J_Di of a point on link j (eq. 32): columns of joints 1..j of the generalized Jacobian at
      P_r, pseudo-inverted; joints after j get no rate from that term.
    * J_Di is expressed in the world frame, so no extra rotation T_γ(φ_i) is applied to F_R.
    * "Γ_i lies between P_ee and P_T" is tested against the enlarged obstacle.
    * F_A (eq. 24) is zero exactly when some obstacle is within d_a of the arm and meets the
      segment P_ee -> P_T; otherwise it takes the first case's value.
    * γ sets follow eq. (29): z = 1 is (-1, -1, ..., -1).

In 3D (beyond the paper) eq. (27) needs an axis to turn η̂ about:

    ζ̂_i = γ_i unit(â_i × η̂_i),   and g_h is scaled by |â_i × η̂_i|,

so the tangential term of eq. (30) is g_h γ_i (â_i × η̂_i) and vanishes where η̂_i ∥ â_i.
â_i is fixed per obstacle for one attempt (:func:`rotation_axes`): the unit normal of the
plane through P_ee(0), P_T and the obstacle's centre, oriented along the satellite's z axis
at t = 0. In the plane â = ẑ and this is eq. (27) exactly: ẑ × η̂ is η̂ turned by +90°.

End game (beyond the paper). With eq. (24) |F_A| never drops below g_A1 g_A3, so the
end effector, whose joint rates lag the command by τ = λ(H*)/g_u (up to ~10 ms here), reaches
P_T at speed and orbits it; success is declared in mid-flight and the end state is chaotic.
``end_game="smooth"`` (off by default) replaces F_A inside a ball of radius r_s around P_T,
with e = P_T - P_ee, ρ = |e|, F(r) = g_A1 (e^(-g_A2 r) + g_A3) the paper's magnitude and
ẋ_ee = J_D(P_ee) θ̇ the end-effector velocity at zero momentum:

    F_A = F(ρ) e / ρ                                     ρ >= r_s   (eq. 24)
    F_A = K (e - w T_d ẋ_ee),   K = F(r_s) / r_s,   w = 1 - ρ / r_s,    ρ < r_s

(the switch of eq. 24 to zero still applies), and every (F_R)_i of eq. (31) is multiplied by
ρ / r_s inside the ball. F_A is continuous at ρ = r_s (w = 0 there) and zero at rest at P_T;
without the velocity term the field inside the ball is the paper's (with |F_A| frozen at
F(r_s)) slowed by ρ / r_s: the same directions, a speed that falls to zero. Slowing the
repulsions too keeps the attraction dominant near P_T as in the paper, where F_A stays >= 10
while F_R vanishes like ρ; with F_A alone slowed, repulsions of nearby obstacles balanced it
1-3 cm short of targets the paper reaches. J_D(P_ee)^# is damped with σ_ε = ``end_sigma``,
λ_max = ``end_lambda`` (the repulsions keep ``damping_sigma``), and success needs ρ < ε and
every |θ̇_i| <= ``rest_rate`` (default :data:`SMOOTH_REST_RATE`): the plan ends at rest.

Why these defaults (case 1, t_RK = 1 ms, g_u = 50). Along one direction the end game is
τ ẍ + (1 + c) ẋ + K x = 0 with c = K T_d w; the proportional law alone (T_d = 0) is
underdamped where K τ > 1/4: case 1 still passed the target 4 times with r_s = 0.05 m
(K = 206 1/s) and 3 times with r_s = 0.1 m (K = 100 1/s). T_d = 0.02 s gives c = 4.1 at P_T,
ζ = (1 + c) / (2 sqrt(K τ)) ≈ 2 for τ = 8 ms: no pass, and 1e-12 rad perturbations of θ(0)
no longer change the end state beyond 1e-11 rad. r_s = 0.05 m leaves the paper's field
unchanged wherever P_ee is farther than 5 cm from P_T and costs case 1 five steps (401 for
396); r_s = 0.1 m works as well (452 steps, no pass). The velocity term feeds the measured
rate back into the torque loop, whose per-step factor in its fastest direction becomes
a - (1 - a) c, a = (1 - r/n)^n, r = g_u t_RK / λ_min(H*), n the RK4 sub-steps of the
stiffness guard: c is capped at a / (1 - a) so that the factor never changes sign (an early
trial without the cap diverged in case 1 at T_d = 0.03 s). The cap binds on the 3D arms
(r = 0.68 for the 3-DoF arm; the UR5 and Panda are sub-stepped, a ≈ 0, and lose the velocity
term): there the slow, heavy directions still lag and the end effector can pass P_T a few
times before it settles (results/flyable_plans/end_game.md); a damping that knows H* per
direction would be needed. The rest tolerance 0.05 rad/s is reached a few to a few tens of
steps after ε.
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
from ovf_pin.planners._field import STIFF_RATIO, FieldOptions, FieldPlanner
from ovf_pin.planners._gamma import GammaSequence, geometric_gamma_order, paper_gamma_order
from ovf_pin.planners._kernel import add_force_rates, field_parts, jd_at, norm, segment_blocks
from ovf_pin.planners.base import Attempt, PlanResult, Status
from ovf_pin.planners.field_law import GO, field_law

__all__ = [
    "COLLINEAR_SINE",
    "END_GAMES",
    "SMOOTH_DAMPING",
    "SMOOTH_LAMBDA",
    "SMOOTH_RADIUS",
    "SMOOTH_REST_RATE",
    "SMOOTH_SIGMA",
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
    "rotation_axes",
    "smooth_attractive_force",
]


#: The end games of :attr:`OVFOptions.end_game`.
END_GAMES = ("paper", "smooth")
#: Default r_s of the smooth end game [m] (module docstring).
SMOOTH_RADIUS = 0.05
#: Default T_d of the smooth end game [s].
SMOOTH_DAMPING = 0.02
#: Default σ_ε of the smooth end game's J_D(P_ee)^# [m/rad].
SMOOTH_SIGMA = 0.01
#: Default λ_max of the smooth end game's J_D(P_ee)^# [m/rad].
SMOOTH_LAMBDA = 0.01
#: Default rest tolerance of the smooth end game: success needs max |θ̇_i| at or below it
#: [rad/s].
SMOOTH_REST_RATE = 0.05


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
        max_attempts: Try at most this many γ sets, in that order (``None``: all 2^m, as
            Algorithm 1). The sets are produced one at a time, so a scenario with many
            obstacles costs only the sets it tries.
        end_game: ``"paper"`` (eq. 24 up to the target, success on the distance alone) or
            ``"smooth"`` (module docstring: inside ``end_radius`` an attraction that falls to
            zero at P_T, damped by the end-effector velocity, through a damped J_D^#;
            success only at rest, see ``rest_rate``). The other ``end_*`` options only act
            with ``"smooth"``. Unset: ``"paper"`` for a point target, ``"smooth"`` for a
            pose target (``target_orientation``: the orientation settles only once the
            hand does, which the paper's attraction never lets it do).
        end_radius: r_s, radius of the ball around P_T where F_A = K (e - w T_d ẋ_ee) [m].
        end_damping: T_d, derivative time of that law [s] (0: proportional only).
        end_sigma: σ_ε of the damped pseudo-inverse of J_D(P_ee) in the smooth end game
            [m/rad] (the repulsions keep ``damping_sigma``).
        end_lambda: λ_max of that pseudo-inverse [m/rad].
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
    max_attempts: int | None = None
    end_game: str | None = None
    end_radius: float = SMOOTH_RADIUS
    end_damping: float = SMOOTH_DAMPING
    end_sigma: float = SMOOTH_SIGMA
    end_lambda: float = SMOOTH_LAMBDA

    def validate(self) -> None:
        """Check ranges, the forced γ set, the γ order and the end game."""
        super().validate()
        if self.gamma_order not in ("paper", "geometric"):
            raise PlanningInputError(
                f"option gamma_order must be 'paper' or 'geometric', got {self.gamma_order!r}"
            )
        if self.end_game is None:
            game = "paper" if self.target_orientation is None else "smooth"
            object.__setattr__(self, "end_game", game)
        if self.end_game not in END_GAMES:
            raise PlanningInputError(
                f"option end_game must be 'paper' or 'smooth', got {self.end_game!r}"
            )
        if self.target_orientation is not None and self.end_game == "paper":
            raise PlanningInputError(
                "a pose target (option target_orientation) needs end_game = 'smooth': the "
                "paper's attraction keeps the hand moving at P_T, so the orientation never "
                "settles; leave end_game unset or set it to 'smooth'"
            )
        if self.max_attempts is not None and self.max_attempts < 1:
            raise PlanningInputError(
                f"option max_attempts must be at least 1 (or unset for all 2^m γ sets), "
                f"got {self.max_attempts}"
            )
        self._positive("end_radius")
        self._nonnegative("end_damping", "end_sigma", "end_lambda")
        self._positive("d_0", "g_P")
        self._nonnegative("d_a", "g_h", "g_w", "d_v", "g_R1", "g_R2", "g_R3")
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

    def rest_tolerance(self) -> float | None:
        """``rest_rate``, or :data:`SMOOTH_REST_RATE` for the smooth end game without one."""
        if self.rest_rate is None and self.end_game == "smooth":
            return SMOOTH_REST_RATE
        return self.rest_rate


# ---------------------------------------------------------------------- the field, eqs. 24-31
def gamma_set(z: int, m: int) -> tuple[int, ...]:
    """The z-th set of γ coefficients for m obstacles, eq. (29), z in 1..2^m.

    γ_i = (-1)^floor((z + 2^(i-1) - 1) / 2^(i-1)); z = 1 gives (-1, ..., -1).
    """
    if not 1 <= z <= 2**m:
        raise PlanningInputError(f"γ set index z={z} not in 1..{2**m}")
    return tuple(-1 if ((z + 2 ** (i - 1) - 1) // 2 ** (i - 1)) % 2 else 1 for i in range(1, m + 1))


def gamma_sets(m: int) -> GammaSequence:
    """All 2^m γ sets in the order of Algorithm 1 (eq. 29), a lazy sequence (set z at z - 1)."""
    return paper_gamma_order(m)


@njit(cache=True, inline="always")
def _firas(d: float, g_P: float, d_0: float) -> float:  # pragma: no cover - compiled
    if 0.0 < d < d_0:
        x = 1.0 / d - 1.0 / d_0
        return 0.5 * g_P * x * x
    return 0.0


def firas(d: float, g_P: float, d_0: float) -> float:
    """FIRAS potential U at distance d [m] from the obstacle, eq. (25)."""
    return float(_firas(float(d), float(g_P), float(d_0)))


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


@njit(cache=True, inline="always")
def _perpendicular(eta: np.ndarray, gamma: float, axis: np.ndarray, out: np.ndarray) -> None:
    # pragma: no cover - compiled
    if eta.shape[0] == 2:  # â = ẑ: ẑ × η̂ = (-η_y, η_x), eq. (27)
        out[0] = gamma * (-eta[1])
        out[1] = gamma * eta[0]
        return
    out[0] = gamma * (axis[1] * eta[2] - axis[2] * eta[1])
    out[1] = gamma * (axis[2] * eta[0] - axis[0] * eta[2])
    out[2] = gamma * (axis[0] * eta[1] - axis[1] * eta[0])


_Z = np.array([0.0, 0.0, 1.0])


def perpendicular(
    eta: Sequence[float], gamma: int, axis: Sequence[float] | None = None
) -> np.ndarray:
    """The tangential term γ (â × η̂) of eq. (30): ζ̂ |â × η̂| (dim,).

    In the plane (â = ẑ) this is ζ = T_γ(γ π/2) η of eqs. (27)-(28): η turned by +90° (γ = 1)
    or -90° (γ = -1). In 3D its length is |â × η̂|, which scales g_h (module docstring).

    Args:
        eta: η̂ (dim,), unit vector away from the obstacle.
        gamma: γ = ±1.
        axis: â (3,), unit; ignored in the plane, ẑ if omitted.
    """
    e = np.asarray(eta, dtype=float)
    out = np.empty_like(e)
    a = _Z if axis is None else np.asarray(axis, dtype=float)
    _perpendicular(e, float(gamma), a, out)
    return out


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
    d = np.asarray(distances, dtype=float)
    b = np.asarray(blocks, dtype=np.bool_)
    if d.shape != b.shape:
        raise PlanningInputError(f"{d.shape=} but {b.shape=}: one entry per obstacle")
    return bool(_attraction_blocked(d, b, float(d_a)))


@njit(cache=True, inline="always")
def _attraction_blocked(d: np.ndarray, blocks: np.ndarray, d_a: float) -> bool:
    # pragma: no cover - compiled
    for i in range(d.shape[0]):
        if blocks[i] and d[i] <= d_a:
            return True
    return False


@njit(cache=True, inline="always")
def _attractive_force(
    error: np.ndarray, dist: float, g_A1: float, g_A2: float, g_A3: float, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    if dist == 0.0:
        out[:] = 0.0
        return
    mag = g_A1 * (math.exp(-g_A2 * dist) + g_A3) / dist
    for r in range(error.shape[0]):
        out[r] = mag * error[r]


def attractive_force(
    error: Sequence[float], blocked_near: bool, g_A1: float, g_A2: float, g_A3: float
) -> np.ndarray:
    """F_A of eq. (24).

    Args:
        error: P_T - P_ee (dim,) [m].
        blocked_near: Whether some obstacle is within d_a of the arm and meets P_ee -> P_T.
        g_A1: Gain.
        g_A2: Exponent rate [1/m].
        g_A3: Offset.

    Returns:
        (dim,): zero if ``blocked_near``, else g_A1 (e^(-g_A2 |e|) + g_A3) e / |e|.
    """
    e = np.asarray(error, dtype=float)
    out = np.zeros_like(e)
    if not blocked_near:
        _attractive_force(e, norm(e), float(g_A1), float(g_A2), float(g_A3), out)
    return out


@njit(cache=True, inline="always")
def _smooth_attractive_force(
    error: np.ndarray,
    dist: float,
    g_A1: float,
    g_A2: float,
    g_A3: float,
    radius: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    if dist >= radius:
        _attractive_force(error, dist, g_A1, g_A2, g_A3, out)
        return
    mag = g_A1 * (math.exp(-g_A2 * radius) + g_A3) / radius  # |F_A| = F(r_s) |e| / r_s
    for r in range(error.shape[0]):
        out[r] = mag * error[r]


def smooth_attractive_force(
    error: Sequence[float],
    blocked_near: bool,
    g_A1: float,
    g_A2: float,
    g_A3: float,
    radius: float,
) -> np.ndarray:
    """The smooth end game's attraction without its velocity term (module docstring).

    Eq. (24) outside the ball of radius r_s around P_T; inside it F_A = F(r_s) e / r_s, with
    F(r) = g_A1 (e^(-g_A2 r) + g_A3) the paper's magnitude: continuous at |e| = r_s and zero
    at P_T.

    The arguments are those of :func:`attractive_force`, and ``radius`` r_s [m] (positive).

    Returns:
        (dim,) F_A; zero if ``blocked_near``.
    """
    if not radius > 0.0:
        raise PlanningInputError(f"end_radius r_s must be positive, got {radius!r}")
    e = np.asarray(error, dtype=float)
    out = np.zeros_like(e)
    if not blocked_near:
        _smooth_attractive_force(
            e, norm(e), float(g_A1), float(g_A2), float(g_A3), float(radius), out
        )
    return out


@njit(cache=True, inline="always")
def _repulsive_direction(
    eta: np.ndarray,
    zeta: np.ndarray,
    d: float,
    blocks: bool,
    g_h: float,
    g_w: float,
    d_v: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    weight = -math.atan(g_w * (d - d_v)) / (0.5 * math.pi) if blocks else 1.0
    for r in range(eta.shape[0]):
        out[r] = weight * eta[r] + g_h * zeta[r]
    n = norm(out)
    if n > 0.0:
        for r in range(eta.shape[0]):
            out[r] = out[r] / n


def repulsive_direction(
    eta: Sequence[float],
    zeta: Sequence[float],
    d: float,
    blocks: bool,
    g_h: float,
    g_w: float,
    d_v: float,
) -> np.ndarray:
    """v̂_i, the unit direction of the repulsive force, eq. (30).

    Args:
        eta: η̂_i (dim,), unit vector away from the obstacle.
        zeta: The tangential term for this γ_i (:func:`perpendicular`): ζ̂_i of eq. (27) in
            the plane, ζ̂_i |â_i × η̂_i| in 3D.
        d: Distance d_i from the arm to the obstacle [m].
        blocks: Whether the obstacle meets the segment P_ee -> P_T.
        g_h: Weight of ζ̂.
        g_w: Steepness of the arctangent switch [1/m].
        d_v: Distance where the switch changes sign [m].
    """
    e = np.asarray(eta, dtype=float)
    out = np.empty_like(e)
    _repulsive_direction(
        e, np.asarray(zeta, dtype=float), float(d), bool(blocks), g_h, g_w, d_v, out
    )
    return out


@njit(cache=True, inline="always")
def _repulsive_gain(distance: float, g_R1: float, g_R2: float, g_R3: float) -> float:
    # pragma: no cover - compiled
    return g_R1 * (-math.exp(-g_R2 * distance) + g_R3)


def repulsive_gain(distance: float, g_R1: float, g_R2: float, g_R3: float) -> float:
    """The factor g_R1 (-e^(-g_R2 |P_T - P_ee|) + g_R3) of eq. (31); (F_R)_i = gain U_i v̂_i.

    Args:
        distance: |P_T - P_ee| [m].
        g_R1: Gain.
        g_R2: Exponent rate [1/m].
        g_R3: Offset.
    """
    return float(_repulsive_gain(float(distance), float(g_R1), float(g_R2), float(g_R3)))


def away_from_obstacle(arm_point: Sequence[float], obstacle_point: Sequence[float]) -> np.ndarray:
    """η̂_i (dim,): the unit vector from the obstacle's closest point P_D to the arm's P_r."""
    u = np.asarray(arm_point, dtype=float) - np.asarray(obstacle_point, dtype=float)
    return u / norm(u)


#: Below this sine of the angle between P_T - P_ee(0) and C_i - P_ee(0), the three points of
#: :func:`rotation_axes` count as collinear and the fallback axis is used.
COLLINEAR_SINE = 1.0e-6


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors: ``np.cross``'s arithmetic (bit for bit, tested), without its cost."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_axes(
    ee0: np.ndarray, target: np.ndarray, centres: np.ndarray, satellite_z: np.ndarray
) -> np.ndarray:
    """The axes â_i (m, 3) that ζ̂_i turns about in 3D, fixed for one attempt.

    â_i is the unit normal of the plane through P_ee(0), P_T and the centre C_i of obstacle i,
    (P_T - P_ee(0)) × (C_i - P_ee(0)) normalised, with the sign that makes â_i · z_s >= 0 for
    the satellite z axis z_s at t = 0 (ties: then x_s, then y_s decide), so that planar data
    in the satellite's plane gives â = ẑ as in eq. (27).

    Fallback when the three points are (nearly) collinear (sine of the angle at P_ee(0) below
    :data:`COLLINEAR_SINE`): the component of z_s orthogonal to the line P_ee(0) -> P_T, or,
    if z_s is (nearly) along that line, of the world axis least aligned with it.

    Args:
        ee0: P_ee(0) (3,) [m], world frame.
        target: P_T (3,) [m].
        centres: Obstacle centres (m, 3) [m].
        satellite_z: z_s (3,), unit, world frame; or the satellite rotation (3, 3) whose
            columns are x_s, y_s, z_s.
    """
    rot = np.asarray(satellite_z, dtype=float)
    if rot.shape == (3,):
        axes_s = [rot, rot, rot]
    else:
        axes_s = [rot[:, 2], rot[:, 0], rot[:, 1]]
    line = np.asarray(target, float) - np.asarray(ee0, float)
    l_norm = float(np.linalg.norm(line))
    u = line / l_norm if l_norm > 0.0 else np.zeros(3)
    out = np.empty((len(centres), 3))
    for i, c in enumerate(np.asarray(centres, dtype=float).reshape(-1, 3)):
        w = c - ee0
        a = cross3(line, w)
        scale = l_norm * float(np.linalg.norm(w))
        a_norm = float(np.linalg.norm(a))
        if scale > 0.0 and a_norm > COLLINEAR_SINE * scale:
            a = a / a_norm
        else:
            a = axes_s[0] - np.dot(axes_s[0], u) * u
            if np.linalg.norm(a) < 1e-3:
                world = np.eye(3)[int(np.argmin(np.abs(u)))]
                a = world - np.dot(world, u) * u
            a = a / np.linalg.norm(a)
        for ref in axes_s:
            s = float(np.dot(a, ref))
            if abs(s) > 1e-12:
                if s < 0.0:
                    a = -a
                break
        out[i] = a
    return out


@njit(cache=True)
def _ovf_rates(
    jac: np.ndarray,
    ee: np.ndarray,
    error: np.ndarray,
    dist: float,
    distance: np.ndarray,
    p_r: np.ndarray,
    p_d: np.ndarray,
    columns: np.ndarray,
    blocks: np.ndarray,
    gammas: np.ndarray,
    axes: np.ndarray,
    ee_columns: int,
    par: np.ndarray,
    theta_dot: np.ndarray,
    damp_cap: float,
    out: np.ndarray,
    work: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Eq. (32) with F_A (eq. 24) and the (F_R)_i (eqs. 25-31); see :meth:`OVFPlanner._field`.

    par: g_A1, g_A2, g_A3, g_v, d_a, g_P, d_0, g_w, g_h, d_v, g_R1, g_R2, g_R3, σ_ε, λ_max,
    then for the smooth end game r_s (0: the paper's end game), T_d, its σ_ε and λ_max.
    theta_dot: the current joint rates (n,) [rad/s] (read by the smooth end game only).
    work: scratch of :func:`~ovf_pin.planners._kernel.field_work`.
    """
    dim = ee.shape[0]
    n = out.shape[0]
    g_v, sig, lam = par[3], par[13], par[14]
    out[:] = 0.0
    parts = field_parts(work, dim, n)
    jd, f, eta, zeta, vhat = parts[0], parts[1], parts[2], parts[3], parts[4]
    if not _attraction_blocked(distance, blocks, par[4]):
        if par[15] > 0.0:  # the smooth end game
            _smooth_attractive_force(error, dist, par[0], par[1], par[2], par[15], f)
            if dist < par[15] and par[16] > 0.0:  # - K T_d w ẋ_ee, ẋ_ee = J_D θ̇
                k_d = par[16] * par[0] * (math.exp(-par[1] * par[15]) + par[2]) / par[15]
                k_d *= 1.0 - dist / par[15]  # w: zero at r_s, so F_A stays continuous
                k_d = min(k_d, damp_cap)
                jd_at(jac, ee, ee_columns, jd)
                for r in range(dim):
                    acc = 0.0
                    for c in range(n):
                        acc += jd[r, c] * theta_dot[c]
                    f[r] -= k_d * acc
            add_force_rates(jac, ee, ee_columns, g_v, f, par[17], par[18], parts, out)
        else:
            _attractive_force(error, dist, par[0], par[1], par[2], f)
            add_force_rates(jac, ee, ee_columns, g_v, f, sig, lam, parts, out)
    scale = _repulsive_gain(dist, par[10], par[11], par[12])  # eq. (31)
    if dist < par[15]:  # the smooth end game slows the repulsions as it slows F_A
        scale *= dist / par[15]
    for i in range(distance.shape[0]):
        u_i = _firas(distance[i], par[5], par[6])
        if u_i == 0.0:
            continue
        for r in range(dim):
            eta[r] = p_r[i, r] - p_d[i, r]
        e_norm = norm(eta)
        for r in range(dim):
            eta[r] = eta[r] / e_norm
        _perpendicular(eta, gammas[i], axes[i], zeta)
        _repulsive_direction(eta, zeta, distance[i], blocks[i], par[8], par[7], par[9], vhat)
        # J_Di of the joints that move P_r, eq. (32)
        add_force_rates(jac, p_r[i], columns[i], scale * u_i * g_v, vhat, sig, lam, parts, out)


# ---------------------------------------------------------------------- the planner
@njit(cache=True, inline="always")
def _damping_cap(ratio: float) -> float:  # pragma: no cover - compiled
    """The smooth end game's cap on K T_d w for g_u t_RK / λ_min(H*) = ratio.

    The arithmetic of ``cap`` in the tests' reference field (``tests/field_reference.py``;
    libm's pow, as Python's float ** int).
    """
    n_sub = 1 if ratio <= STIFF_RATIO else math.ceil(ratio)
    a = math.pow(1.0 - ratio / n_sub, float(n_sub))
    if not a > 0.0:
        return 0.0
    return a / (1.0 - a) if a < 1.0 else math.inf


@field_law
def ovf_law(
    s, j, jac, ee, target, error, dist, m_d, p_r, p_d, columns, best, pair_link, ends,
    centres_g, centers, rotations, halves, gammas, axes, v, nb, ee_columns, par, ratio,
    rec_ee, rec_dist, aux, out, work,
):  # fmt: skip  # pragma: no cover - compiled
    """OVF's field law (:mod:`~ovf_pin.planners.field_law`): eq. (32) with the OVF forces.

    Which obstacles block the segment P_ee -> P_T, then :func:`_ovf_rates` for the run's γ
    set and axes, with the smooth end game's damping capped for the stiffness ratio.
    """
    blocks = np.empty(m_d.shape[0], dtype=np.bool_)
    segment_blocks(ee[s], target[s], centers, rotations, halves, blocks)
    _ovf_rates(
        jac[s], ee[s], error, dist, m_d, p_r, p_d[s], columns, blocks, gammas[s], axes[s],
        ee_columns, par, v[s, nb:], _damping_cap(ratio), out, work,
    )  # fmt: skip
    return GO


class OVFPlanner(FieldPlanner):
    """Obstacle vector field planner (Rybus 2022, Algorithm 1), planar or spatial.

    ``plan(target)`` tries the γ sets of eq. (29) in order (or only ``options.gamma``) and
    returns the first that succeeds; ``extras["gamma"]`` is that set and
    ``extras["attempts"]`` the outcome of every set tried. When none succeeds the result
    carries the status and trajectory of the attempt that ended closest to the target.
    In 3D ``extras["axes"]`` lists the axes â_i of :func:`rotation_axes`.
    """

    name = "ovf"
    Options = OVFOptions
    law = ovf_law
    attitude_modes = ATTITUDE_MODES  # the field law's attitude task (_attitude.py)

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        m = len(self.scenario.field_obstacles)
        if self.options.gamma is not None and len(self.options.gamma) != m:
            raise PlanningInputError(
                f"option gamma has {len(self.options.gamma)} entries; the scenario has {m} "
                "obstacles"
            )
        o = self.options
        self._par = np.array(
            [
                o.g_A1,
                o.g_A2,
                o.g_A3,
                o.g_v,
                o.d_a,
                o.g_P,
                o.d_0,
                o.g_w,
                o.g_h,
                o.d_v,
                o.g_R1,
                o.g_R2,
                o.g_R3,
                o.damping_sigma,
                o.damping_lambda,
                o.end_radius if o.end_game == "smooth" else 0.0,
                o.end_damping,
                o.end_sigma,
                o.end_lambda,
            ],
            dtype=float,
        )

    def law_runs(self, target: np.ndarray) -> tuple[Sequence[tuple[int, ...]], np.ndarray]:
        """A target's runs: its γ sets in order (lazy), and the axes â_i (m, 3)."""
        return self._gamma_order(target), self.axes(target)

    def _gamma_order(self, target: np.ndarray) -> Sequence[tuple[int, ...]]:
        """The γ sets to try for a target, in order (lazy: produced as they are tried)."""
        if self.options.gamma is not None:
            return [self.options.gamma]
        limit = self.options.max_attempts
        if self.options.gamma_order == "geometric":
            sc = self.scenario
            start = sc.robot.ee_position(sc.initial.q)
            centers = [b.center for b in sc.field_obstacles]
            return geometric_gamma_order(None, start, target, centers, limit)
        return paper_gamma_order(len(self.scenario.field_obstacles), limit)

    def axes(self, target: np.ndarray) -> np.ndarray:
        """The axes â_i (m, 3) of :func:`rotation_axes` for a target (ẑ in the plane)."""
        sc = self.scenario
        m = len(sc.field_obstacles)
        if sc.robot.dim == 2:
            return np.tile(_Z, (m, 1))
        start = self.__dict__.get("_axes_start")
        if start is None:  # P_ee(0), the centres and the satellite's axes: fixed per scenario
            q0 = np.array(sc.initial.q, dtype=float)
            start = self._axes_start = (
                np.array(self._kernel.evaluate(q0).ee, dtype=float),
                np.array([b.center for b in sc.field_obstacles], dtype=float).reshape(m, 3),
                np.array(sc.robot.base_rotation(q0), dtype=float),
            )
        ee0, centres, rot = start
        return rotation_axes(ee0, np.asarray(target, float), centres, rot)

    def _pack(
        self,
        target: np.ndarray,
        runs: Sequence[Any],
        sets: Sequence[Sequence[int]],
        axes: np.ndarray,
    ) -> PlanResult:
        """The result of the runs of the first len(runs) γ sets, tried in order.

        The first success, else the run that ended closest to the target (the first of
        equals); ``attempts`` lists every run. The lock-step loop packs its runs here too.
        """
        attempts: list[Attempt] = []
        best: tuple[Any, Sequence[int]] | None = None
        success = None
        for run, gammas in zip(runs, sets, strict=False):
            attempts.append(
                Attempt(run.status, run.steps, run.final_distance, run.min_clearance, list(gammas))
            )
            if run.status is Status.SUCCESS and success is None:
                success = (run, gammas)
            if best is None or run.final_distance < best[0].final_distance:
                best = (run, gammas)
        return self._package(target, attempts, success, best, axes)

    def _package(
        self,
        target: np.ndarray,
        attempts: list[Attempt],
        success: tuple[Any, Sequence[int]] | None,
        best: tuple[Any, Sequence[int]],
        axes: np.ndarray,
    ) -> PlanResult:
        """The result of a target from its attempts: the first success, else the closest run."""
        more: dict[str, Any] = {}
        if self.scenario.robot.dim == 3:
            more["axes"] = axes.tolist()
        if success is not None:
            run, gammas = success
            return self._result(target, run, attempts, {"gamma": list(gammas), **more})
        run, gammas = best
        return self._result(
            target, run, attempts, {"gamma": None, "closest_gamma": list(gammas), **more}
        )
