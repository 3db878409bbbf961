"""Lock-step field planners: many (target, γ set) runs advanced together, step by step.

An effectiveness map plans thousands of targets, and a failing OVF target tries all 2^m γ
sets. Planned one by one, every step pays Python's overhead around a few short Pinocchio and
Coal calls, and the machine spends most of its time between them. Here a batch of *slots*
(one run of the OVF or APF loop each: a target and, for OVF, one of its γ sets) advances
together:

* per step, each phase runs over all active slots in a row: ``computeJointJacobians`` and
  ``crba``, ``computeDistances`` and the reads of Coal's results; each RK4 stage's ``aba``,
  ``integrate`` and ``dIntegrate``;
* everything between those calls is one compiled pass over the batch
  (:mod:`ovf_pin.planners._lockstep_passes`): the Jacobian data, the closest approaches, the
  stopping rules, the field (OVF: eq. 32 with the obstacle vector field; APF: its stall test
  and superquadric repulsions), the torques (eq. 33) and the RKMK stages.

With the compiled batch of :mod:`ovf_pin._native` the phases are C++ calls that numba's
``_advance`` makes by address, step after step, until a slot stops; without it
(``engine = "bindings"``) :meth:`LockstepField._step` makes them through the Python
bindings, one step at a time. Both give the same numbers (tested).

The field itself is the planner's law (:mod:`ovf_pin.planners.field_law`), a compiled
function the passes call per slot: the engine knows no planner by name. Each slot has its
own Pinocchio data and Coal results, so a target's result does not depend on the batch it
ran in; ``tests/field_reference.py`` holds the step-by-step reference loop each result is
checked against, bit for bit. Where a slot needs what the batch does not do (the stiffness
guard's sub-steps) that slot takes the one-target code for that step. With
``certify_steps`` the swept motion of every step is certified after it (in Python, one
slot per planner call).

A slot that stops (success, collision, ...) hands its target its next run (OVF: γ set), or,
when the target is done (first success, or every run tried), takes the next target of the
queue. ``plan()`` of a field planner runs this loop with one slot.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin import _native
from ovf_pin._compile_time import Stopwatch
from ovf_pin._native import phases
from ovf_pin.geometry import reset_warm_start
from ovf_pin.geometry.certificate import ARC_MARGIN
from ovf_pin.model import _ARG1
from ovf_pin.orientation import orientation_error
from ovf_pin.planners._attitude import base_rotation_of, mode_code
from ovf_pin.planners._field import (
    _Run,
    advance,
    collision_message,
    diverged_message,
    joint_limit_message,
    stiff_message,
    substeps_note,
)
from ovf_pin.planners._lockstep_passes import (
    _ATTITUDE,
    _CONTACT,
    _GO,
    _HIT,
    _LIMIT,
    _MAX,
    _STIFF,
    _SUBSTEP,
    _SUCCESS,
    _UNCERTIFIED,
    _accept,
    _advance,
    _commit_slots,
    _frames,
    _gather,
    _select,
    _stage_first,
    _stage_last,
    _stage_next,
    _step_slots,
)
from ovf_pin.planners.base import PlanResult, Status
from ovf_pin.planners.field_law import LAW_STOP

__all__ = ["LockstepField", "auto_slots"]


def auto_slots(n_targets: int, m: int) -> int:
    """Slots of one batch: enough runs in a row to amortise the per-step overhead.

    Gains flatten beyond ~16-32 runs per step (the per-slot Pinocchio and Coal calls remain);
    more slots only cost memory (each holds a trajectory buffer of k_step + 1 states).

    Args:
        n_targets: Targets to plan.
        m: Obstacles (a target has 2^m γ sets).
    """
    return max(1, min(32, n_targets * (2**m)))


@dataclass
class _Target:
    """A target being planned: its γ sets and the runs finished so far, by set."""

    index: int
    point: np.ndarray
    sets: list[tuple[int, ...]]
    axes: np.ndarray
    finished: dict[int, _Run] = field(default_factory=dict)
    running: set[int] = field(default_factory=set)
    next_set: int = 0
    time_s: float = 0.0

    def outcome(self, try_all: bool) -> int | None:
        """How many sets the result is made of (the one-target planner's attempts), or None.

        Sets are tried in order and the first success ends the target (unless try_all):
        the result is known once every set up to the first success has finished.
        """
        k = 0
        while k in self.finished:
            if self.finished[k].status is Status.SUCCESS and not try_all:
                return k + 1
            k += 1
        return k if k == len(self.sets) else None


class LockstepField:
    """Plans many targets with one field planner, in lock step.

    Args:
        planner: The field planner (its scenario, options, kernel and law are used as
            they are).
        slots: Runs advanced together; ``None`` chooses (:func:`auto_slots`).
        compiled: Make the Pinocchio/Coal calls through the compiled batch where it is
            available (else through the Python bindings).

    Raises:
        PlanningInputError: From :meth:`plan_many` for a target of the wrong size.
    """

    def __init__(self, planner: Any, slots: int | None = None, compiled: bool = True):
        self.planner = planner
        self._slots = slots
        self._compiled = compiled
        self._certify = planner._certifies()
        self._cert: list[tuple[float, Any] | None] = []
        sc = planner.scenario
        kernel = planner._kernel
        self._robot = robot = sc.robot
        self._model = robot.model
        self._kernel = kernel
        checker = sc.checker
        self._gmodel = checker.geometry_model
        pairs = checker.obstacle_pairs
        self.m = m = len(pairs)
        flat = [p for row in pairs for p in row]
        self._flat = flat
        self._first = np.array(
            np.cumsum([0] + [len(r) for r in pairs])[:m], dtype=np.int64
        ).reshape(m)
        self._count = np.array([len(r) for r in pairs], dtype=np.int64).reshape(m)
        self._pair_columns = np.array(
            [c for row in kernel._columns for c in row], dtype=np.int64
        ).reshape(len(flat))
        self._pair_link = np.array(
            [k for row in kernel._seg_link for k in row], dtype=np.int64
        ).reshape(len(flat))
        self._segments = bool((self._pair_link >= 0).any())
        o = planner.options
        self._law = planner.law
        self._centres = bool(planner.law_centres)
        r_target = planner.target_rotation
        self._posed = r_target is not None
        self._ipar = np.array(
            [
                robot.nbq,
                robot.nb,
                int(o.k_step),
                kernel.ee_columns,
                m,
                int(self._posed),
                mode_code(o.attitude),
            ],
            np.int64,
        )
        rest = o.rest_tolerance()
        self._rest = rest
        self._fpar = np.array(
            [
                o.epsilon, o.g_u, o.t_RK, -1.0 if rest is None else rest,
                o.orientation_tolerance, o.orientation_gain, o.orientation_rate,
                o.attitude_gain, o.attitude_rate, o.attitude_damping,
                math.radians(o.attitude_limit_deg), math.radians(o.attitude_tolerance_deg),
                o.rate_cap,
            ],
            float,
        )  # fmt: skip
        self._r_local = np.ascontiguousarray(robot._ee_rotation_local, dtype=float)
        self._r_target = np.ascontiguousarray(
            np.eye(3) if r_target is None else r_target, dtype=float
        )
        r_att = planner.attitude_reference
        self._r_att = np.ascontiguousarray(np.eye(3) if r_att is None else r_att, dtype=float)
        # APF's P_G per pair: the arm object's joint and its centre in that joint's frame.
        objects = [g for row in kernel._arm_objects for g in row]
        geoms = self._gmodel.geometryObjects
        self._centre_joint = [int(geoms[g].parentJoint) for g in objects]
        self._centre_local = np.array(
            [kernel._centre_local[g] for g in objects], dtype=float
        ).reshape(len(flat), 3)
        self._alloc = 0

    # ------------------------------------------------------------------ buffers
    def _allocate(self, slots: int) -> None:
        robot, model, kernel = self._robot, self._model, self._kernel
        nq, nv, n, dim, m = robot.nq, robot.nv, robot.n_joints, robot.dim, self.m
        k1 = int(self.planner.options.k_step) + 1
        checker = self.planner.scenario.checker
        self._data = [model.createData() for _ in range(slots)]
        self._cdata = [model.createData() for _ in range(slots)]
        self._gdata = [checker.geometry_data("all") for _ in range(slots)]
        results = [list(g.distanceResults) for g in self._gdata]
        self._res = [[res[p] for p in self._flat] for res in results]
        other = kernel.other_pairs
        self._res_other = [[(res[p], a, b) for p, a, b in other] for res in results]
        self._oMi = [d.oMi for d in self._data]
        r = kernel._rows.shape[0]
        z = np.zeros
        self.q, self.v = z((slots, nq)), z((slots, nv))
        self.j = z(slots, dtype=np.int64)
        self.target = z((slots, dim))
        self.jfull, self.mass = z((slots, 6, nv)), z((slots, nv, nv))
        self.jac = z((slots, 2, r, n))
        self.inertia, self.ee = z(slots), z((slots, dim))
        self.dist_all = z((slots, len(self._flat)))
        self.best = z((slots, m), dtype=np.int64)
        self.p1, self.p_d = z((slots, m, 3)), z((slots, m, dim))
        self.ends = z((slots, n + 1, dim))
        self.contact = np.full(slots, -1, dtype=np.int64)
        self.gammas, self.axes = z((slots, m)), z((slots, m, 3))
        self.rec_t, self.rec_q = z((slots, k1)), z((slots, k1, nq))
        self.rec_v, self.rec_ee = z((slots, k1, nv)), z((slots, k1, dim))
        self.rec_dist = z((slots, k1))
        self.pg_all = z((slots, len(self._flat), 3))
        self.ee_rot = z((slots, 3, 3))
        self.shape = np.zeros((slots, n, n))
        self.min_clear = np.full(slots, math.inf)
        self.code = z(slots, dtype=np.int64)
        self.aux = z(slots)
        self.rates, self.tau = z((slots, n)), z((slots, nv))
        self.a = [z((slots, nv)) for _ in range(4)]
        self.k2, self.k3 = z((slots, nv)), z((slots, nv))
        self.o, self.vs = z((slots, nv)), z((slots, nv))
        self.qs, self.jr = z((slots, nq)), z((slots, nv, nv))
        self.dq, self.v_next, self.q_next = z((slots, nv)), z((slots, nv)), z((slots, nq))
        self.bad = np.zeros(slots, dtype=np.bool_)
        self.ok = np.zeros(slots, dtype=np.bool_)
        self.substeps = np.ones(slots, dtype=np.int64)  # the stiffness guard's largest split
        # Row views per slot, made once: the per-slot loops index lists, not arrays.
        self._row = {
            name: list(getattr(self, name))
            for name in (
                "q", "v", "tau", "qs", "o", "vs", "dq", "q_next", "jr", "mass", "jfull", "ee",
                "ends", "dist_all", "p1", "p_d",
            )
        }  # fmt: skip
        self._row_a = [list(a) for a in self.a]
        self._alloc = slots
        planner = self.planner
        self._step_args = (
            self.j,
            self.q,
            self.v,
            self.ee,
            self.target,
            self.dist_all,
            self.best,
            self.p1,
            self.p_d,
            self._pair_columns,
            self._pair_link,
            self.ends,
            self.contact,
            self.jac,
            self.inertia,
            self.gammas,
            self.axes,
            robot.lower_limits,
            robot.upper_limits,
            kernel.centers,
            kernel.rotations,
            kernel.halves,
            self._ipar,
            self._fpar,
            planner._par,
            self.rec_t,
            self.rec_q,
            self.rec_v,
            self.rec_ee,
            self.min_clear,
            self.code,
            self.aux,
            self.rates,
            self.tau,
            self.pg_all,
            self.rec_dist,
            self.ee_rot,
            self._r_local,
            self._r_target,
            self._r_att,
            self.mass,
            self.shape,
        )  # fmt: skip: the arguments of _step_slots after law and act, in its order
        self._batch = None
        self._cert = [None] * slots
        native = _native.load() if self._compiled else None
        if native is not None:  # the same Pinocchio/Coal calls, one call per phase
            self.p1_all = z((slots, len(self._flat), 3))
            self.p2_all = z((slots, len(self._flat), 3))
            self._batch = native.Batch(
                model,
                self._data,
                self._gmodel,
                self._gdata,
                robot._data,
                self._flat,
                [p for p, _, _ in other],
                int(kernel._ee_joint),
                np.ascontiguousarray(kernel._ee_local, dtype=float).reshape(3),
                list(kernel._joint_ids) if self._segments else [],
                dim,
            )
            centres = self._centres and not bool((self._pair_link >= 0).all())
            if centres:  # P_G of real-geometry arm objects from the batch's frame phase
                self._batch.set_centres(self._centre_joint, self._centre_local)
            self._batch.bind(self._bound_arrays(centres))
            self._fns = phases.addresses(native)

    def _bound_arrays(self, centres: bool) -> dict[str, np.ndarray]:
        """The buffers the compiled batch's phases read and write (``Batch.bind``).

        centres: whether the frame phase also writes P_G ("pg_all", APF on real geometry).
        """
        arrays = {
            "q": self.q, "v": self.v, "tau": self.tau, "mass": self.mass,
            "jfull": self.jfull, "ee": self.ee, "ends": self.ends,
            "dist_all": self.dist_all, "p1_all": self.p1_all, "p2_all": self.p2_all,
            "contact": self.contact, "a0": self.a[0], "a1": self.a[1], "a2": self.a[2],
            "a3": self.a[3], "o": self.o, "vs": self.vs, "qs": self.qs, "jr": self.jr,
            "dq": self.dq, "q_next": self.q_next, "bad": self.bad,
        }  # fmt: skip
        if centres:
            arrays["pg_all"] = self.pg_all
        if self._posed:
            arrays["ee_rot"] = self.ee_rot
        return arrays

    # ------------------------------------------------------------------ planning
    def plan_many(self, targets: Any) -> list[PlanResult]:
        """Plan every target; results in the order of ``targets``.

        Each result equals ``planner.plan(target)``'s but for ``planning_time_s``: a step's
        wall time is shared equally by the runs that took it, so a target's time is its
        share of the batch.

        Args:
            targets: (k, dim) targets P_T [m], world frame.
        """
        planner = self.planner
        points = [planner.check_target(t) for t in targets]
        todo: list[_Target] = []
        results: list[PlanResult | None] = [None] * len(points)
        for index, p_t in enumerate(points):
            watch = Stopwatch()
            pre = planner._precheck(p_t)
            if pre is not None:
                results[index] = planner._prechecked(p_t, pre, watch.start)
                continue
            entry = self._target(index, p_t)
            entry.time_s = watch.work_s
            todo.append(entry)
        return self._solve(todo, results)

    def plan_checked(self, target: np.ndarray) -> PlanResult:
        """``planner.plan``'s result for a target it has checked and prechecked (one slot)."""
        return self._solve([self._target(0, target)], [None])[0]

    def _target(self, index: int, point: np.ndarray) -> _Target:
        """A target's runs, in order, and the axes â_i (:meth:`FieldPlanner.law_runs`)."""
        sets, axes = self.planner.law_runs(point)
        return _Target(index, point, sets, axes)

    def _solve(self, todo: list[_Target], results: list[PlanResult | None]) -> list[PlanResult]:
        """Plan the targets of todo in lock step; their results go to results[entry.index]."""
        planner = self.planner
        slots = self._slots or auto_slots(len(todo), self.m)
        slots = max(1, min(slots, sum(len(e.sets) for e in todo)))
        if todo and self._alloc != slots:
            self._allocate(slots)
        owner: list[_Target | None] = [None] * slots
        set_of = [0] * slots  # the γ set (index into its target's sets) a slot runs
        try_all = bool(getattr(planner.options, "try_all", False))
        # A free slot goes to an active target with nothing running, else to a new target,
        # else (no new targets left) to the next set of an active target, ahead of its turn:
        # a failing target then tries its sets side by side instead of one after the other.
        # Results are those of trying the sets in order: the result of a target is taken
        # when every set up to its first success has finished; runs beyond it are dropped.
        active: list[_Target] = []
        queue: deque[_Target] = deque(todo)

        def launch(s: int, entry: _Target) -> None:
            k = entry.next_set
            entry.next_set += 1
            entry.running.add(k)
            set_of[s] = k
            owner[s] = entry
            self._start(s, entry, entry.sets[k])

        def pick() -> _Target | None:
            for entry in active:
                if not entry.running and entry.next_set < len(entry.sets):
                    return entry
            if queue:
                entry = queue.popleft()
                active.append(entry)
                return entry
            ahead = [e for e in active if e.next_set < len(e.sets)]
            return min(ahead, key=lambda e: len(e.running)) if ahead else None

        def fill() -> None:
            for s in range(slots):
                if owner[s] is None:
                    entry = pick()
                    if entry is None:
                        return
                    launch(s, entry)

        fill()
        while True:
            act = np.array([s for s in range(slots) if owner[s] is not None], dtype=np.int64)
            if act.size == 0:
                break
            watch = Stopwatch()
            if self._batch is None:
                self._step(act)
            else:  # compiled code steps until a slot stops or needs sub-steps
                self._drive(act, 1 if self._certify else None)
            if self._certify:
                self._certify_steps(act)
            share = watch.work_s / act.size  # compilation is not a target's planning time
            for s in act.tolist():
                entry = owner[s]
                if entry is None:  # freed this step: its target's result was taken
                    continue
                entry.time_s += share
                if self.code[s] == _GO:
                    continue
                k = set_of[s]
                entry.finished[k] = self._finish(s, entry.point)
                entry.running.discard(k)
                owner[s] = None
                used = entry.outcome(try_all)
                if used is None:
                    continue
                results[entry.index] = self._close_target(entry, used)
                active.remove(entry)
                for other in range(slots):  # drop the runs ahead of the result
                    if owner[other] is entry:
                        owner[other] = None
            fill()
        return results

    def _start(self, s: int, entry: _Target, gamma: tuple[int, ...]) -> None:
        sc = self.planner.scenario
        self.q[s] = np.asarray(sc.initial.q, dtype=float)
        self.v[s] = np.asarray(sc.initial.v, dtype=float)
        self.j[s] = 0
        self.target[s] = entry.point
        if gamma:  # a run of one γ set (OVF); the others have none
            self.gammas[s] = np.asarray(gamma, dtype=float)
        self.axes[s] = entry.axes
        self.min_clear[s] = math.inf
        self.substeps[s] = 1
        reset_warm_start(self._gdata[s])  # as the reference loop: the run starts cold
        if self._certify:  # the clearance and witness of the step's start
            self._cert[s] = self.planner.scenario.checker.clearance_and_witness(self.q[s])

    def _close_target(self, entry: _Target, used: int) -> PlanResult:
        """The result from the runs of the first ``used`` sets, packed by the planner."""
        runs = [entry.finished[k] for k in range(used)]
        result = self.planner._pack(entry.point, runs, entry.sets, entry.axes)
        return dataclasses.replace(result, planning_time_s=entry.time_s)

    # ------------------------------------------------------------------ one step
    def _step(self, act: np.ndarray) -> None:
        """One t_RK of every active slot (act: slot indices), through the Python bindings.

        The loop without the compiled batch; with it, :meth:`_drive` takes the same steps.
        """
        self._kinematics(act)
        self._field_step(act)

    def _drive(self, act: np.ndarray, max_steps: int | None = None) -> int:
        """Steps of the slots in act by :func:`_advance`, until one stops; returns the steps.

        The same steps as :meth:`_step` repeated (tested), in compiled code that calls the
        batch's phases by address: Python runs once per stop, not once per step. max_steps:
        at most that many (``benchmarks/lockstep_phases.py`` records states step by step).
        """
        o = self.planner.options
        most = int(o.k_step) + 1 if max_steps is None else int(max_steps)
        steps, failed = _advance(
            self._law, self._fns, self._batch.address, act, most, self._first, self._count,
            self.p1_all, self.p2_all, self._kernel._rows, self.jfull, self.mass,
            self._step_args, (tuple(self.a), self.k2, self.k3, self.o, self.vs, self.jr, self.dq),
            self.v_next, self.q_next, self.bad, self.ok, float(o.t_RK), float(o.max_rate) ** 2,
            self.substeps,
        )  # fmt: skip
        if failed:
            raise RuntimeError(f"the native lock-step batch failed: {self._batch.last_error}")
        return int(steps)

    def _native_frames(self, act: np.ndarray) -> None:
        """What :meth:`_kinematics` computes, with the compiled batch.

        :func:`_advance`'s frame phase, then :func:`_select` and :func:`_gather` (compared
        bit for bit with :meth:`_kinematics` in ``tests/test_native.py``).
        """
        self._batch.frames(act)
        _select(act, self.dist_all, self._first, self._count, self.best)
        _gather(act, self.best, self.p1_all, self.p2_all, self.p1, self.p_d)

    def _kinematics(self, act: np.ndarray) -> None:
        """Jacobians, CRBA, distances and nearest points per slot, through the bindings."""
        model, gmodel, kernel = self._model, self._gmodel, self._kernel
        robot = self._robot
        dim = robot.dim
        row = self._row
        idx = act.tolist()
        q, data, cdata, gdata = row["q"], self._data, self._cdata, self._gdata
        cjj, crba, dists = pin.computeJointJacobians, pin.crba, pin.computeDistances
        for s in idx:
            cjj(model, data[s], q[s])
        mass, jfull, ee = row["mass"], row["jfull"], row["ee"]
        ee_joint, ee_local = kernel._ee_joint, kernel._ee_local
        for s in idx:
            mass[s][:] = crba(model, data[s], q[s])
            jfull[s][:] = data[s].J
            ee[s][:] = self._oMi[s][ee_joint].act(ee_local)[:dim]
        if self._posed:
            for s in idx:
                self.ee_rot[s] = self._oMi[s][ee_joint].rotation
        if self._segments:
            ends, ids = row["ends"], kernel._joint_ids
            for s in idx:
                oMi, e = self._oMi[s], ends[s]
                for k, jid in enumerate(ids):
                    e[k] = oMi[jid].translation[:dim]
                e[-1] = ee[s]
        for s in idx:
            dists(model, cdata[s], gmodel, gdata[s], q[s])
        dist_all, p1, p_d, contact = row["dist_all"], row["p1"], row["p_d"], self.contact
        for s in idx:
            d = dist_all[s]
            for k, r in enumerate(self._res[s]):
                d[k] = r.min_distance
            contact[s] = -1
            for c, (r, _, _) in enumerate(self._res_other[s]):
                if r.min_distance <= 0.0:
                    contact[s] = c
                    break
        best = self.best
        _select(act, self.dist_all, self._first, self._count, best)
        chosen = best[act].tolist()
        for s, picks in zip(idx, chosen, strict=True):
            res, a, b = self._res[s], p1[s], p_d[s]
            for i, k in enumerate(picks):
                r = res[k]
                a[i] = r.getNearestPoint1()
                b[i] = r.getNearestPoint2()[:dim]
        if self._centres:  # P_G of every pair's arm object (read for pairs not on segments)
            pg, joints, local = self.pg_all, self._centre_joint, self._centre_local
            for s in idx:
                oMi = self._oMi[s]
                for k, jid in enumerate(joints):
                    pg[s, k] = oMi[jid].act(local[k])

    def _field_step(self, act: np.ndarray) -> None:
        """The compiled pass (stopping rules, field, torques), then RK4 or sub-steps."""
        kernel = self._kernel
        _frames(act, self.jfull, self.mass, self._robot.nb, kernel._rows, self.jac, self.inertia)
        _step_slots(self._law, act, *self._step_args)
        go = act[self.code[act] == _GO]
        sub = act[self.code[act] == _SUBSTEP]
        if go.size:
            self._rk4(go)
        if sub.size:
            self._substep(sub)

    def _substep(self, sub: np.ndarray) -> None:
        """The stiffness guard's sub-steps: these slots take the one-target code this step."""
        robot, o, q = self._robot, self.planner.options, self.q
        for s in sub:
            n_sub = math.ceil(self.aux[s])
            self.substeps[s] = max(self.substeps[s], n_sub)
            shape = None if o.attitude == "free" else self.shape[s]
            q_next, v_next = advance(
                robot, q[s], self.v[s], self.rates[s], o.g_u, o.t_RK, n_sub, shape
            )
            self.q_next[s], self.v_next[s] = q_next, v_next
            self.bad[s] = False
        _accept(sub, self.q_next, self.v_next, self.bad, o.max_rate**2, self.ok)
        self._commit(sub)

    def _rk4(self, act: np.ndarray) -> None:
        """:func:`~ovf_pin.planners._kernel.rk4_step` for every slot in act."""
        robot, model = self._robot, self._model
        data, nb = robot._data, robot.nb
        dt = float(self.planner.options.t_RK)
        hh = 0.5 * dt
        row = self._row
        idx = act.tolist()
        q, tau, qs, jr, o, vs = row["q"], row["tau"], row["qs"], row["jr"], row["o"], row["vs"]
        v = row["v"]
        a1, a2, a3, a4 = self._row_a
        aba, integ, dint = pin.aba, pin.integrate, pin.dIntegrate
        bad = self.bad
        bad[act] = False
        for s in idx:
            a1[s][:] = aba(model, data, q[s], v[s], tau[s])
        _stage_first(act, self.v, self.a[0], hh, self.o, self.vs)

        def stage_inputs(a_out: Any) -> None:
            """Per slot: the stage's configuration, its accelerations into a_out, Jr(Ω)."""
            for s in idx:
                qs[s][:] = integ(model, q[s], o[s])
            for s in idx:
                a_out[s][:] = aba(model, data, qs[s], vs[s], tau[s])
            for s in idx:
                jr[s][:] = dint(model, q[s], o[s], _ARG1)

        for a_out, stage, k_out, h in ((a2, 1, self.k2, hh), (a3, 2, self.k3, dt)):
            stage_inputs(a_out)
            _stage_next(act, self.jr, nb, self.vs, self.v, self.a[stage], h, k_out, self.o, bad)
        stage_inputs(a4)
        _stage_last(
            act, self.jr, nb, self.vs, self.v, self.k2, self.k3, *self.a, dt, self.dq,
            self.v_next, bad,
        )  # fmt: skip
        q_next, dq = row["q_next"], row["dq"]
        bad_list = bad.tolist()
        for s in idx:
            q_next[s][:] = q[s] if bad_list[s] else integ(model, q[s], dq[s])
        _accept(
            act, self.q_next, self.v_next, bad, float(self.planner.options.max_rate) ** 2, self.ok
        )
        self._commit(act)

    def _certify_steps(self, act: np.ndarray) -> None:
        """``certify_steps``: each accepted step's swept motion, or the run stops before it.

        The bound on how far any point of any checked body moved over the step must stay
        below the clearances at both ends (:meth:`CollisionChecker.certifies
        <ovf_pin.geometry.CollisionChecker.certifies>`); a step that ends in contact is left
        to the next step's contact rule.
        """
        checker = self.planner.scenario.checker
        for s in act.tolist():
            if self.code[s] != _GO:
                continue
            clear_b, witness_b = checker.clearance_and_witness(self.q[s])
            start = self._cert[s]
            assert start is not None
            if clear_b > 0.0 and not checker.certifies(*start, clear_b, witness_b, ARC_MARGIN):
                self.j[s] -= 1  # the run ends at the step's start
                self.code[s] = _UNCERTIFIED
                continue
            self._cert[s] = (clear_b, witness_b)

    def _commit(self, act: np.ndarray) -> None:
        """Take the new states of the slots whose step was accepted; others diverged."""
        _commit_slots(act, self.ok, self.q, self.v, self.q_next, self.v_next, self.j, self.code)

    # ------------------------------------------------------------------ a stopped run
    def _finish(self, s: int, target: np.ndarray) -> _Run | None:
        """The :class:`_Run` of slot s after a step that stopped it (None: not stopped)."""
        code = int(self.code[s])
        if code == _GO:
            return None
        sc, robot = self.planner.scenario, self._robot
        o = self.planner.options
        j = int(self.j[s])
        extras: dict[str, Any] = {}
        angle = None  # a pose target: the orientation error at the last state [deg]
        if self._posed:
            r_ee = self._robot.ee_rotation(self.rec_q[s, j])
            angle = math.degrees(orientation_error(r_ee, self._r_target, np.empty(3)))
        mode = o.attitude
        attitude = None  # the satellite's angle from the attitude reference [deg]
        if mode != "free":
            r_b = np.empty((3, 3))
            base_rotation_of(self.rec_q[s, j], robot.nbq, r_b)
            attitude = math.degrees(orientation_error(r_b, self._r_att, np.empty(3)))
        if code == _HIT:
            hit = int(self.aux[s])
            cols = int(self._pair_columns[self.best[s, hit]])
            status, message = Status.COLLISION, collision_message(sc, cols, hit, j)
        elif code == _CONTACT:
            r, first, second = self._res_other[s][int(self.contact[s])]
            status = Status.COLLISION
            message = f"{first} touched {second} ({float(r.min_distance):.4f} m) at step {j}"
        elif code == _LIMIT:
            status, message = Status.JOINT_LIMIT, joint_limit_message(robot, self.q[s], j)
        elif code == _SUCCESS:
            dist = float(self.aux[s])
            status = Status.SUCCESS
            turn = "" if angle is None else f" and {angle:.3f}°"
            message = f"reached the target within {dist:.2e} m{turn} in {j} steps"
            if self._rest is not None:
                message += f", at rest (|θ̇| <= {self._rest:g} rad/s)"
            if mode == "target":
                message += f", the satellite {attitude:.3f}° from its final attitude"
        elif code == _MAX:
            dist = float(self.aux[s])
            status = Status.MAX_STEPS
            message = f"{int(o.k_step)} steps without reaching the target ({dist:.4f} m away)"
            if dist < o.epsilon and mode == "target" and attitude >= o.attitude_tolerance_deg:
                message += (
                    f"; within ε, but the satellite is {attitude:.3f}° from "
                    f"final_attitude_rpy_deg (attitude_tolerance_deg = "
                    f"{o.attitude_tolerance_deg:g}): an arm without spare joints cannot turn "
                    "it along the field's path; try the shooting planner"
                )
            elif (
                dist < o.epsilon
                and angle is not None
                and angle >= math.degrees(o.orientation_tolerance)
            ):
                message += f"; within ε, but the orientation is {angle:.3f}° off"
            elif dist < o.epsilon:
                message += f"; within ε, but joint rates above rest_rate = {self._rest:g} rad/s"
        elif code == _ATTITUDE:
            status = Status.ATTITUDE_LIMIT
            dist = float(np.linalg.norm(self.rec_ee[s, j] - target))
            message = (
                f"the satellite turned {math.degrees(float(self.aux[s])):.3f}° from its initial "
                f"attitude at step {j}, beyond attitude_limit_deg = {o.attitude_limit_deg:g}, "
                f"{dist:.4f} m from the target"
            )
        elif code == _UNCERTIFIED:
            status = Status.COLLISION
            message = (
                f"the motion between steps {j} and {j + 1} is not certified clear: a point may "
                "move farther than the clearances at both ends (it may tunnel through an "
                "obstacle); lower t_RK"
            )
        elif code >= LAW_STOP:
            status, message, more = self.planner.law_stop(
                code, float(self.aux[s]), j, self.rec_ee[s, j].copy()
            )
            extras.update(more)
        elif code == _STIFF:
            ratio = float(self.aux[s])
            status, message = Status.DIVERGED, stiff_message(ratio, math.ceil(ratio), j, o.g_u)
        else:  # -1: the new state was not accepted
            status, message = Status.DIVERGED, diverged_message(o.max_rate, j)
        n_rec = j + 1
        if angle is not None:
            extras["orientation_error_deg"] = angle
        if mode == "target":
            extras["attitude_error_deg"] = attitude
        substeps = int(self.substeps[s])
        if substeps > 1:
            extras["substeps"] = substeps
            message += substeps_note(substeps)
        ees = self.rec_ee[s, :n_rec].copy()
        return _Run(
            status,
            message,
            n_rec - 1,
            self.rec_t[s, :n_rec].copy(),
            self.rec_q[s, :n_rec].copy(),
            self.rec_v[s, :n_rec].copy(),
            ees,
            float(self.min_clear[s]),
            float(np.linalg.norm(ees[-1] - target)),
            extras,
        )
