"""The virtual-force planning loop shared by OVF and APF (Rybus 2022, Section 3.4).

At every step the planner's field gives the desired joint rates θ̇_des (eq. 32); the joint
torques u = g_u (θ̇_des - θ̇) (eq. 33) are held over t_RK while RK4 advances the full
free-floating dynamics (eq. 23). The loop stops on success (|P_ee - P_T| < ε), a link touching
an enlarged obstacle, a joint out of its range, a non-finite or exploding state, a stall
reported by the field, or after k_step steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.geometry import Proximity
from ovf_pin.model import Kinematics
from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
from ovf_pin.trajectory import Trajectory

__all__ = ["FieldOptions", "FieldPlanner", "StepContext", "pinv_small"]


@dataclass(frozen=True)
class FieldOptions(PlannerOptions):
    """Options of the joint-rate law, torque law and integration (Section 4.3 defaults).

    Attributes:
        g_v: Gain from virtual force to end-point velocity in eq. (32) [m/s per unit force].
        g_u: Torque gain of eq. (33) [N m s/rad].
        t_RK: RK4 step; the torque is held constant over it [s].
        k_step: Maximal number of RK4 steps per attempt.
        epsilon: Allowed final end-effector error ε [m].
        t_f: Time of motion the planned path is retimed to for output [s].
        max_rate: A velocity component above this ends the attempt as ``diverged``
            [rad/s or m/s].
    """

    g_v: float = 1.0
    g_u: float = 50.0
    t_RK: float = 0.001
    k_step: int = 2000
    epsilon: float = 0.002
    t_f: float = 20.0
    max_rate: float = 1.0e3

    def validate(self) -> None:
        """Positive gains, steps and tolerances."""
        self._positive("g_u", "t_RK", "k_step", "epsilon", "t_f", "max_rate")
        self._nonnegative("g_v")


def pinv_small(jac: np.ndarray) -> np.ndarray:
    """Moore-Penrose pseudo-inverse of a small (r, c) matrix, r <= 3.

    Closed forms through the Gram matrix when it is well conditioned (NumPy's SVD costs more
    in call overhead than the algebra); ``numpy.linalg.pinv`` otherwise, which matches
    Matlab's ``pinv`` tolerance max(r, c) eps |J|.
    """
    r, c = jac.shape
    small = jac.T @ jac if c <= r else jac @ jac.T  # Gram matrix (min(r, c), min(r, c))
    k = small.shape[0]
    if k == 1:
        g = small[0, 0]
        if g > 1e-20:
            return jac.T / g
    elif k == 2:
        a, b, cc, d = small[0, 0], small[0, 1], small[1, 0], small[1, 1]
        det = a * d - b * cc
        scale = (a + d) * (a + d)
        if scale > 0.0 and abs(det) > 1e-10 * scale:
            inv = np.array([[d, -b], [-cc, a]]) / det
            return inv @ jac.T if c <= r else jac.T @ inv
    return np.linalg.pinv(jac)


@dataclass
class StepContext:
    """What a field sees at one step (read-only by convention).

    Attributes:
        j: Step index (0 = initial state).
        kin: Kinematics of the current configuration.
        proximities: One per obstacle, against the enlarged obstacles.
        blocks: Per obstacle, whether the segment P_ee -> P_T meets the enlarged obstacle.
        ee: P_ee (dim,) [m].
        error: P_T - P_ee (dim,) [m].
        distance: |P_T - P_ee| [m].
        v: Current velocity (nv,).
    """

    j: int
    kin: Kinematics
    proximities: Sequence[Proximity]
    blocks: Sequence[bool]
    ee: np.ndarray
    error: np.ndarray
    distance: float
    v: np.ndarray


#: A field: desired joint rates (n,) [rad/s] for a step, or a (Status, message) to stop with.
Field = Callable[[StepContext], "np.ndarray | tuple[Status, str]"]


@dataclass
class _Run:
    status: Status
    message: str
    steps: int
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    ee: np.ndarray
    min_clearance: float
    final_distance: float
    extras: dict[str, Any]


class FieldPlanner(Planner):
    """Base of planners driven by virtual forces (OVF, APF)."""

    Options = FieldOptions

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        self.scenario.robot.check_q(self.scenario.initial.q)

    def _run(self, target: np.ndarray, field: Field) -> _Run:
        """Integrate from the initial state under ``field`` until a stopping rule fires."""
        sc = self.scenario
        robot, checker = sc.robot, sc.checker
        opts = self.options
        nq, nv, nb, dim = robot.nq, robot.nv, robot.nb, robot.dim
        k_step = int(opts.k_step)
        ts = np.empty(k_step + 1)
        qs = np.empty((k_step + 1, nq))
        vs = np.empty((k_step + 1, nv))
        ees = np.empty((k_step + 1, dim))
        boxes = checker.enlarged
        lower, upper = robot.lower_limits, robot.upper_limits
        eps, g_u, dt, max_rate = opts.epsilon, opts.g_u, opts.t_RK, opts.max_rate
        q = np.array(sc.initial.q, dtype=float)
        v = np.array(sc.initial.v, dtype=float)
        min_clear = math.inf
        status, message, extras = Status.MAX_STEPS, "", {}
        j = 0
        n_rec = 0
        while True:
            kin = robot.kinematics(q)
            ee = kin.points[-1]
            ts[j], qs[j], vs[j], ees[j] = j * dt, q, v, ee
            n_rec = j + 1
            prox = checker._proximities(q)
            for p in prox:
                if p.distance < min_clear:
                    min_clear = p.distance
            if min_clear <= 0.0:
                hit = min(prox, key=lambda p: p.distance)
                status = Status.COLLISION
                message = (
                    f"link {hit.where.link} touched enlarged obstacle "
                    f"{sc.obstacles[hit.obstacle].name or hit.obstacle} at step {j}"
                )
                break
            theta = q[robot.nbq :]
            if np.any(theta <= lower) or np.any(theta >= upper):
                bad = [
                    robot.joint_names[i]
                    for i in range(robot.n_joints)
                    if not lower[i] < theta[i] < upper[i]
                ]
                status = Status.JOINT_LIMIT
                message = f"joint(s) {bad} left their range at step {j}"
                break
            error = target - ee
            dist = float(math.sqrt(error @ error))
            if dist < eps:
                status = Status.SUCCESS
                message = f"reached the target within {dist:.2e} m in {j} steps"
                break
            if j >= k_step:
                status = Status.MAX_STEPS
                message = f"{k_step} steps without reaching the target ({dist:.4f} m away)"
                break
            blocks = [box._intersects_segment(ee, target) for box in boxes]
            out = field(StepContext(j, kin, prox, blocks, ee, error, dist, v))
            if isinstance(out, tuple):
                status, message = out[0], out[1]
                if len(out) > 2:
                    extras.update(out[2])
                break
            u = g_u * (out - v[nb:])
            q_next, v_next = robot.rk4_step(q, v, u, dt)
            if (
                not np.all(np.isfinite(q_next))
                or not np.all(np.isfinite(v_next))
                or np.max(np.abs(v_next)) > max_rate
            ):
                status = Status.DIVERGED
                message = f"integration blew up at step {j + 1} (|v| > {max_rate:g} or not finite)"
                break
            q, v = q_next, v_next
            j += 1
        final = float(np.linalg.norm(ees[n_rec - 1] - target))
        return _Run(
            status,
            message,
            n_rec - 1,
            ts[:n_rec].copy(),
            qs[:n_rec].copy(),
            vs[:n_rec].copy(),
            ees[:n_rec].copy(),
            min_clear,
            final,
            extras,
        )

    def _result(
        self,
        target: np.ndarray,
        run: _Run,
        attempts: list[Attempt] | None = None,
        extras: dict[str, Any] | None = None,
    ) -> PlanResult:
        """Package a run as a :class:`PlanResult` (planning time filled in by ``plan``)."""
        traj = Trajectory.from_states(self.scenario.robot, run.t, run.q, run.v, run.ee)
        more: dict[str, Any] = dict(extras or {})
        more.update(run.extras)
        if attempts is not None:
            more["attempts"] = [a.to_dict() for a in attempts]
            more["total_steps"] = int(sum(a.steps for a in attempts))
        return PlanResult(
            run.status,
            self.name,
            target,
            traj,
            0.0,
            run.steps,
            run.min_clearance,
            run.message,
            more,
        )


def check_planar(planner: Planner, what: str) -> None:
    """Raise if the scenario is not planar (the paper's fields are defined in the plane)."""
    if planner.scenario.robot.dim != 2:
        raise PlanningInputError(
            f"{what} is defined for planar systems (Rybus 2022 builds it in the XY plane); "
            "this scenario has a free_flyer base"
        )
