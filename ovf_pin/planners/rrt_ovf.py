"""The OVF-steered RRT: a goal-biased tree whose vertices OVF's field steers to the target.

The goal-biased RRT connects a vertex to the target with resolved-rate steps along a straight
task-space line: once an obstacle blocks that line, nothing brings the tree closer. The
obstacle vector field goes around obstacles, but from one start only, and fails where that
start leads it into a trap. This planner joins the two:

1. OVF from the initial state (its γ sets; milliseconds when it succeeds; option
   ``from_start``);
2. a goal-biased RRT (:class:`~ovf_pin.planners.rrt.RRTPlanner`: every edge propagated at
   zero momentum and certified on the real geometry) grown for ``tree_share`` of the time
   limit;
   Every ``every`` vertices the growth pauses: when the vertex nearest the target is nearer
   than every vertex tried so far, OVF runs from it (a success ends the plan);
3. OVF from tree vertices at rest, one after the other: the vertices whose end effector is
   nearest the target, no two within ``spread`` [rad] of each other in joint space, until one
   reaches the target or the time is spent (without a time limit: ``tries`` have been made).

The vertices nearest the target are often those the tree's straight goal steps left against
an obstacle, where eq. (25)'s repulsion (∝ 1/d^2) commands joint rates that end OVF's run as
``diverged`` within a few steps. From such a vertex OVF runs a second time with its commanded
rates capped at ``rate_cap`` (:attr:`~ovf_pin.planners._field.FieldOptions.rate_cap`), for at
most ``capped_steps`` steps and with OVF's first γ set only: the arm first moves away from the
obstacle at the cap.

A success is the tree path root -> vertex followed by OVF's states from the vertex, as a
joint polyline at 1 rad/s (as RRT's paths) for rest-to-rest retiming; ``extras`` name the
vertex, its tree path length and the stage that succeeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin._compile_time import Stopwatch
from ovf_pin.planners.base import Planner, PlannerOptions, PlanResult, Status
from ovf_pin.planners.rrt import polyline_trajectory

__all__ = ["OVFSteeredRRTOptions", "OVFSteeredRRTPlanner"]


@dataclass(frozen=True)
class OVFSteeredRRTOptions(PlannerOptions):
    """Options of the OVF-steered RRT.

    Attributes:
        time_limit: Wall time for the whole plan [s] (compilation not counted); 0: none (the
            tree grows to ``vertices``, then every try runs).
        tree_share: The share of ``time_limit`` the tree grows for.
        vertices: The tree's vertex cap.
        goal_bias: The tree's goal bias.
        tries: The most vertices OVF is run from without a time limit; with one, OVF runs
            from further vertices until the limit.
        spread: Smallest joint-space distance between two vertices OVF is run from [rad].
        tolerance: Largest final end-effector error of a success [m] (OVF's ε, the tree's
            tolerance).
        seed: The tree's seed.
        from_start: Run OVF from the initial state first (off when OVF has already failed
            from there, as in ``auto``).
        every: While the tree grows, every this many vertices, OVF runs from the vertex
            nearest the target when it is nearer than every vertex tried so far.
        frontier_share: With a time limit, the most share of the growth's time those runs
            take (a checkpoint beyond it lets the tree grow on); without one, every
            checkpoint runs (deterministic).
        rate_cap: The cap on OVF's commanded joint rates [rad/s] of the second run from a
            vertex whose first run diverged (0: no second run).
        capped_steps: The step limit of that second run (of its one γ set, OVF's first).
    """

    time_limit: float = 0.0
    tree_share: float = 0.5
    vertices: int = 20_000
    goal_bias: float = 0.1
    tries: int = 16
    spread: float = 0.3
    tolerance: float = 0.002
    seed: int = 0
    from_start: bool = True
    every: int = 200
    frontier_share: float = 0.25
    rate_cap: float = 3.0
    capped_steps: int = 600

    def validate(self) -> None:
        """Non-negative time, a share in (0, 1], positive sizes."""
        self._nonnegative("time_limit", "goal_bias", "rate_cap")
        self._positive(
            "tree_share", "vertices", "tries", "spread", "tolerance", "every", "frontier_share",
            "capped_steps",
        )  # fmt: skip
        if self.tree_share > 1.0:
            from ovf_pin.errors import PlanningInputError

            raise PlanningInputError(f"option tree_share must be <= 1, got {self.tree_share}")


class OVFSteeredRRTPlanner(Planner):
    """A goal-biased RRT whose vertices OVF steers to the target (module docstring)."""

    name = "rrt_ovf"
    Options = OVFSteeredRRTOptions
    tolerance_option = "tolerance"

    def _ovf_from(self, q: np.ndarray, target: np.ndarray, **options: Any) -> PlanResult:
        """OVF's plan from configuration q (nq,) at rest, with OVF ``options``."""
        from ovf_pin.planners.registry import get_planner

        sc = self.scenario.at_rest_from(q)
        return get_planner("ovf")(sc, epsilon=self.options.tolerance, **options).plan(target)

    def _plan(self, target: np.ndarray) -> PlanResult:
        from ovf_pin.planners.registry import get_planner

        o = self.options
        watch = Stopwatch()
        first = None
        if o.from_start:
            first = self._ovf_from(np.asarray(self.scenario.initial.q, float), target)
            if first.status is Status.SUCCESS and first.trajectory is not None:
                return self._result(target, first.trajectory.q, 0, 1, "ovf", first)
        grow = o.time_limit * o.tree_share - watch.work_s if o.time_limit > 0 else 0.0
        if first is not None and o.time_limit > 0 and grow <= 0.0:
            return self._failed(target, first, "the time limit was spent by OVF's first run")
        grow = max(grow, 1e-3) if o.time_limit > 0 else 0.0
        tree_planner = get_planner("rrt")(
            self.scenario, vertices=o.vertices, goal_bias=o.goal_bias, seed=o.seed,
            tolerance=o.tolerance, time_limit=grow,
        )  # fmt: skip
        tries = _Tries(self, target)
        tree_planner.build(target=target, checkpoint=tries.at_frontier, checkpoint_every=o.every)
        tree = tree_planner.tree
        if tries.found is not None:
            return self._from_vertex(tree, target, *tries.found, "ovf during the growth")
        tree_result = tree_planner.plan(target)  # the tree grown above: its goal test
        if tree_result.status is Status.SUCCESS and tree_result.trajectory is not None:
            return self._result(
                target, tree_result.trajectory.q, int(tree_result.extras["vertex"]),
                len(tree_result.trajectory.q), "rrt", tree_result,
            )  # fmt: skip
        tries.consider(tree_result)
        order = np.argsort(np.linalg.norm(tree.ee - target, axis=1), kind="stable")
        for i in order:
            if o.time_limit > 0:  # tries until the time is spent
                if watch.work_s >= o.time_limit:
                    break
            elif len(tries.chosen) >= o.tries:
                break
            if tries.run(int(i), tree.joints[int(i)], tree.q[int(i)]):
                return self._from_vertex(tree, target, *tries.found, "ovf from a vertex")
        tried = f"OVF from {len(tries.chosen)} tree vertices (of {len(tree)})"
        return self._failed(target, tries.best, f"none reached the target: {tried}")

    def _from_vertex(
        self, tree: Any, target: np.ndarray, i: int, result: PlanResult, stage: str
    ) -> PlanResult:
        """The tree path root -> vertex ``i`` followed by OVF's states from it."""
        idx = tree.path(i)
        qs = np.concatenate([tree.q[idx], result.trajectory.q[1:]])
        return self._result(target, qs, i, len(idx), stage, result)

    def _result(
        self, target: np.ndarray, qs: np.ndarray, vertex: int, path_states: int, stage: str,
        last: PlanResult,
    ) -> PlanResult:  # fmt: skip
        traj = polyline_trajectory(self.scenario.robot, qs)
        dist = float(np.linalg.norm(traj.ee[-1] - target))
        clearance = min(self.scenario.checker.all_clearance(q) for q in qs)
        message = f"{stage} reached the target within {dist:.2e} m (vertex {vertex})"
        extras = {"stage": stage, "vertex": vertex, "tree_path_states": path_states,
                  "last_message": last.message}  # fmt: skip
        return PlanResult(
            Status.SUCCESS, self.name, target, traj, 0.0, len(qs) - 1, clearance, message, extras
        )

    def _failed(self, target: np.ndarray, best: PlanResult, message: str) -> PlanResult:
        dist = _distance(best, target)
        return PlanResult(
            best.status, self.name, target, best.trajectory, 0.0, best.steps,
            best.min_clearance_m, f"{message}; closest: {dist:.4f} m ({best.message})",
            {"stage": None},
        )  # fmt: skip


class _Tries:
    """The OVF runs from tree vertices of one plan: which were tried, the best, a success.

    Args:
        planner: The OVF-steered RRT planning.
        target: P_T (dim,) [m].
    """

    def __init__(self, planner: OVFSteeredRRTPlanner, target: np.ndarray):
        self.planner = planner
        self.target = target
        self.chosen: list[int] = []  # vertex indices OVF ran from
        self._joints: list[np.ndarray] = []
        self.best: PlanResult | None = None  # the run that ended closest to P_T
        self.found: tuple[int, PlanResult] | None = None  # (vertex, OVF's success)
        self._frontier = math.inf  # the end-effector distance [m] of the nearest vertex tried
        self._watch = Stopwatch()  # since the growth started
        self._spent = 0.0  # [s] in OVF runs at the tree's checkpoints

    def run(self, i: int, joints: np.ndarray, q: np.ndarray) -> bool:
        """OVF from vertex ``i`` unless one within ``spread`` was tried; True on success."""
        o = self.planner.options
        if any(np.linalg.norm(joints - other) < o.spread for other in self._joints):
            return False
        self.chosen.append(i)
        self._joints.append(np.array(joints))
        result = self.planner._ovf_from(q, self.target)
        if result.status is Status.DIVERGED and o.rate_cap > 0.0:
            self.consider(result)
            result = self.planner._ovf_from(
                q, self.target, rate_cap=o.rate_cap, k_step=o.capped_steps, max_attempts=1
            )
        if result.status is Status.SUCCESS and result.trajectory is not None:
            self.found = (i, result)
            return True
        self.consider(result)
        return False

    def consider(self, result: PlanResult) -> None:
        """Keep ``result`` as the closest failure if it ended nearer P_T than the best so far."""
        if self.best is None or _distance(result, self.target) < _distance(self.best, self.target):
            self.best = result

    def at_frontier(self, ee: np.ndarray, joints: np.ndarray, q: np.ndarray) -> bool:
        """The tree's checkpoint: OVF from its vertex nearest P_T; True on success.

        Only when that vertex is nearer than every vertex tried so far (the tree has advanced
        toward the target).
        """
        o = self.planner.options
        if o.time_limit > 0 and self._spent > o.frontier_share * self._watch.work_s:
            return False  # the growth keeps the rest of the time
        d = np.linalg.norm(ee - self.target, axis=1)
        i = int(np.argmin(d))
        if d[i] >= self._frontier:
            return False
        self._frontier = float(d[i])
        watch = Stopwatch()
        try:
            return self.run(i, joints[i], q[i])
        finally:
            self._spent += watch.work_s


def _distance(result: PlanResult, target: np.ndarray) -> float:
    """|P_ee - P_T| at the end of a result's trajectory [m] (inf without one)."""
    if result.trajectory is None or len(result.trajectory) == 0:
        return math.inf
    return float(np.linalg.norm(result.trajectory.ee[-1] - target))
