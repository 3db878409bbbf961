"""The RRT planner: grows the tree (paper's or goal-biased) and answers targets from it."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ovf_pin._compile_time import Stopwatch
from ovf_pin.errors import PlanningInputError
from ovf_pin.geometry.certificate import ARC_MARGIN
from ovf_pin.planners import _rrt_kernel
from ovf_pin.planners.base import Planner, PlanResult, Status
from ovf_pin.planners.rrt.edges import EdgeKernel, certified_edge
from ovf_pin.planners.rrt.growth import _Growth
from ovf_pin.planners.rrt.nearest import _NearestIndex
from ovf_pin.planners.rrt.options import RRTOptions
from ovf_pin.planners.rrt.polyline import polyline_trajectory
from ovf_pin.planners.rrt.tree import RRTTree
from ovf_pin.trajectory import Trajectory

__all__ = ["RRTPlanner"]

#: Samples drawn from the generator at once (the same stream as one draw per sample).
_SAMPLE_BLOCK = 256
#: What :meth:`RRTPlanner.build` calls with the tree so far: (ee, joints, q) -> stop?
Checkpoint = Callable[[np.ndarray, np.ndarray, np.ndarray], bool]
#: Largest number of resolved-rate steps of one goal-biased extension.
_GOAL_STEPS = 10


class RRTPlanner(Planner):
    """One-directional RRT over the joint space with the free-floating base propagated.

    The tree is grown on the first :meth:`plan` (or :meth:`build`) and reused for every later
    target: ``planning_time_s`` of that first call includes the growth, later calls only the
    query. ``extras`` carries the vertex, the tree size and its build time.
    """

    name = "rrt"
    Options = RRTOptions
    shares_a_tree = True
    shortcuts_paths = True
    tolerance_option = "tolerance"

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        robot = self.scenario.robot
        lo, hi = robot.lower_limits, robot.upper_limits
        half = ~(np.isfinite(lo) & np.isfinite(hi)) & ~(np.isneginf(lo) & np.isposinf(hi))
        if np.any(half):
            names = [robot.joint_names[k] for k in np.flatnonzero(half)]
            raise PlanningInputError(
                f"RRT samples the joint space within the joint limits; joint(s) {names} of "
                f"{robot.urdf_path.name} have one infinite limit: give both or neither"
            )
        # Unbounded (continuous) joints are sampled within ±π of their initial angle: every
        # orientation of such a joint is covered once.
        theta0 = robot.joints_of(self.scenario.initial.q)
        free = np.isneginf(lo) & np.isposinf(hi)
        self._sample_lo = np.where(free, theta0 - math.pi, lo)
        self._sample_hi = np.where(free, theta0 + math.pi, hi)
        self._tree: RRTTree | None = None
        self._ee_index: tuple[RRTTree, cKDTree] | None = None
        self._edge_kernel: EdgeKernel | None = None

    @property
    def tree(self) -> RRTTree | None:
        """The grown tree, or ``None`` before the first plan."""
        return self._tree

    def use_tree(self, tree: RRTTree) -> None:
        """Answer queries with a tree grown earlier (e.g. loaded with :meth:`RRTTree.load`).

        Raises:
            PlanningInputError: If the tree was grown for another robot, initial state,
                obstacle set, safe zone or growth options.
        """
        robot = self.scenario.robot
        if tree.q.shape[1] != robot.nq or not np.allclose(tree.q[0], self.scenario.initial.q):
            raise PlanningInputError("the tree was grown for another robot or initial state")
        if tree.fingerprint and tree.fingerprint != self.fingerprint():
            raise PlanningInputError(
                "the tree was grown for another robot, obstacle set or safe zone; grow a new one"
            )
        self._tree = tree

    def fingerprint(self, goal: np.ndarray | None = None) -> str:
        """Hash of the problem a tree is valid for: robot, initial state, enlarged obstacles.

        Growth options (size, step, seed) change which tree grows, not whether it is a valid
        collision-free tree of this problem, so they are not part of it. A goal-biased tree
        (``goal`` given) was grown for one target: its target, ``goal_bias`` and
        ``goal_step`` are part of its fingerprint.
        """
        sc = self.scenario
        robot = sc.robot
        parts = [
            robot.urdf_path.read_text(encoding="utf-8") if robot.urdf_path.is_file() else "",
            robot.base_type.value,
            repr(np.asarray(sc.initial.q).tolist()),
            repr(
                [
                    (b.center.tolist(), b.size.tolist(), b.rotation.tolist())
                    for b in sc.enlarged_obstacles
                ]
            ),
        ]
        if robot.satellite is not None:  # mounted: the satellite and the mount matter too
            parts.append(repr(sorted(robot.description.items())))
        if goal is not None:
            o = self.options
            parts.append(f"goal {np.asarray(goal).tolist()!r} {o.goal_bias!r} {o.goal_step!r}")
        return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()

    # ------------------------------------------------------------------ growth
    def build(
        self,
        progress: Callable[[int], None] | None = None,
        target: Any = None,
        checkpoint: Checkpoint | None = None,
        checkpoint_every: int = 200,
    ) -> RRTTree:
        """Grow the tree (once); ``progress(n_vertices)`` is called every 1000 vertices.

        Args:
            progress: Called with the vertex count every 1000 vertices.
            target: P_T (dim,) [m] for a goal-biased tree (``goal_bias > 0``): the tree is
                grown toward it and stops at the first vertex within ``tolerance`` of it.
                Ignored (the paper's target-free tree) when ``goal_bias == 0``.
            checkpoint: Called every ``checkpoint_every`` vertices with the tree so far,
                ``checkpoint(ee (N, dim) [m], joints (N, n) [rad], q (N, nq))`` (views of
                the first N vertices, world frame); returning True stops the growth there.
                Its time counts in ``time_limit``. The tree is the same as without it up to
                where it stops (it grows in Python, vertex by vertex).
            checkpoint_every: Vertices between two checkpoints.

        Raises:
            PlanningInputError: Another thread is planning or building with this planner.
        """
        with self._exclusive():
            return self._build_tree(progress, target, checkpoint, int(checkpoint_every))

    def _build_tree(
        self,
        progress: Callable[[int], None] | None,
        target: Any,
        checkpoint: Checkpoint | None = None,
        checkpoint_every: int = 200,
    ) -> RRTTree:
        """:meth:`build` in the thread that owns the planner."""
        o = self.options
        goal = None if o.goal_bias <= 0.0 or target is None else np.asarray(target, float)
        if self._tree is not None and (
            goal is None or self._tree.fingerprint == self.fingerprint(goal)
        ):
            return self._tree
        watch = Stopwatch()
        sc = self.scenario
        robot = sc.robot
        kernel = self._kernel()
        rng = np.random.default_rng(o.seed)
        cap = int(o.vertices)
        n = robot.n_joints
        grown = _Growth(kernel, robot, np.array(sc.initial.q, dtype=float), cap)
        index = _NearestIndex(grown.joints)
        index.add(grown.count)
        lo, hi = self._sample_lo, self._sample_hi
        max_samples = int(o.max_samples) or 50 * cap
        samples = rejected = 0
        step, resolution, depth = float(o.step), float(o.resolution), int(o.max_bisections)
        # The coin of the goal bias has its own stream: the joint-space samples stay those
        # of the plain tree.
        coin = np.random.default_rng([int(o.seed), 1]) if goal is not None else None
        block, j = np.empty((0, n)), 0
        # the same tree, faster
        compiled = goal is None and kernel._calls is not None and checkpoint is None
        # The limit counts the growth: not the set-up, not the compilation of kernels.
        limit = o.time_limit if o.time_limit > 0.0 else math.inf
        growing = Stopwatch()
        next_check = checkpoint_every
        if compiled:
            samples, rejected = self._grow_compiled(
                grown, index, rng, max_samples, progress, limit, growing
            )
        while not compiled and grown.count < cap and samples < max_samples:
            if limit < math.inf and growing.work_s > limit:
                break
            if checkpoint is not None and grown.count >= next_check:
                next_check = grown.count + checkpoint_every
                c = grown.count
                if checkpoint(grown.ee[:c], grown.joints[:c], grown.q[:c]):
                    break
            samples += 1
            if coin is not None and coin.random() < o.goal_bias:
                added = self._toward_goal(grown, index, goal)
                if added < 0:
                    rejected += 1
                elif grown.reached(goal, o.tolerance):
                    break
                continue
            if j == len(block):
                block, j = rng.uniform(lo, hi, size=(_SAMPLE_BLOCK, n)), 0
                index.prefetch(block)
            i = index.nearest_in_block(j)
            theta_i = grown.joints[i]
            delta, length = _rrt_kernel.step_toward(theta_i, block[j], step)
            j += 1
            if length == 0.0:
                rejected += 1
                continue
            edge = certified_edge(
                kernel, *grown.start_of(i), theta_i + delta, length, resolution, depth
            )
            if edge is None:
                rejected += 1
                continue
            count = grown.add(edge, i, length)
            index.add(count)
            if progress is not None and count % 1000 == 0:
                progress(count)
            if goal is not None and grown.reached(goal, o.tolerance):
                break
        count = grown.count
        tree = RRTTree(
            grown.joints[:count].copy(),
            grown.q[:count].copy(),
            grown.parent[:count].copy(),
            grown.ee[:count].copy(),
            grown.cost[:count].copy(),
            samples,
            rejected,
            watch.work_s,
            int(o.seed),
            self.fingerprint(goal),
        )
        self._tree = tree
        return tree

    def _grow_compiled(
        self,
        grown: _Growth,
        index: _NearestIndex,
        rng: np.random.Generator,
        max_samples: int,
        progress: Callable[[int], None] | None,
        limit: float = math.inf,
        growing: Stopwatch | None = None,
    ) -> tuple[int, int]:
        """The plain tree's loop of :meth:`build` in compiled blocks; (samples, rejected).

        :func:`~ovf_pin.planners._rrt_kernel.grow_block` runs the samples of a block until
        the KD-tree is due for a rebuild or progress for a report; here the blocks are drawn
        (the same stream), the KD-tree rebuilt and queried, and progress reported, as the
        Python loop does. Growth stops once ``growing`` has run ``limit`` [s] of work.
        """
        o, kernel = self.options, grown.kernel
        n, cap = grown.joints.shape[1], grown.capacity
        lo, hi = self._sample_lo, self._sample_hi
        state = np.array([0, grown.count, 0, 0, index._indexed, 0], dtype=np.int64)
        limits = np.array([cap, max_samples, index._rebuild_every, 1000], dtype=np.int64)
        growth = np.array([o.step, o.resolution, o.max_bisections, ARC_MARGIN], dtype=float)
        block = np.empty((0, n))
        growing = growing or Stopwatch()
        while state[1] < cap and state[2] < max_samples:
            if limit < math.inf and growing.work_s > limit:
                break
            if state[0] == len(block):
                block = rng.uniform(lo, hi, size=(_SAMPLE_BLOCK, n))
                index.prefetch(block)
                state[0] = 0
            kd_index, kd_d2, has_kd = index.block_answers(int(state[0]))
            state[4], state[5] = index._indexed, int(has_kd)
            before = int(state[1])
            code = _rrt_kernel.grow_block(
                kernel._fns, kernel._calls.address, block, kd_index, kd_d2, state, limits,
                grown.joints, grown.q, grown.parent, grown.ee, grown.cost, grown.reactions,
                grown.clears, grown.points, growth, kernel._arm, kernel._layout,
            )  # fmt: skip
            if code != 0:
                raise RuntimeError(f"the native RRT sub-step failed: {kernel._calls.last_error}")
            count = grown.count = int(state[1])
            index.add(count)
            if progress is not None and count != before and count % 1000 == 0:
                progress(count)
        return int(state[2]), int(state[3])

    def _toward_goal(self, grown: _Growth, index: _NearestIndex, goal: np.ndarray) -> int:
        """Goal-biased extension: resolved-rate steps from the vertex nearest P_T in task space.

        From the vertex whose end effector is nearest the target (among those whose goal
        extension has not failed before), up to :data:`_GOAL_STEPS` steps
        θ += J_D^# e, e = P_T - P_ee shortened to ``goal_step``, the joint step shortened to
        ``step`` and clipped to the limits; each step is propagated at zero momentum and
        certified like any edge, and becomes a vertex.

        Returns:
            The number of vertices added; -1 if the first step was rejected.
        """
        o = self.options
        robot = self.scenario.robot
        i = grown.nearest_open(goal)
        if i < 0:
            return -1
        lo, hi = robot.lower_limits, robot.upper_limits
        added = 0
        for _ in range(_GOAL_STEPS):
            if grown.count >= grown.capacity:
                break
            kin = robot.kinematics(grown.q[i])
            error = goal - kin.points[-1]
            distance = float(np.linalg.norm(error))
            if distance <= o.tolerance:
                break
            if distance > o.goal_step:
                error *= o.goal_step / distance
            dtheta = np.linalg.pinv(kin.generalized_jacobian(None)) @ error
            length = float(np.linalg.norm(dtheta))
            if length > o.step:
                dtheta *= o.step / length
            theta_to = np.clip(grown.joints[i] + dtheta, lo, hi)
            delta = theta_to - grown.joints[i]
            length = math.sqrt(delta @ delta)
            edge = None
            if length >= 1e-12:
                edge = certified_edge(
                    grown.kernel,
                    *grown.start_of(i),
                    theta_to,
                    length,
                    o.resolution,
                    o.max_bisections,
                )
            if edge is None:
                grown.blocked[i] = True
                break
            i = grown.add(edge, i, length) - 1
            index.add(grown.count)
            added += 1
        return added if added or grown.count >= grown.capacity else -1

    def _kernel(self) -> EdgeKernel:
        if self._edge_kernel is None:
            self._edge_kernel = EdgeKernel(self.scenario.robot, self.scenario.checker)
        return self._edge_kernel

    # ------------------------------------------------------------------ queries
    def _plan(self, target: np.ndarray) -> PlanResult:
        tree = self.build(target=target)
        o = self.options
        nearest, err = tree.nearest_ee(target)
        extras: dict[str, Any] = {
            "gamma": None,
            "vertex": nearest,
            "vertex_error_m": err,
            "connected": False,
            "tree_vertices": len(tree),
            "tree_build_time_s": tree.build_time_s,
            "tree_samples": tree.samples,
            "tree_rejected": tree.rejected,
            "tolerance_m": o.tolerance,
            "connect_radius_m": o.connect_radius,
        }
        found: tuple[int, list[np.ndarray]] | None = None
        if err <= o.tolerance:
            found = (nearest, [])
        elif o.connect_radius > 0.0:
            for i in self._candidates(target):
                extension = self._connect(i, target)
                if extension is not None:
                    found = (i, extension)
                    break
        if found is None:
            traj = self.path_trajectory(nearest)
            status = Status.NO_VERTEX
            message = (
                f"no vertex within {o.tolerance:g} m of the target, none connected within "
                f"{o.connect_radius:g} m; nearest is {err:.4f} m away "
                f"(vertex {nearest} of {len(tree)})"
            )
        else:
            i, extension = found
            traj = self.path_trajectory(i, extension)
            extras.update(
                vertex=i,
                vertex_error_m=float(np.linalg.norm(tree.ee[i] - target)),
                connected=bool(extension),
                connect_steps=len(extension),
            )
            status = Status.SUCCESS
            how = f", connected in {len(extension)} steps" if extension else ""
            message = (
                f"vertex {i}{how}: {np.linalg.norm(traj.ee[-1] - target):.2e} m from the "
                f"target, {len(traj) - 1} edges from the root"
            )
        return PlanResult(
            status,
            self.name,
            target,
            traj,
            0.0,
            len(traj) - 1,
            self._clearance(traj),
            message,
            extras,
        )

    def _clearance(self, traj: Trajectory) -> float:
        return min(self.scenario.checker.all_clearance(q) for q in traj.q)

    def _candidates(self, target: np.ndarray, limit: int = 8) -> list[int]:
        """Vertices whose end effector lies within the connect radius, nearest first."""
        tree = self._tree
        if self._ee_index is None or self._ee_index[0] is not tree:
            self._ee_index = (tree, cKDTree(tree.ee))
        kd = self._ee_index[1]
        d, i = kd.query(
            target, k=min(limit, len(tree)), distance_upper_bound=self.options.connect_radius
        )
        d, i = np.atleast_1d(d), np.atleast_1d(i)
        return [int(j) for dj, j in zip(d, i, strict=True) if np.isfinite(dj)]

    def _connect(self, index: int, target: np.ndarray, iterations: int = 8) -> list | None:
        """Join vertex ``index`` to the target: resolved-rate steps θ += J_D^# (P_T - P_ee).

        Each step is propagated at zero momentum and certified collision-free like a tree
        edge; joints must stay within limits. Returns the configurations added, or ``None``.
        """
        tree = self._tree
        robot = self.scenario.robot
        o = self.options
        q = tree.q[index]
        kernel = self._kernel()
        g = kernel.reaction(tree.joints[index])
        clear, pts = kernel.clearance_and_points(q)
        states: list[np.ndarray] = []
        for _ in range(iterations):
            kin = robot.kinematics(q)
            error = target - kin.points[-1]
            if float(np.linalg.norm(error)) < o.tolerance:
                return states
            step = np.linalg.pinv(kin.generalized_jacobian(None)) @ error
            length = float(np.linalg.norm(step))
            if length > o.step:
                step *= o.step / length
                length = o.step
            joints_to = q[robot.nbq :] + step
            if not robot.within_limits(joints_to) or length < 1e-12:
                return None
            edge = certified_edge(
                kernel, q, g, clear, pts, joints_to, length, o.resolution, o.max_bisections
            )
            if edge is None:
                return None
            q, g, clear, pts = edge
            states.append(q)
        error = target - robot.ee_position(q)
        return states if float(np.linalg.norm(error)) < o.tolerance else None

    def path_trajectory(self, index: int, extension: list | tuple = ()) -> Trajectory:
        """The tree path root -> ``index`` (then ``extension``) at 1 rad/s along the joint path.

        Times are the joint-space arc length [rad] / (1 rad/s); joint rates are constant on
        each edge (those of the outgoing edge at each state, zero at the end) and the base
        velocity is the zero-momentum one. Time it with :meth:`Trajectory.time_scaled` or
        :meth:`Trajectory.rest_to_rest`.
        """
        tree = self._tree if self._tree is not None else self.build()
        robot = self.scenario.robot
        idx = tree.path(index)
        qs = np.concatenate([tree.q[idx], np.reshape(extension, (-1, robot.nq))])
        return polyline_trajectory(robot, qs)
