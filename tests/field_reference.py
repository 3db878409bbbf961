"""The reference loop of the field planners: one run, step by step, in plain Python.

The package plans with the lock-step engine (:mod:`ovf_pin.planners._lockstep`), which calls
each planner's compiled field law. This is the loop the engine is checked against: the
paper's Algorithm 1 written out once per step (kinematics from
:class:`~ovf_pin.planners._kernel.FieldKernel`, the stopping rules in their order, the field
as a Python closure around the planner's rate function, the torque law and RK4 through
:func:`~ovf_pin.planners._field.advance`), with the stall test of APF and the certificate of
``certify_steps`` written again here, independently of the laws.

    reference_plan(planner, target)  # the PlanResult plan() must equal, bit for bit
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.geometry.certificate import ARC_MARGIN
from ovf_pin.planners._field import (
    MAX_SUBSTEPS,
    STIFF_RATIO,
    _inside,
    _Run,
    advance,
    collision_message,
    diverged_message,
    joint_limit_message,
    stiff_message,
    substep_split,
    substeps_note,
)
from ovf_pin.planners._kernel import Frame, field_work, norm
from ovf_pin.planners.apf import _apf_rates
from ovf_pin.planners.base import PlanResult, Status
from ovf_pin.planners.ovf import _Z, _ovf_rates


@dataclass
class StepContext:
    """What a field sees at one step (read-only by convention).

    Attributes:
        j: Step index (0 = initial state).
        frame: P_ee, J_D data and the closest approach to each enlarged obstacle.
        blocks: (m,) per obstacle, whether the segment P_ee -> P_T meets the enlarged obstacle.
        ee: P_ee (dim,) [m], world frame.
        error: P_T - P_ee (dim,) [m].
        distance: |P_T - P_ee| [m].
        v: Current velocity (nv,).
    """

    j: int
    frame: Frame
    blocks: np.ndarray
    ee: np.ndarray
    error: np.ndarray
    distance: float
    v: np.ndarray


#: A field: desired joint rates (n,) [rad/s] for a step, or (Status, message[, extras]) to stop.
Field = Callable[[StepContext], "np.ndarray | tuple"]


def run(planner: Any, target: np.ndarray, field: Field) -> _Run:
    """Integrate from the planner's initial state under ``field`` until a rule stops it."""
    sc = planner.scenario
    robot = sc.robot
    kernel = planner._kernel
    opts = planner.options
    nq, nv, nb, dim = robot.nq, robot.nv, robot.nb, robot.dim
    k_step = int(opts.k_step)
    ts = np.empty(k_step + 1)
    qs = np.empty((k_step + 1, nq))
    vs = np.empty((k_step + 1, nv))
    ees = np.empty((k_step + 1, dim))
    lower, upper = robot.lower_limits, robot.upper_limits
    nbq = robot.nbq
    eps, g_u, dt, max_rate = opts.epsilon, opts.g_u, opts.t_RK, opts.max_rate
    rate_cap = opts.rate_cap
    rest = opts.rest_tolerance()  # None: success on the distance alone (the paper)
    max_rate2 = max_rate * max_rate
    target = np.array(target, dtype=float)
    q = np.array(sc.initial.q, dtype=float)
    v = np.array(sc.initial.v, dtype=float)
    min_clear = math.inf
    status, message, extras = Status.MAX_STEPS, "", {}
    substeps = 1
    checker = sc.checker
    certify = bool(opts.certify_steps) and checker.n_obstacles > 0
    if certify:
        clear_a, witness_a = checker.clearance_and_witness(q)
    kernel.reset()  # a run depends on its own inputs only, not on the runs before it
    j = 0
    while True:
        frame = kernel.evaluate(q)
        ee = frame.ee
        ts[j], qs[j], vs[j], ees[j] = j * dt, q, v, ee
        step_min = float(frame.distance.min()) if kernel.m else math.inf
        if step_min < min_clear:
            min_clear = step_min
        if step_min <= 0.0:
            hit = int(frame.distance.argmin())
            status = Status.COLLISION
            message = collision_message(sc, frame.columns[hit], hit, j)
            break
        if frame.contact is not None:
            first, second, depth = frame.contact
            status = Status.COLLISION
            message = f"{first} touched {second} ({depth:.4f} m) at step {j}"
            break
        if not _inside(q, nbq, lower, upper):
            status = Status.JOINT_LIMIT
            message = joint_limit_message(robot, q, j)
            break
        error = target - ee
        dist = norm(error)
        if dist < eps and (rest is None or float(np.abs(v[nb:]).max()) <= rest):
            status = Status.SUCCESS
            message = f"reached the target within {dist:.2e} m in {j} steps"
            if rest is not None:
                message += f", at rest (|θ̇| <= {rest:g} rad/s)"
            break
        if j >= k_step:
            status = Status.MAX_STEPS
            message = f"{k_step} steps without reaching the target ({dist:.4f} m away)"
            if dist < eps:
                message += f"; within ε, but joint rates above rest_rate = {rest:g} rad/s"
            break
        blocks = kernel.blocks(ee, target)
        out = field(StepContext(j, frame, blocks, ee, error, dist, v))
        if isinstance(out, tuple):
            status, message = out[0], out[1]
            if len(out) > 2:
                extras.update(out[2])
            break
        top = float(np.abs(out).max())
        if rate_cap > 0.0 and top > rate_cap:  # FieldOptions.rate_cap
            out = out * (rate_cap / top)
        ratio = g_u * dt / frame.inertia_min
        n_sub = substep_split(ratio)  # the stiffness guard
        if n_sub > MAX_SUBSTEPS:
            status = Status.DIVERGED
            message = stiff_message(ratio, n_sub, j, g_u)
            break
        substeps = max(substeps, n_sub)
        q_next, v_next = advance(robot, q, v, out, g_u, dt, n_sub)
        # NaN fails both comparisons; a finite v keeps q finite.
        if not (float(v_next @ v_next) <= max_rate2 and math.isfinite(float(q_next.sum()))):
            status = Status.DIVERGED
            message = diverged_message(max_rate, j)
            break
        if certify:
            clear_b, witness_b = checker.clearance_and_witness(q_next)
            if clear_b > 0.0 and not checker.certifies(
                clear_a, witness_a, clear_b, witness_b, ARC_MARGIN
            ):
                status = Status.COLLISION
                message = (
                    f"the motion between steps {j} and {j + 1} is not certified clear: "
                    "a point may move farther than the clearances at both ends (it may "
                    "tunnel through an obstacle); lower t_RK"
                )
                break
            clear_a, witness_a = clear_b, witness_b
        q, v = q_next, v_next
        j += 1
    n_rec = j + 1
    final = float(np.linalg.norm(ees[n_rec - 1] - target))
    if substeps > 1:
        extras["substeps"] = substeps
        message += substeps_note(substeps)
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


def ovf_field(planner: Any, gammas: Sequence[int], axes: np.ndarray | None = None) -> Field:
    """The OVF joint-rate law (eqs. 24-32) for one γ set and the axes â_i (m, 3)."""
    n = planner.scenario.robot.n_joints
    m = len(planner.scenario.field_obstacles)
    g = np.array(gammas, dtype=float)
    a = np.tile(_Z, (m, 1)) if axes is None else np.asarray(axes, dtype=float)
    par = planner._par
    nb = planner.scenario.robot.nb
    gdt = planner.options.g_u * planner.options.t_RK
    work = field_work(planner.scenario.robot.dim, n)  # _ovf_rates' scratch, reused per step

    def cap(inertia_min: float) -> float:
        """Largest c = K T_d w that keeps the torque loop's factor non-negative."""
        r = gdt / inertia_min
        n_sub = 1 if r <= STIFF_RATIO else math.ceil(r)  # as the stiffness guard splits
        a = (1.0 - r / n_sub) ** n_sub
        if not a > 0.0:
            return 0.0
        return a / (1.0 - a) if a < 1.0 else math.inf

    def rates(ctx: StepContext) -> np.ndarray:
        frame = ctx.frame
        out = np.empty(n)
        _ovf_rates(
            frame.jac,
            ctx.ee,
            ctx.error,
            ctx.distance,
            frame.distance,
            frame.arm_point,
            frame.obstacle_point,
            frame.columns,
            ctx.blocks,
            g,
            a,
            frame.ee_columns,
            par,
            ctx.v[nb:],
            cap(frame.inertia_min),
            out,
            work,
        )
        return out

    return rates


def ovf_plan(planner: Any, target: np.ndarray) -> PlanResult:
    """OVF's γ sets in order, each a run of the reference loop, packed by the planner."""
    axes = planner.axes(target)
    sets = planner._gamma_order(target)
    runs = []
    for gammas in sets:
        one = run(planner, target, ovf_field(planner, gammas, axes))
        runs.append(one)
        if one.status is Status.SUCCESS and not planner.options.try_all:
            break
    return planner._pack(target, runs, sets, axes)


def apf_field(planner: Any) -> Field:
    """The APF joint-rate law with stall detection."""
    o = planner.options
    n = planner.scenario.robot.n_joints
    kernel = planner._kernel
    window = int(o.stall_window)
    par = planner._par
    work = field_work(planner.scenario.robot.dim, n)  # _apf_rates' scratch, reused per step
    distances: list[float] = []
    positions: list[np.ndarray] = []

    def rates(ctx: StepContext) -> np.ndarray | tuple[Status, str, dict]:
        distances.append(ctx.distance)
        positions.append(ctx.ee)
        if len(distances) > window:
            moved = norm(ctx.ee - positions[-1 - window])
            if (
                distances[-1 - window] - ctx.distance < o.stall_progress
                and moved < o.stall_progress
            ):
                return (
                    Status.LOCAL_MINIMUM,
                    f"stalled {ctx.distance:.4f} m from the target at step {ctx.j} "
                    f"(progress < {o.stall_progress:g} m over {window} steps)",
                    {"stall_point": ctx.ee.tolist()},
                )
        frame = ctx.frame
        p_g = np.array([kernel.centre(frame, int(g)) for g in frame.geometry]).reshape(
            frame.arm_point.shape
        )
        out = np.empty(n)
        _apf_rates(
            frame.jac,
            ctx.ee,
            ctx.error,
            ctx.distance,
            frame.arm_point,
            frame.obstacle_point,
            p_g,
            frame.columns,
            kernel.centers,
            kernel.rotations,
            kernel.halves,
            frame.ee_columns,
            par,
            out,
            work,
        )
        return out

    return rates

def apf_plan(planner: Any, target: np.ndarray) -> PlanResult:
    """APF's one run of the reference loop, packed by the planner."""
    return planner._pack(target, [run(planner, target, apf_field(planner))], [()], None)


def reference_plan(planner: Any, target: Any) -> PlanResult:
    """The reference loop's result for an OVF or APF planner and a target (no planning time)."""
    p_t = planner.check_target(target)
    pre = planner._precheck(p_t)
    if pre is not None:
        return planner._prechecked(p_t, pre, 0.0)
    if planner.name == "ovf":
        return ovf_plan(planner, p_t)
    if planner.name == "apf":
        return apf_plan(planner, p_t)
    raise ValueError(f"no reference loop for planner {planner.name!r}")
