"""The compiled passes of the lock-step engine (:mod:`ovf_pin.planners._lockstep`).

Per step, over all active slots of a batch: the selection of each obstacle's nearest pair
and its points (:func:`_select`, :func:`_gather`), the Jacobian algebra (:func:`_frames`),
the stopping rules, the planner's field law and the torques (:func:`_step_slots`), the
acceptance of the new states (:func:`_accept`, :func:`_commit_slots`), and the driver that
runs those steps in compiled code through the compiled batch's phases until a slot stops
(:func:`_advance`, :func:`_rk4_phases`). The RKMK4 stages between the Pinocchio calls are
the one-system step's, run per slot (``stage_first``, ``stage_next``, ``stage_last`` of
:mod:`ovf_pin.model._dynamics_kernel`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ovf_pin._native import phases
from ovf_pin.model._dynamics_kernel import stage_first as _stage_first
from ovf_pin.model._dynamics_kernel import stage_last as _stage_last
from ovf_pin.model._dynamics_kernel import stage_next as _stage_next
from ovf_pin.orientation import orientation_error
from ovf_pin.planners._attitude import (
    FREE,
    HOLD,
    TARGET,
    add_attitude_task,
    base_rotation_of,
    shaped_torque,
    torque_shape,
)
from ovf_pin.planners._field import MAX_SUBSTEPS, STIFF_RATIO, _inside
from ovf_pin.planners._kernel import (
    _frame_algebra,
    _project_points,
    add_orientation_task,
    field_work,
    frame_work,
    norm,
)
from ovf_pin.planners.field_law import GO, LAW_STOP

# Per-slot step codes of the compiled pass (what _step_slots decided for the slot); a field
# law's own stop codes are LAW_STOP and above.
(_GO, _HIT, _CONTACT, _LIMIT, _SUCCESS, _MAX, _STIFF, _SUBSTEP, _UNCERTIFIED,
 _ATTITUDE) = range(10)  # fmt: skip
assert _GO == GO and _ATTITUDE < LAW_STOP


# ---------------------------------------------------------------------- compiled passes
@njit(cache=True)
def _select(
    act: np.ndarray, dist_all: np.ndarray, first: np.ndarray, count: np.ndarray, best: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Per slot and obstacle, the field pair with the smallest distance (first strict min)."""
    for s in act:
        for i in range(first.shape[0]):
            k0 = first[i]
            b, bd = k0, math.inf
            for k in range(k0, k0 + count[i]):
                d = dist_all[s, k]
                if d < bd:
                    b, bd = k, d
            best[s, i] = b


@njit(cache=True)
def _gather(
    act: np.ndarray,
    best: np.ndarray,
    p1_all: np.ndarray,
    p2_all: np.ndarray,
    p1: np.ndarray,
    p_d: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The nearest points of the chosen pair per slot and obstacle (P_r on the arm, P_D)."""
    dim = p_d.shape[2]
    for s in act:
        for i in range(best.shape[1]):
            k = best[s, i]
            for r in range(3):
                p1[s, i, r] = p1_all[s, k, r]
            for r in range(dim):
                p_d[s, i, r] = p2_all[s, k, r]


@njit(cache=True)
def _frames(
    act: np.ndarray,
    jfull: np.ndarray,
    mass: np.ndarray,
    nb: int,
    rows: np.ndarray,
    jac: np.ndarray,
    inertia: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`_frame_algebra` per slot: jac[s] and λ_min(H*)."""
    work, iwork = frame_work(nb, mass.shape[1] - nb)
    for s in act:
        inertia[s] = _frame_algebra(jfull[s], mass[s], nb, rows, jac[s], work, iwork)


@njit(cache=True, inline="always")
def _cap_rates(out: np.ndarray, cap: float) -> None:  # pragma: no cover - compiled
    """Scale the commanded rates out (n,) [rad/s] in place so that max |out_i| <= cap."""
    top = 0.0
    for c in range(out.shape[0]):
        top = max(top, abs(out[c]))
    if top > cap:
        scale = cap / top
        for c in range(out.shape[0]):
            out[c] = out[c] * scale


@njit(cache=True)
def _step_slots(
    law: Any,
    act: np.ndarray,
    j: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    ee: np.ndarray,
    target: np.ndarray,
    dist_all: np.ndarray,
    best: np.ndarray,
    p1: np.ndarray,
    p_d: np.ndarray,
    pair_columns: np.ndarray,
    pair_link: np.ndarray,
    ends: np.ndarray,
    contact: np.ndarray,
    jac: np.ndarray,
    inertia: np.ndarray,
    gammas: np.ndarray,
    axes: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    centers: np.ndarray,
    rotations: np.ndarray,
    halves: np.ndarray,
    ipar: np.ndarray,
    fpar: np.ndarray,
    par: np.ndarray,
    rec_t: np.ndarray,
    rec_q: np.ndarray,
    rec_v: np.ndarray,
    rec_ee: np.ndarray,
    min_clear: np.ndarray,
    code: np.ndarray,
    aux: np.ndarray,
    rates: np.ndarray,
    tau: np.ndarray,
    pg_all: np.ndarray,
    rec_dist: np.ndarray,
    ee_rot: np.ndarray,
    r_local: np.ndarray,
    r_target: np.ndarray,
    r_att: np.ndarray,
    mass: np.ndarray,
    shape: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Record the state, apply the stopping rules and evaluate the field's torques, per slot.

    The order of the reference loop (``tests/field_reference.py``): record, obstacle contact,
    other contact, joint
    limits, success, k_step, then the planner's field law (:mod:`~ovf_pin.planners.
    field_law`: θ̇_cmd, or a stop code of its own), the stiffness guard and u (eq. 33).
    ipar: nbq, nb, k_step, ee_columns, m. fpar: ε, g_u, t_RK, rest_rate (-1: none). par:
    the planner's parameters. pg_all: (slots, pairs, 3) centres P_G of the pairs' arm
    objects (when the planner asks for them). rec_dist: (slots, k_step + 1), the law's.
    code[s] gets one of the _GO.._SUBSTEP codes or the law's, aux[s] the number its
    message needs. A pose target (ipar[5] = 1): ee_rot (slots, 3, 3) the end effector's
    joint rotation, r_local (3, 3) the frame's in that joint, r_target (3, 3) R_T; success
    also needs the orientation error below fpar[4] [rad], the law's rates get the orientation
    task (gain fpar[5], rate cap fpar[6]). The satellite attitude mode ipar[6]
    (:mod:`~ovf_pin.planners._attitude`; 0: free): r_att (3, 3) the attitude the task turns
    toward (gain fpar[7], rate cap fpar[8], damping fpar[9]); ``hold`` stops a slot whose
    satellite is more than fpar[10] [rad] from r_att (code _ATTITUDE, aux the angle),
    ``target`` also needs it within fpar[11] [rad] for success. fpar[12]: the cap on
    max |θ̇_cmd,i| [rad/s] (0: none; :attr:`~ovf_pin.planners._field.FieldOptions.rate_cap`),
    applied to the rates with their tasks. An attitude mode shapes the
    torque law by the zero-momentum joint inertia: u = g_u S (θ̇_cmd - θ̇) with
    S = shape[s] = H* / λ_min(H*) (n, n) from mass (slots, nv, nv)
    (:func:`~ovf_pin.planners._attitude.torque_shape`), so that the joint accelerations
    point along the rate error and rates commanded in the reaction null space stay there.
    """
    nbq, nb, k_step, ee_columns, m = ipar[0], ipar[1], ipar[2], ipar[3], ipar[4]
    eps, g_u, dt, rest = fpar[0], fpar[1], fpar[2], fpar[3]
    posed = ipar[5] == 1
    e_r = np.zeros(3)
    mode = ipar[6]
    e_b = np.zeros(3)
    r_b = np.empty((3, 3))
    dim = ee.shape[1]
    n = rates.shape[1]
    m_d = np.empty(m)
    cols = np.empty(m, dtype=np.int64)
    links = np.empty(m, dtype=np.int64)
    p_r = np.empty((m, dim))
    error = np.empty(dim)
    out = np.empty(n)
    work = field_work(dim, n)
    for s in act:
        js = j[s]
        rec_t[s, js] = js * dt
        rec_q[s, js] = q[s]
        rec_v[s, js] = v[s]
        rec_ee[s, js] = ee[s]
        step_min = math.inf
        hit = 0
        for i in range(m):
            b = best[s, i]
            m_d[i] = dist_all[s, b]
            cols[i] = pair_columns[b]
            links[i] = pair_link[b]
            if i == 0 or m_d[i] < step_min:  # numpy's min and (first) argmin
                step_min = m_d[i]
                hit = i
        if step_min < min_clear[s]:
            min_clear[s] = step_min
        if step_min <= 0.0:
            code[s] = _HIT
            aux[s] = hit
            continue
        if contact[s] >= 0:
            code[s] = _CONTACT
            continue
        if not _inside(q[s], nbq, lower, upper):
            code[s] = _LIMIT
            continue
        settled = True  # the attitude (``target``)
        if mode != FREE:
            base_rotation_of(q[s], nbq, r_b)
            turned = orientation_error(r_b, r_att, e_b)
            if mode == HOLD and turned > fpar[10]:
                code[s] = _ATTITUDE
                aux[s] = turned
                continue
            settled = mode != TARGET or turned < fpar[11]
        for r in range(dim):
            error[r] = target[s, r] - ee[s, r]
        dist = norm(error)
        aux[s] = dist
        aligned = True
        if posed:
            aligned = orientation_error(ee_rot[s] @ r_local, r_target, e_r) < fpar[4]
        if dist < eps and aligned and settled:
            at_rest = True
            if rest >= 0.0:  # FieldOptions.rest_rate: success also needs small joint rates
                top = 0.0
                for c in range(n):
                    top = max(top, abs(v[s, nb + c]))
                at_rest = top <= rest
            if at_rest:
                code[s] = _SUCCESS
                continue
        if js >= k_step:
            code[s] = _MAX
            continue
        _project_points(p1[s], links, ends[s], dim, p_r)
        ratio = g_u * dt / inertia[s]
        stop = law(
            s, js, jac, ee, target, error, dist, m_d, p_r, p_d, cols, best, pair_link, ends,
            pg_all, centers, rotations, halves, gammas, axes, v, nb, ee_columns, par, ratio,
            rec_ee, rec_dist, aux, out, work,
        )  # fmt: skip
        if stop != _GO:
            code[s] = stop
            continue
        if posed:
            add_orientation_task(jac[s], ee[s], ee_columns, e_r, fpar[5], fpar[6], out)
        if mode != FREE:
            add_attitude_task(
                jac[s], ee[s], ee_columns, posed, mode == HOLD, e_b, fpar[7], fpar[8], fpar[9],
                out,
            )  # fmt: skip
        if fpar[12] > 0.0:
            _cap_rates(out, fpar[12])
        for c in range(n):
            rates[s, c] = out[c]
        aux[s] = ratio
        if mode != FREE:  # the shaped torque law's S, for the step or its sub-steps
            torque_shape(mass[s], nb, inertia[s], shape[s])
        if ratio > STIFF_RATIO:
            code[s] = _STIFF if math.ceil(ratio) > MAX_SUBSTEPS else _SUBSTEP
            continue
        code[s] = _GO
        for c in range(nb):
            tau[s, c] = 0.0
        if mode == FREE:
            for c in range(n):
                tau[s, nb + c] = g_u * (out[c] - v[s, nb + c])
        else:
            shaped_torque(shape[s], g_u, out, v[s], nb, tau[s])


@njit(cache=True)
def _accept(
    act: np.ndarray,
    q_next: np.ndarray,
    v_next: np.ndarray,
    bad: np.ndarray,
    max_rate2: float,
    ok: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Whether each slot's new state is finite with |v|^2 <= max_rate^2."""
    for s in act:
        vv = 0.0
        for i in range(v_next.shape[1]):
            vv += v_next[s, i] * v_next[s, i]
        qs = 0.0
        for i in range(q_next.shape[1]):
            qs += q_next[s, i]
        ok[s] = (not bad[s]) and vv <= max_rate2 and math.isfinite(qs)


@njit(cache=True)
def _commit_slots(
    act: np.ndarray,
    ok: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    q_next: np.ndarray,
    v_next: np.ndarray,
    j: np.ndarray,
    code: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Accepted slots take their new state and go on; the others end as diverged (-1)."""
    for s in act:
        if ok[s]:
            q[s] = q_next[s]
            v[s] = v_next[s]
            j[s] += 1
            code[s] = _GO
        else:
            code[s] = -1


# ---------------------------------------------------------------------- the driver
@njit(cache=True)
def _advance(
    law: Any,
    fns: np.ndarray,
    batch: int,
    act: np.ndarray,
    max_steps: int,
    first: np.ndarray,
    count: np.ndarray,
    p1_all: np.ndarray,
    p2_all: np.ndarray,
    rows: np.ndarray,
    jfull: np.ndarray,
    mass: np.ndarray,
    step_args: tuple,
    rk: tuple,
    v_next: np.ndarray,
    q_next: np.ndarray,
    bad: np.ndarray,
    ok: np.ndarray,
    dt: float,
    max_rate2: float,
    substeps: np.ndarray,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Up to max_steps lock steps of the slots in act, in compiled code, through the batch.

    The steps of :meth:`LockstepField._step` with the compiled batch (``_native``): the frame
    phase, :func:`_select`, :func:`_gather`, :func:`_frames`, :func:`_step_slots`, then RK4
    for the slots that go on (the batch's aba / stage / integrate phases between
    :func:`_stage_first`, :func:`_stage_next`, :func:`_stage_last`), :func:`_accept` and
    :func:`_commit_slots`. A slot the stiffness guard splits takes its n sub-steps of
    t_RK / n here too, with u (eq. 33) renewed at each (:func:`~ovf_pin.planners._field.
    advance`). It returns after the first step that stopped a slot (code not _GO), which
    Python then handles, as it does after one ``_step``.

    law: the planner's field law. step_args: the arguments of :func:`_step_slots` after
    law and act. rk: the RKMK4 stages' arrays of :func:`_rk4_phases`. Returns (steps taken, 0),
    or (steps, 1) when a phase failed (the batch's ``last_error`` says why).
    """
    (j, q, v, ee, target, dist_all, best, p1, p_d, pair_columns, pair_link, ends, contact,
     jac, inertia, gammas, axes, lower, upper, centers, rotations, halves, ipar, fpar, par,
     rec_t, rec_q, rec_v, rec_ee, min_clear, code, aux, rates, tau, pg_all,
     rec_dist, ee_rot, r_local, r_target, r_att, mass, shape) = step_args  # fmt: skip
    nb = ipar[1]
    go = np.empty(act.shape[0], dtype=np.int64)
    one = np.empty(1, dtype=np.int64)
    g_u = fpar[1]
    n = rates.shape[1]
    for it in range(max_steps):
        if phases.call_phase(fns[phases.FRAMES], batch, act, 0) != 0:
            return it, 1
        _select(act, dist_all, first, count, best)
        _gather(act, best, p1_all, p2_all, p1, p_d)
        _frames(act, jfull, mass, nb, rows, jac, inertia)
        _step_slots(
            law, act, j, q, v, ee, target, dist_all, best, p1, p_d, pair_columns, pair_link, ends,
            contact, jac, inertia, gammas, axes, lower, upper, centers, rotations, halves,
            ipar, fpar, par, rec_t, rec_q, rec_v, rec_ee, min_clear, code, aux, rates, tau,
            pg_all, rec_dist, ee_rot, r_local, r_target, r_att, mass, shape,
        )  # fmt: skip
        n_go = 0
        for s in act:
            if code[s] == _GO:
                go[n_go] = s
                n_go += 1
            elif code[s] == _SUBSTEP:  # the stiffness guard: n sub-steps, as advance()
                n_sub = math.ceil(aux[s])
                substeps[s] = max(substeps[s], n_sub)
                h = dt / n_sub
                one[0] = s
                q0 = q[s].copy()
                v0 = v[s].copy()
                for _ in range(n_sub):
                    for c in range(nb):
                        tau[s, c] = 0.0
                    if ipar[6] == FREE:
                        for c in range(n):
                            tau[s, nb + c] = g_u * (rates[s, c] - v[s, nb + c])
                    else:
                        shaped_torque(shape[s], g_u, rates[s], v[s], nb, tau[s])
                    bad[s] = False
                    if _rk4_phases(fns, batch, one, nb, v, rk, v_next, bad, h) != 0:
                        return it, 1
                    if bad[s]:  # a singular RKMK solve: advance() gives (q, NaN)
                        q_next[s] = q0
                        v_next[s] = math.nan
                        break
                    q[s] = q_next[s]
                    v[s] = v_next[s]
                else:
                    q_next[s] = q[s]
                    v_next[s] = v[s]
                q[s] = q0
                v[s] = v0
                _accept(one, q_next, v_next, bad, max_rate2, ok)
                _commit_slots(one, ok, q, v, q_next, v_next, j, code)
        g = go[:n_go]
        if n_go:
            for s in g:
                bad[s] = False
            if _rk4_phases(fns, batch, g, nb, v, rk, v_next, bad, dt):
                return it, 1
            _accept(g, q_next, v_next, bad, max_rate2, ok)
            _commit_slots(g, ok, q, v, q_next, v_next, j, code)
        for s in act:
            if code[s] != _GO:
                return it + 1, 0
    return max_steps, 0


@njit(cache=True)
def _rk4_phases(
    fns: np.ndarray,
    batch: int,
    g: np.ndarray,
    nb: int,
    v: np.ndarray,
    rk: tuple,
    v_next: np.ndarray,
    bad: np.ndarray,
    dt: float,
) -> int:  # pragma: no cover - compiled
    """One RKMK4 step of length dt for the slots g (q_next, v_next), as :meth:`_rk4`.

    The batch's phases by address between the compiled stages; 1 if a phase failed. rk: the
    stages' arrays (a, k2, k3, o, vs, jr, dq) of the engine (:meth:`LockstepField._rk4`),
    a the four stage accelerations (slots, nv).
    """
    hh = 0.5 * dt
    a, k2, k3, o, vs, jr, dq = rk
    a0, a1, a2, a3 = a
    if phases.call_phase(fns[phases.ABA], batch, g, 0) != 0:
        return 1
    _stage_first(g, v, a0, hh, o, vs)
    if phases.call_phase(fns[phases.STAGE], batch, g, 1) != 0:
        return 1
    _stage_next(g, jr, nb, vs, v, a1, hh, k2, o, bad)
    if phases.call_phase(fns[phases.STAGE], batch, g, 2) != 0:
        return 1
    _stage_next(g, jr, nb, vs, v, a2, dt, k3, o, bad)
    if phases.call_phase(fns[phases.STAGE], batch, g, 3) != 0:
        return 1
    _stage_last(g, jr, nb, vs, v, k2, k3, a0, a1, a2, a3, dt, dq, v_next, bad)
    if phases.call_phase(fns[phases.INTEGRATE], batch, g, 0) != 0:
        return 1
    return 0
