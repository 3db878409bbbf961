"""The artificial potential field (APF) baseline: Rybus (2022), Section 4.2, after ref. [25].

The target's attraction is eq. (24) without the switch to zero. Each obstacle repels the arm's
closest point P_r with a potential built on a superquadric that envelops the enlarged rectangle
(Volpe and Khosla, refs. [42], [45]):

    K(p) = ((|x| / A)^(2n) + (|y| / B)^(2n))^(1/(2n)) - 1,

with (x, y) the point in the obstacle frame, A = a 2^(1/(2n)), B = b 2^(1/(2n)) and (a, b) the
enlarged half sizes, so that the superellipse K = 0 passes through the rectangle's corners and
contains it. K is 0 on the envelope and grows outwards; the potential is

    U(K) = e^(-α K) / K - e^(-α K_0) / K_0   for 0 < K < K_0,   0 beyond,

and the force on P_r is g_R U(K) n̂ (its magnitude is the potential value, as OVF's eq. (31)
uses U). Its direction n̂ is not the local gradient but halfway between the unit vectors
P_D -> P_G (P_G the geometric centre of that link) and P_D -> P_r, which ref. [25] shows lowers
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

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._field import Field, FieldOptions, FieldPlanner, StepContext
from ovf_pin.planners._planar import pinv_apply
from ovf_pin.planners.base import PlanResult, Status
from ovf_pin.planners.ovf import attractive_force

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


def superquadric_k(p_local: Sequence[float], half: Sequence[float], exponent: float) -> float:
    """Superquadric pseudo-distance K of a point in the obstacle frame (0 on the envelope).

    Args:
        p_local: The point (2,) in the obstacle frame [m].
        half: Half sizes (a, b) of the (enlarged) rectangle [m].
        exponent: 2n.
    """
    scale = 2.0 ** (1.0 / exponent)
    x = abs(p_local[0]) / (half[0] * scale)
    y = abs(p_local[1]) / (half[1] * scale)
    big = max(x, y)
    if big == 0.0:
        return -1.0
    # Factor out the larger term to keep the power finite for large exponents.
    return big * ((x / big) ** exponent + (y / big) ** exponent) ** (1.0 / exponent) - 1.0


#: Smallest K used in the potential: inside the envelope (K <= 0, possible near the middle of
#: a face, outside the rectangle) the potential keeps its value at this K instead of vanishing.
K_MIN = 1.0e-3


def superquadric_potential(k: float, alpha: float, k_0: float) -> float:
    """U(K) = e^(-α K)/K - e^(-α K_0)/K_0 for K < K_0 (K clamped below at K_MIN), else 0."""
    if k >= k_0:
        return 0.0
    k = max(k, K_MIN)
    return math.exp(-alpha * k) / k - math.exp(-alpha * k_0) / k_0


def _unit(x: float, y: float) -> tuple[float, float]:
    n = math.sqrt(x * x + y * y)
    return (x / n, y / n) if n > 0.0 else (x, y)


def repulsion_direction(
    p_r: Sequence[float], p_d: Sequence[float], p_g: Sequence[float]
) -> tuple[float, float]:
    """Unit vector halfway between P_D -> P_G and P_D -> P_r (ref. [25]), planar (x, y)."""
    gx, gy = _unit(p_g[0] - p_d[0], p_g[1] - p_d[1])
    rx, ry = _unit(p_r[0] - p_d[0], p_r[1] - p_d[1])
    return _unit(gx + rx, gy + ry)


class APFPlanner(FieldPlanner):
    """Artificial potential field planner with superquadric obstacle potentials (planar)."""

    name = "apf"
    Options = APFOptions

    def _field(self) -> Field:
        """The APF joint-rate law with stall detection."""
        o = self.options
        n = self.scenario.robot.n_joints
        kernel = self._kernel
        window = int(o.stall_window)
        distances: list[float] = []
        positions: list[tuple[float, float]] = []

        def rates(ctx: StepContext) -> list[float] | tuple[Status, str, dict]:
            distances.append(ctx.distance)
            positions.append(ctx.ee)
            if len(distances) > window:
                old_x, old_y = positions[-1 - window]
                moved = math.hypot(ctx.ee[0] - old_x, ctx.ee[1] - old_y)
                if (
                    distances[-1 - window] - ctx.distance < o.stall_progress
                    and moved < o.stall_progress
                ):
                    return (
                        Status.LOCAL_MINIMUM,
                        f"stalled {ctx.distance:.4f} m from the target at step {ctx.j} "
                        f"(progress < {o.stall_progress:g} m over {window} steps)",
                        {"stall_point": list(ctx.ee)},
                    )
            frame = ctx.frame
            out = [0.0] * n
            fx, fy = attractive_force(ctx.error, False, o.g_A1, o.g_A2, o.g_A3)
            jx, jy = frame.jd(n - 1, *ctx.ee)
            for i, r in enumerate(pinv_apply(jx, jy, n, o.g_v * fx, o.g_v * fy)):
                out[i] += r
            for i_obs, a in enumerate(frame.approaches):
                _, rx, ry, dx, dy, link, _ = a
                k_val = superquadric_k(
                    kernel.to_local(i_obs, rx, ry), kernel.half_size(i_obs), o.sq_exponent
                )
                u_val = superquadric_potential(k_val, o.sq_alpha, o.sq_range)
                if u_val == 0.0:
                    continue
                (ax, ay), (bx, by) = frame.points[link], frame.points[link + 1]
                nx, ny = repulsion_direction((rx, ry), (dx, dy), (0.5 * (ax + bx), 0.5 * (ay + by)))
                f = o.g_R * u_val * o.g_v
                jx, jy = frame.jd(link, rx, ry)
                for i, r in enumerate(pinv_apply(jx, jy, link + 1, f * nx, f * ny)):
                    out[i] += r
            return out

        return rates

    def _plan(self, target: np.ndarray) -> PlanResult:
        run = self._run(target, self._field())
        return self._result(target, run, extras={"gamma": None})
