"""OMPL's control-based planners with the zero-momentum propagator (optional extra ``[ompl]``).

The base pose of a free-floating system depends on the joint path, not only on the joint
positions (the zero-momentum relation v_b = G(θ) θ̇, eq. 15, is not integrable), so the OMPL
state carries the full configuration q: the joints θ (n,) [rad] and the base pose (x, y, z,
qx, qy, qz, qw, or x, y, cos ψ, sin ψ for a planar base). The control is the joint velocity
u (n,) [rad/s], within ±``max_rate``. The propagator moves the joints along θ + u t for the
duration and the base with them, by the RRT's edge propagation: RKMK4 sub-steps of at most
``resolution`` rad, each one certified collision-free on the checker's geometry (enlarged
obstacles, satellite body, self pairs; :mod:`ovf_pin.planners.rrt`). A propagation that leaves
the joint limits or cannot be certified yields an invalid state, so OMPL cuts the motion there.

The goal is a task-space region: the end effector within ``goal_radius`` [m] of the target
(an ``ob.GoalRegion`` with ``distanceGoal`` = |P_ee - P_T|). A state found there is joined to
the target by certified resolved-rate steps θ += J_D^# (P_T - P_ee) (as the RRT connects its
vertices), so a success ends within ``tolerance`` like every other planner's.

Planners (``kind``): ``"kpiece"`` (KPIECE1, its grid on the end-effector position, cells of
``cell_size`` [m]), ``"rrt"`` (OMPL's control RRT, goal bias ``goal_bias``), ``"est"`` and
``"sst"`` when the installed bindings can construct them (OMPL 2.0.1's wheels expose no SST
constructor: :class:`~ovf_pin.errors.PlanningInputError` then says so).

Determinism: OMPL's RNG is seeded with ``seed`` before each plan, and the propagator is
deterministic, so a search that finds the goal region before ``time_limit`` repeats; a search
stopped by the time limit depends on the machine's speed.

Reference: Şucan, Moll, Kavraki, "The Open Motion Planning Library", IEEE RAM 19(4), 2012;
KPIECE: Şucan and Kavraki, WAFR 2008.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._ompl import (
    OMPLRunOptions,
    import_ompl,
    joint_sampling_bounds,
    seed_ompl,
    state_values,
)
from ovf_pin.planners.base import Planner, PlannerOptions, PlanResult, Status
from ovf_pin.planners.rrt.edges import EdgeKernel, certified_edge
from ovf_pin.planners.rrt.polyline import polyline_trajectory
from ovf_pin.trajectory import Trajectory

__all__ = ["OMPLControlOptions", "OMPLControlPlanner"]

#: OMPL control planners by ``kind``: the class name in ``ompl.control``.
KINDS = {"kpiece": "KPIECE1", "rrt": "RRT", "est": "EST", "sst": "SST"}
#: Start states remembered by the propagator (G, clearance, witness) before it forgets them.
_CACHE_SIZE = 200_000
#: Resolved-rate steps of the final connection to the target.
_FINISH_STEPS = 10


@dataclass(frozen=True)
class OMPLControlOptions(PlannerOptions, OMPLRunOptions):
    """Options of the OMPL control planners.

    Those of every OMPL run (:class:`~ovf_pin.planners._ompl.OMPLRunOptions`): time_limit,
    seed, resolution (the largest certified propagation sub-step) and tolerance (the final
    end-effector error).

    Attributes:
        kind: ``"kpiece"``, ``"rrt"``, ``"est"`` or ``"sst"`` (see the module docstring).
        max_rate: Control bounds: every joint velocity within ±max_rate [rad/s].
        step: OMPL's propagation step [s]; a control lasts ``min_steps``..``max_steps`` steps.
        min_steps: Shortest control duration, in steps.
        max_steps: Longest control duration, in steps.
        max_bisections: How often a sub-step may be halved to certify it.
        goal_radius: OMPL's goal region: |P_ee - P_T| within it [m]; then resolved-rate
            steps reach ``tolerance`` (``goal_radius <= tolerance``: OMPL's goal alone).
        goal_bias: Goal bias of ``kind="rrt"`` (OMPL samples a state of the goal region only
            for sampleable goals, so it counts only through OMPL's default goal handling).
        cell_size: KPIECE1's grid cell on the end-effector position [m].
        base_weight: Weight of the base pose in OMPL's state distance (the joints weigh 1):
            the base is not steered, so it should not dominate the nearest neighbours.
    """

    kind: str = "rrt"
    max_rate: float = 1.0
    step: float = 0.05
    min_steps: int = 1
    max_steps: int = 10
    max_bisections: int = 3
    goal_radius: float = 0.05
    goal_bias: float = 0.05
    cell_size: float = 0.05
    base_weight: float = 0.01

    def validate(self) -> None:
        """A known kind, positive times, rates and lengths, 1 <= min_steps <= max_steps."""
        if self.kind not in KINDS:
            raise PlanningInputError(
                f"option kind must be one of {sorted(KINDS)}, got {self.kind!r}"
            )
        self._positive("time_limit", "max_rate", "step", "resolution", "cell_size", "tolerance")
        self._nonnegative("seed", "max_bisections", "goal_radius", "base_weight")
        if not 1 <= self.min_steps <= self.max_steps:
            raise PlanningInputError(
                f"need 1 <= min_steps <= max_steps, got {self.min_steps} and {self.max_steps}"
            )
        if not 0.0 <= self.goal_bias <= 1.0:
            raise PlanningInputError(f"option goal_bias is a probability, got {self.goal_bias!r}")


class _Propagation:
    """The zero-momentum propagator, validity and end-effector reads on full configurations.

    Remembers (G, clearance, witness) of every state it produced, keyed by the bytes of q,
    so that a propagation from it, its validity and its end effector cost no new CRBA or
    distance pass.
    """

    def __init__(self, planner: OMPLControlPlanner):
        sc = planner.scenario
        self.robot = sc.robot
        self.kernel = EdgeKernel(sc.robot, sc.checker)
        self.options = planner.options
        self.lo, self.hi = planner._lo, planner._hi
        self.nbq, self.n = sc.robot.nbq, sc.robot.n_joints
        self._known: dict[bytes, tuple[np.ndarray, float, np.ndarray]] = {}
        self.propagations = 0

    def start_of(self, q: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """(G (nb, n), clearance [m], witness) at q, remembered or computed."""
        key = q.tobytes()
        known = self._known.get(key)
        if known is None:
            clear, w = self.kernel.clearance_and_points(q)
            known = (self.kernel.reaction(q[self.nbq :]), clear, w)
            self.remember(q, known)
        return known

    def remember(self, q: np.ndarray, known: tuple[np.ndarray, float, np.ndarray]) -> None:
        if len(self._known) >= _CACHE_SIZE:
            self._known.clear()
        self._known[q.tobytes()] = known

    def valid(self, q: np.ndarray) -> bool:
        """Finite, joints within the bounds, every checked pair clear."""
        if not np.all(np.isfinite(q)):
            return False
        joints = q[self.nbq :]
        if np.any(joints < self.lo) or np.any(joints > self.hi):
            return False
        return self.start_of(q)[1] > 0.0

    def ee(self, q: np.ndarray) -> np.ndarray:
        """P_ee (dim,) [m] at q (the witness's last row, as the RRT reads it)."""
        if not np.all(np.isfinite(q)):
            return np.full(self.robot.dim, math.inf)
        return self.start_of(q)[2][-1]

    def move(self, q: np.ndarray, joints_to: np.ndarray) -> np.ndarray | None:
        """Propagate and certify q -> joints_to (straight in the joints); None if rejected."""
        if not self.valid(q) or np.any(joints_to < self.lo) or np.any(joints_to > self.hi):
            return None
        g, clear, w = self.start_of(q)
        delta = joints_to - q[self.nbq :]
        length = math.sqrt(float(delta @ delta))
        o = self.options
        edge = certified_edge(self.kernel, q, g, clear, w, joints_to, length, o.resolution,
                              o.max_bisections)  # fmt: skip
        self.propagations += 1
        if edge is None:
            return None
        q_b, g_b, clear_b, w_b = edge
        self.remember(q_b, (g_b, clear_b, w_b))
        return q_b

    def finish(self, q: np.ndarray, target: np.ndarray) -> list[np.ndarray] | None:
        """Certified resolved-rate steps θ += J_D^# (P_T - P_ee) to within ``tolerance``.

        Each step is at most ``max_rate * step * max_steps`` rad long. Returns the
        configurations added, or ``None`` if a step is rejected or the target not reached.
        """
        o = self.options
        longest = o.max_rate * o.step * o.max_steps
        states: list[np.ndarray] = []
        for _ in range(_FINISH_STEPS):
            error = target - self.ee(q)
            if float(np.linalg.norm(error)) <= o.tolerance:
                return states
            kin = self.robot.kinematics(q)
            dtheta = np.linalg.pinv(kin.generalized_jacobian(None)) @ error
            length = float(np.linalg.norm(dtheta))
            if length > longest:
                dtheta *= longest / length
            q_next = self.move(q, q[self.nbq :] + dtheta)
            if q_next is None:
                return None
            q = q_next
            states.append(q)
        return states if float(np.linalg.norm(target - self.ee(q))) <= o.tolerance else None


class OMPLControlPlanner(Planner):
    """An OMPL control planner whose state propagator is the zero-momentum base propagation.

    See the module docstring. ``extras``: ``ompl_planner``, ``goal_radius_m``,
    ``goal_distance_m`` (OMPL's closest state to the target), ``finish_steps``,
    ``propagations`` and ``ompl_solve_s``.

    Raises:
        PlanningInputError: OMPL is not installed (``pip install "ovf-pin[ompl]"``), or a
            joint has one infinite limit.
    """

    name = "ompl_control"
    Options = OMPLControlOptions
    tolerance_option = "tolerance"

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        self._ob, _, self._oc, self._ou = import_ompl()
        robot = self.scenario.robot
        self._lo, self._hi = joint_sampling_bounds(robot, robot.joints_of(self.scenario.initial.q))

    def _make_planner(self, si: Any) -> Any:
        kind = self.options.kind
        cls = getattr(self._oc, KINDS[kind], None)
        try:
            planner = cls(si)
        except TypeError:
            usable = [k for k, v in KINDS.items() if _constructible(getattr(self._oc, v, None))]
            raise PlanningInputError(
                f"the installed OMPL Python bindings cannot construct control.{KINDS[kind]} "
                f"(kind {kind!r}); use kind one of {usable}"
            ) from None
        if kind == "rrt":
            planner.setGoalBias(self.options.goal_bias)
        return planner

    def _plan(self, target: np.ndarray) -> PlanResult:
        ob, oc, o = self._ob, self._oc, self.options
        robot = self.scenario.robot
        nbq, n, dim = robot.nbq, robot.n_joints, robot.dim
        seed_ompl(self._ou, o.seed)
        prop = _Propagation(self)
        q0 = np.array(self.scenario.initial.q, dtype=float)
        if not prop.valid(q0):
            raise PlanningInputError("the initial state touches an enlarged obstacle")
        # Compile the propagation kernels before OMPL's clock starts.
        prop.move(q0, q0[nbq:])

        space = ob.CompoundStateSpace()
        joints = ob.RealVectorStateSpace(n)
        joints.setBounds(_bounds(ob, self._lo, self._hi))
        base = ob.RealVectorStateSpace(nbq)
        reach = robot.max_reach_from_com() + 1.0
        base_lo = np.concatenate([q0[:dim] - reach, -np.ones(nbq - dim)])
        base_hi = np.concatenate([q0[:dim] + reach, np.ones(nbq - dim)])
        base.setBounds(_bounds(ob, base_lo, base_hi))
        space.addSubspace(joints, 1.0)
        space.addSubspace(base, o.base_weight)

        def read(state: Any) -> np.ndarray:
            q = np.empty(robot.nq)
            q[nbq:] = state_values(state[0], n)
            q[:nbq] = state_values(state[1], nbq)
            return q

        def write(state: Any, q: np.ndarray) -> None:
            for i in range(n):
                state[0][i] = float(q[nbq + i])
            for i in range(nbq):
                state[1][i] = float(q[i])

        projection = _ee_projection(ob, space, lambda s: prop.ee(read(s)), dim, o.cell_size)
        space.registerDefaultProjection(projection)
        controls = oc.RealVectorControlSpace(space, n)
        controls.setBounds(_bounds(ob, np.full(n, -o.max_rate), np.full(n, o.max_rate)))
        setup = oc.SimpleSetup(controls)

        def propagate(state: Any, control: Any, duration: float, result: Any) -> None:
            q = read(state)
            q_b = prop.move(q, q[nbq:] + state_values(control, n) * duration)
            write(result, q_b if q_b is not None else np.full(robot.nq, math.nan))

        setup.setStateValidityChecker(lambda s: prop.valid(read(s)))
        setup.setStatePropagator(propagate)
        si = setup.getSpaceInformation()
        si.setPropagationStepSize(o.step)
        si.setMinMaxControlDuration(o.min_steps, o.max_steps)
        start = space.allocState()
        write(start, q0)
        setup.setStartState(start)
        goal = _goal_region(ob, si, lambda s: float(np.linalg.norm(prop.ee(read(s)) - target)))
        goal.setThreshold(max(o.goal_radius, o.tolerance))
        setup.setGoal(goal)
        setup.setPlanner(self._make_planner(si))
        solved = setup.solve(o.time_limit)
        reached = bool(solved) and setup.haveExactSolutionPath()
        qs = [q0]
        if solved:
            path = setup.getSolutionPath()
            qs = [read(path.getState(i)) for i in range(path.getStateCount())]
        closest = float(np.linalg.norm(prop.ee(qs[-1]) - target))
        extras: dict[str, Any] = {
            "gamma": None,
            "ompl_planner": KINDS[o.kind],
            "goal_radius_m": o.goal_radius,
            "goal_distance_m": closest,
            "finish_steps": None,
            "propagations": prop.propagations,
            "ompl_solve_s": float(setup.getLastPlanComputationTime()),
        }
        finish = prop.finish(qs[-1], target) if reached else None
        if finish is None:
            status = Status.NO_VERTEX
            if reached:
                message = (
                    f"{KINDS[o.kind]} reached {closest:.4f} m from the target (goal radius "
                    f"{o.goal_radius:g} m); the resolved-rate steps to {o.tolerance:g} m were "
                    "blocked"
                )
            else:
                message = (
                    f"{KINDS[o.kind]} found no state within {o.goal_radius:g} m of the target "
                    f"in {o.time_limit:g} s; the closest is {closest:.4f} m away"
                )
        else:
            qs = qs + finish
            extras["finish_steps"] = len(finish)
            status = Status.SUCCESS
            message = (
                f"{KINDS[o.kind]} reached the goal region in {len(qs) - len(finish) - 1} "
                f"controls, then {len(finish)} resolved-rate steps: "
                f"{np.linalg.norm(prop.ee(qs[-1]) - target):.2e} m from the target"
            )
        traj = polyline_trajectory(robot, np.array(qs))
        return PlanResult(
            status, self.name, target, traj, 0.0, len(traj) - 1, self._clearance(traj),
            message, extras,
        )  # fmt: skip

    def _clearance(self, traj: Trajectory) -> float:
        return min(self.scenario.checker.all_clearance(q) for q in traj.q)


def _constructible(cls: Any) -> bool:
    """Whether the bindings give ``cls`` a constructor (OMPL 2.0.1 has none for SST)."""
    return cls is not None and "SpaceInformation" in (cls.__init__.__doc__ or "")


def _bounds(ob: Any, lo: np.ndarray, hi: np.ndarray) -> Any:
    bounds = ob.RealVectorBounds(len(lo))
    for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
        bounds.setLow(i, float(a))
        bounds.setHigh(i, float(b))
    return bounds


def _goal_region(ob: Any, si: Any, distance: Any) -> Any:
    """An ``ob.GoalRegion`` whose ``distanceGoal`` is ``distance(state)`` [m]."""

    class EndEffectorGoal(ob.GoalRegion):
        def distanceGoal(self, state: Any) -> float:
            return distance(state)

    return EndEffectorGoal(si)


def _ee_projection(ob: Any, space: Any, ee: Any, dim: int, cell: float) -> Any:
    """An ``ob.ProjectionEvaluator`` onto the end-effector position (dim,) [m]."""

    class EndEffectorProjection(ob.ProjectionEvaluator):
        def getDimension(self) -> int:
            return dim

        def defaultCellSizes(self) -> None:
            for i in range(dim):
                self.setCellSizes(i, cell)

        def project(self, state: Any, projection: np.ndarray) -> None:
            projection[:] = ee(state)

    return EndEffectorProjection(space)
