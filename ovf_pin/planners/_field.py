"""The virtual-force planning loop shared by OVF and APF (Rybus 2022, Section 3.4).

At every step the planner's field gives the desired joint rates θ̇_des (eq. 32); the joint
torques u = g_u (θ̇_des - θ̇) (eq. 33) are held over t_RK while RK4 advances the full
free-floating dynamics (eq. 23). The loop stops on success (|P_ee - P_T| < ε), a link touching
an enlarged obstacle, a joint out of its range, a non-finite or exploding state, a stall
reported by the field, or after k_step steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._planar import PlanarFrame, PlanarKernel
from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
from ovf_pin.trajectory import Trajectory

__all__ = ["FieldOptions", "FieldPlanner", "StepContext"]


@dataclass(frozen=True)
class FieldOptions(PlannerOptions):
    """Options of the attraction, joint-rate law, torque law, integration (Section 4.3).

    Attributes:
        g_A1: Attractive gain of eq. (24).
        g_A2: Attractive exponent rate of eq. (24) [1/m].
        g_A3: Attractive offset of eq. (24).
        g_v: Gain from virtual force to end-point velocity in eq. (32) [m/s per unit force].
        g_u: Torque gain of eq. (33) [N m s/rad].
        t_RK: RK4 step; the torque is held constant over it [s].
        k_step: Maximal number of RK4 steps per attempt.
        epsilon: Allowed final end-effector error ε [m].
        t_f: Time of motion the planned path is retimed to for output [s].
        max_rate: A velocity norm |v| above this ends the attempt as ``diverged``
            [rad/s, m/s].
    """

    g_A1: float = 10.0
    g_A2: float = 70.0
    g_A3: float = 1.0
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


@dataclass
class StepContext:
    """What a field sees at one step (read-only by convention), in floats (planar).

    Attributes:
        j: Step index (0 = initial state).
        frame: Points, J_D and the closest approach to each enlarged obstacle.
        blocks: Per obstacle, whether the segment P_ee -> P_T meets the enlarged obstacle.
        ee: P_ee (x, y) [m].
        error: P_T - P_ee (x, y) [m].
        distance: |P_T - P_ee| [m].
        v: Current velocity (nv,).
    """

    j: int
    frame: PlanarFrame
    blocks: list[bool]
    ee: tuple[float, float]
    error: tuple[float, float]
    distance: float
    v: np.ndarray


#: A field: desired joint rates (n,) [rad/s] for a step, or (Status, message[, extras]) to stop.
Field = Callable[[StepContext], "list[float] | tuple"]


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
        check_planar(self, f"the {self.name.upper()} virtual-force field")
        self._kernel = PlanarKernel(self.scenario)

    def _run(self, target: np.ndarray, field: Field) -> _Run:
        """Integrate from the initial state under ``field`` until a stopping rule fires."""
        sc = self.scenario
        robot = sc.robot
        kernel = self._kernel
        opts = self.options
        nq, nv, nb, n = robot.nq, robot.nv, robot.nb, robot.n_joints
        k_step = int(opts.k_step)
        ts = np.empty(k_step + 1)
        qs = np.empty((k_step + 1, nq))
        vs = np.empty((k_step + 1, nv))
        ees = np.empty((k_step + 1, 2))
        lower, upper = robot.lower_limits.tolist(), robot.upper_limits.tolist()
        nbq = robot.nbq
        eps, g_u, dt, max_rate = opts.epsilon, opts.g_u, opts.t_RK, opts.max_rate
        max_rate2 = max_rate * max_rate
        tx, ty = float(target[0]), float(target[1])
        q = np.array(sc.initial.q, dtype=float)
        v = np.array(sc.initial.v, dtype=float)
        min_clear = math.inf
        status, message, extras = Status.MAX_STEPS, "", {}
        j = 0
        while True:
            frame = kernel.evaluate(q)
            ex, ey = frame.points[-1]
            ts[j], qs[j], vs[j] = j * dt, q, v
            ees[j, 0], ees[j, 1] = ex, ey
            step_min = min((a[0] for a in frame.approaches), default=math.inf)
            if step_min < min_clear:
                min_clear = step_min
            if step_min <= 0.0:
                hit = min(range(len(frame.approaches)), key=lambda i: frame.approaches[i][0])
                status = Status.COLLISION
                message = (
                    f"link {frame.approaches[hit][5]} touched enlarged obstacle "
                    f"{sc.obstacles[hit].name or hit} at step {j}"
                )
                break
            theta = q[nbq:].tolist()
            bad = [robot.joint_names[i] for i in range(n) if not lower[i] < theta[i] < upper[i]]
            if bad:
                status = Status.JOINT_LIMIT
                message = f"joint(s) {bad} left their range at step {j}"
                break
            err_x, err_y = tx - ex, ty - ey
            dist = math.sqrt(err_x * err_x + err_y * err_y)
            if dist < eps:
                status = Status.SUCCESS
                message = f"reached the target within {dist:.2e} m in {j} steps"
                break
            if j >= k_step:
                status = Status.MAX_STEPS
                message = f"{k_step} steps without reaching the target ({dist:.4f} m away)"
                break
            blocks = kernel.blocks(ex, ey, tx, ty)
            out = field(StepContext(j, frame, blocks, (ex, ey), (err_x, err_y), dist, v))
            if isinstance(out, tuple):
                status, message = out[0], out[1]
                if len(out) > 2:
                    extras.update(out[2])
                break
            u = g_u * (np.array(out) - v[nb:])
            q_next, v_next = robot.rk4_step(q, v, u, dt)
            # NaN fails both comparisons; a finite v keeps q finite.
            if not (float(v_next @ v_next) <= max_rate2 and math.isfinite(float(q_next.sum()))):
                status = Status.DIVERGED
                message = (
                    f"integration blew up at step {j + 1} (|v| > {max_rate:g} or not finite); "
                    "if this happens at once, g_u is too stiff for t_RK on this arm: lower "
                    "g_u or t_RK"
                )
                break
            q, v = q_next, v_next
            j += 1
        n_rec = j + 1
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
