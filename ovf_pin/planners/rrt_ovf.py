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
3. OVF from tree vertices at rest, one after the other, no two within ``spread`` [rad] of each
   other in joint space, until one reaches the target or the time is spent (without a time
   limit: ``tries`` have been made). The tries come from two orders: the vertices whose end
   effector is nearest the target, and vertices drawn at random (seeded by ``seed``), from
   which OVF runs with its first ``explore_sets`` γ sets only, for ``explore_share`` of the
   OVF runs.

The goal steps pile the tree's vertices nearest the target into the trap they could not
leave, and OVF from there falls into it too; from vertices drawn over the whole tree, which lie
mostly in free space away from the target, OVF's first γ set often goes around the obstacles.

The vertices nearest the target are often those the tree's straight goal steps left against
an obstacle, where eq. (25)'s repulsion (∝ 1/d^2) commands joint rates that end OVF's run as
``diverged`` within a few steps. From such a vertex (of the order nearest the target) OVF
runs a second time with its commanded rates capped at ``rate_cap``
(:attr:`~ovf_pin.planners._field.FieldOptions.rate_cap`), for at most ``capped_steps`` steps
and with OVF's first γ set only: the arm first moves away from the obstacle at the cap.

An OVF run counts as a success only if the system's centre of mass stays within
``com_tolerance`` of where it started (zero momentum keeps it fixed). A run that passes close
to an obstacle can jump its joints by tenths of a radian in one step; there the torque
dynamics' integration loses the zero momentum, and the centre of mass drifts at a steady rate
(9 mm over 1 200 steps from a case-1 tree vertex). Such a run is a failure, ``diverged``,
and a try nearest the target then gets the second run with capped rates.

A success is the tree path root -> vertex followed by OVF's states from the vertex, as a
joint polyline at 1 rad/s (as RRT's paths) for rest-to-rest retiming; ``extras`` name the
vertex, its tree path length and the stage that succeeded.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ovf_pin._compile_time import Stopwatch
from ovf_pin.errors import PlanningInputError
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
            vertex whose first run with all γ sets diverged (0: no second run).
        capped_steps: The step limit of that second run (of its one γ set, OVF's first).
        explore_sets: The γ sets (OVF's first ones) of a try from a random vertex.
        explore_share: The share of the OVF runs (one per γ set) that the tries from random
            vertices make, in [0, 1) (0: the vertices nearest the target only).
        com_tolerance: The farthest the system's centre of mass may move during an OVF run
            that counts as a success [m].
    """

    time_limit: float = 0.0
    tree_share: float = 0.5
    vertices: int = 20_000
    goal_bias: float = 0.1
    tries: int = 64
    spread: float = 0.3
    tolerance: float = 0.002
    seed: int = 0
    from_start: bool = True
    every: int = 200
    frontier_share: float = 0.25
    rate_cap: float = 3.0
    capped_steps: int = 600
    explore_sets: int = 1
    explore_share: float = 0.25
    com_tolerance: float = 1e-5

    def validate(self) -> None:
        """Non-negative time, tree_share in (0, 1], explore_share in [0, 1), positive sizes."""
        self._nonnegative("time_limit", "goal_bias", "rate_cap", "explore_share")
        self._positive(
            "tree_share", "vertices", "tries", "spread", "tolerance", "every", "frontier_share",
            "capped_steps", "com_tolerance", "explore_sets",
        )  # fmt: skip
        if self.tree_share > 1.0:
            raise PlanningInputError(f"option tree_share must be <= 1, got {self.tree_share}")
        if self.explore_share >= 1.0:
            raise PlanningInputError(
                f"option explore_share must be below 1 (the tries nearest the target need "
                f"a share), got {self.explore_share}"
            )


class OVFSteeredRRTPlanner(Planner):
    """A goal-biased RRT whose vertices OVF steers to the target (module docstring)."""

    name = "rrt_ovf"
    Options = OVFSteeredRRTOptions
    tolerance_option = "tolerance"

    def _ovf_from(self, q: np.ndarray, target: np.ndarray, **options: Any) -> PlanResult:
        """OVF's plan from configuration q (nq,) at rest, with OVF ``options``."""
        from ovf_pin.planners.registry import get_planner

        sc = self.scenario.at_rest_from(q)
        result = get_planner("ovf")(sc, epsilon=self.options.tolerance, **options).plan(target)
        if result.status is not Status.SUCCESS or result.trajectory is None:
            return result
        robot = sc.robot
        com = np.array([robot.center_of_mass(state) for state in result.trajectory.q])
        drift = float(np.max(np.linalg.norm(com - com[0], axis=1)))
        if drift <= self.options.com_tolerance:
            return result
        return replace(
            result,
            status=Status.DIVERGED,
            message=(
                f"{result.message}, but the system's centre of mass moved {drift:.2e} m "
                f"(more than com_tolerance = {self.options.com_tolerance:g} m): the "
                "integration lost the zero momentum"
            ),
        )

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
        for i, sets in self._vertices_to_try(tree, target, tries):
            if o.time_limit > 0:  # tries until the time is spent
                if watch.work_s >= o.time_limit:
                    break
            elif len(tries.chosen) >= o.tries:
                break
            if tries.run(i, tree.joints[i], tree.q[i], sets):
                return self._from_vertex(tree, target, *tries.found, "ovf from a vertex")
        tried = f"OVF from {len(tries.chosen)} tree vertices (of {len(tree)})"
        return self._failed(target, tries.best, f"none reached the target: {tried}")

    def _vertices_to_try(
        self, tree: Any, target: np.ndarray, tries: _Tries
    ) -> Iterator[tuple[int, int | None]]:
        """(vertex, γ sets of its try; None: all): nearest P_T first, or at random.

        A try comes from the random order while its tries have made less than
        ``explore_share`` of the OVF runs (a try nearest the target runs up to 2^m γ sets, one
        at random ``explore_sets``), else from the order nearest the target. Each order skips
        the vertices ``tries`` does not admit (within ``spread`` of one tried by the time it is
        reached); the random one is the permutation of ``seed``.
        """
        o = self.options
        nearest = np.argsort(np.linalg.norm(tree.ee - target, axis=1), kind="stable")
        orders: dict[int | None, Iterator[Any]] = {None: iter(nearest)}
        if o.explore_share > 0.0:
            orders[o.explore_sets] = iter(np.random.default_rng(o.seed).permutation(len(tree)))
        share = o.explore_share
        while orders:
            runs = tries.runs.get(None, 0), tries.runs.get(o.explore_sets, 0)
            drawn = None not in orders or runs[1] * (1.0 - share) < runs[0] * share
            sets = o.explore_sets if drawn and o.explore_sets in orders else None
            admitted = (int(i) for i in orders[sets] if tries.admits(tree.joints[int(i)], sets))
            i = next(admitted, None)
            if i is None:
                del orders[sets]
            else:
                yield i, sets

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
        self._joints: list[np.ndarray] = []  # of the vertices tried with all γ sets
        self._explored: list[np.ndarray] = []  # of those tried with ``explore_sets``
        self.runs: dict[int | None, int] = {}  # γ sets of a try (None: all) -> OVF runs made
        self.best: PlanResult | None = None  # the run that ended closest to P_T
        self.found: tuple[int, PlanResult] | None = None  # (vertex, OVF's success)
        self._frontier = math.inf  # the end-effector distance [m] of the nearest vertex tried
        self._watch = Stopwatch()  # since the growth started
        self._spent = 0.0  # [s] in OVF runs at the tree's checkpoints

    def admits(self, joints: np.ndarray, sets: int | None = None) -> bool:
        """No vertex tried lies within ``spread`` of these joints (n,) [rad].

        A try with all γ sets (``sets`` None) looks only at the vertices tried with all
        sets, so that the random tries leave the order nearest the target as it is alone;
        a try with ``sets`` looks at every vertex tried.
        """
        spread = self.planner.options.spread
        tried = self._joints if sets is None else self._joints + self._explored
        return all(np.linalg.norm(joints - other) >= spread for other in tried)

    def run(self, i: int, joints: np.ndarray, q: np.ndarray, sets: int | None = None) -> bool:
        """OVF from vertex ``i`` (its first ``sets`` γ sets; None: all); True on success."""
        o = self.planner.options
        self.chosen.append(i)
        (self._joints if sets is None else self._explored).append(np.array(joints))
        first = {} if sets is None else {"max_attempts": sets}
        result = self._counted(sets, self.planner._ovf_from(q, self.target, **first))
        if result.status is Status.DIVERGED and o.rate_cap > 0.0 and sets is None:
            self.consider(result)
            result = self.planner._ovf_from(
                q, self.target, rate_cap=o.rate_cap, k_step=o.capped_steps, max_attempts=1
            )
            self._counted(sets, result)
        if result.status is Status.SUCCESS and result.trajectory is not None:
            self.found = (i, result)
            return True
        self.consider(result)
        return False

    def _counted(self, sets: int | None, result: PlanResult) -> PlanResult:
        """``result``, its OVF runs (one per γ set tried) added to ``runs[sets]``."""
        self.runs[sets] = self.runs.get(sets, 0) + max(1, len(result.extras.get("attempts", ())))
        return result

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
        if not self.admits(joints[i]):
            return False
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
