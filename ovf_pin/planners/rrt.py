"""The rapidly exploring random tree (RRT) baseline: Rybus (2022), Section 4.2, refs. [14], [16].

One tree is grown in the joint space from the initial state until it has a given number of
vertices (100 000 in the paper). It is not aimed at a target: one tree answers every target of
an effectiveness map. Each vertex holds the full configuration, base pose included. The base
pose of a free-floating system depends on the joint path, so it is propagated edge by edge
through the zero-momentum relation v_b = -M_bb^-1 M_bm θ̇ (eq. 15), by RKMK4 sub-steps along
each straight joint-space edge (:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`).

Extension: sample joint positions uniformly within the limits, take the nearest vertex in the
joint space (Euclidean), step at most ``step`` towards the sample. The edge is checked at
sub-steps no longer than ``resolution`` (joint-space distance): each sub-step's end must be
clear of the enlarged obstacles, and the motion in between is certified with the clearances:
every point of a link moves at most δ (the largest displacement of the segment end points,
times 1.05 for the curvature of a short arc); if δ >= d_a + d_b (clearances at the two ends)
the sub-step is halved, up to ``max_bisections`` times, and the edge is rejected if it still
cannot be certified. Sampling within the limits of a box keeps every edge within them.

A query looks for a vertex whose end effector lies within ``tolerance`` of the target (the
paper's lookup). Beyond the paper, vertices within ``connect_radius`` are then joined to the
target by a few resolved-rate steps θ += J_D^# (P_T - P_ee), each propagated and certified like
a tree edge, so that a successful RRT plan ends within ε of the target like OVF's. The answer
is the joint path from the root, with that final connection.
"""

from __future__ import annotations

import hashlib
import math
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ovf_pin.errors import PlanningInputError, TrajectoryError
from ovf_pin.planners.base import Planner, PlannerOptions, PlanResult, Status
from ovf_pin.trajectory import Trajectory

__all__ = ["RRTOptions", "RRTPlanner", "RRTTree"]

#: Margin on the chord displacement for the arc travelled by a point in a short sub-step.
_ARC_MARGIN = 1.05


@dataclass(frozen=True)
class RRTOptions(PlannerOptions):
    """RRT parameters.

    Attributes:
        vertices: Number of tree vertices, the root included (the paper: 100 000).
        step: Largest joint-space length of an edge [rad].
        resolution: Largest joint-space length of a checked sub-step of an edge [rad].
        max_bisections: How often a sub-step may be halved to certify it collision-free.
        tolerance: Final end-effector error accepted [m] (OVF's ε, 0.002 m, by default).
        connect_radius: Vertices whose end effector lies this close to the target [m] are
            joined to it by certified resolved-rate steps (up to 8 candidates, nearest
            first). 0 gives the paper's pure lookup: success only if a vertex lies within
            ``tolerance``. The paper does not state its tolerance; with 100 000 vertices the
            tree's end-effector positions lie a few millimetres apart, and a pure lookup finds
            22 % (2 mm), 56 % (5 mm) or 61 % (7 mm) of the free case-1 grid targets. The
            default 7 mm is half the spacing of the paper's 64 x 64 grid.
        seed: Seed of the ``numpy.random.Generator`` that samples the joint space.
        max_samples: Give up growing after this many samples (0: 50 x vertices).
        t_f: Time of motion the returned path is retimed to for output [s].
    """

    vertices: int = 100_000
    step: float = 0.05
    resolution: float = 0.025
    max_bisections: int = 3
    tolerance: float = 0.002
    connect_radius: float = 0.007
    seed: int = 0
    max_samples: int = 0
    t_f: float = 20.0

    def validate(self) -> None:
        """At least one vertex besides the root; positive lengths; tolerance >= 0."""
        if self.vertices < 2:
            raise PlanningInputError(
                f"option vertices must be at least 2 (the root and one more), got {self.vertices}"
            )
        self._positive("step", "resolution", "t_f")
        self._nonnegative("tolerance", "connect_radius", "max_bisections", "max_samples", "seed")


@dataclass
class RRTTree:
    """A tree of states grown from the initial state.

    Attributes:
        joints: Joint positions (N, n) of the vertices [rad].
        q: Full configurations (N, nq), base pose propagated along the tree path.
        parent: Parent index (N,), -1 for the root.
        ee: End-effector positions (N, dim) [m], world frame.
        cost: Joint-space path length from the root (N,) [rad].
        samples: Samples drawn to grow it.
        rejected: Samples whose edge was rejected (collision or not certified).
        build_time_s: Wall time of the growth [s].
        seed: The seed it was grown with.
        fingerprint: Hash of the robot, initial state and enlarged obstacles it was grown
            for; :meth:`RRTPlanner.use_tree` refuses a tree of another problem.
    """

    joints: np.ndarray
    q: np.ndarray
    parent: np.ndarray
    ee: np.ndarray
    cost: np.ndarray
    samples: int = 0
    rejected: int = 0
    build_time_s: float = 0.0
    seed: int = 0
    fingerprint: str = ""

    def __len__(self) -> int:
        return int(self.parent.shape[0])

    def path(self, index: int) -> np.ndarray:
        """Vertex indices from the root to ``index``."""
        if not 0 <= index < len(self):
            raise PlanningInputError(f"vertex {index} not in 0..{len(self) - 1}")
        out = [index]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return np.array(out[::-1])

    def nearest_ee(self, target: np.ndarray) -> tuple[int, float]:
        """The vertex whose end effector is nearest ``target``, and that distance [m]."""
        diff = self.ee - target
        d2 = np.einsum("ij,ij->i", diff, diff)
        i = int(np.argmin(d2))
        return i, float(math.sqrt(d2[i]))

    def save(self, path: str | Path) -> Path:
        """Write the tree to an NPZ file."""
        path = Path(path)
        with path.open("wb") as fh:  # a file object: np.savez would append ".npz" to a name
            np.savez(
                fh,
                joints=self.joints,
                q=self.q,
                parent=self.parent,
                ee=self.ee,
                cost=self.cost,
                stats=np.array([self.samples, self.rejected, self.seed]),
                build_time_s=self.build_time_s,
                fingerprint=self.fingerprint,
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> RRTTree:
        """Read a tree written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                samples, rejected, seed = (int(x) for x in data["stats"])
                return cls(
                    data["joints"],
                    data["q"],
                    data["parent"],
                    data["ee"],
                    data["cost"],
                    samples,
                    rejected,
                    float(data["build_time_s"]),
                    seed,
                    str(data["fingerprint"]) if "fingerprint" in data else "",
                )
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise TrajectoryError(f"{path}: not an RRT tree file ({exc})") from None


class _NearestIndex:
    """Nearest neighbour in the joint space: a KD-tree rebuilt now and then plus a buffer."""

    def __init__(self, points: np.ndarray, rebuild_every: int = 1000):
        self._points = points  # (capacity, n), rows [0, count) valid
        self._count = 0
        self._indexed = 0
        self._kd: cKDTree | None = None
        self._rebuild_every = rebuild_every

    def add(self, count: int) -> None:
        self._count = count
        if count - self._indexed >= self._rebuild_every:
            self._kd = cKDTree(self._points[:count])
            self._indexed = count

    def nearest(self, x: np.ndarray) -> int:
        best_i, best_d = -1, math.inf
        if self._kd is not None:
            d, i = self._kd.query(x)
            best_i, best_d = int(i), float(d) ** 2
        lo, hi = self._indexed, self._count
        if hi > lo:
            diff = self._points[lo:hi] - x
            d2 = np.einsum("ij,ij->i", diff, diff)
            j = int(np.argmin(d2))
            if d2[j] < best_d:
                best_i = lo + j
        return best_i


class RRTPlanner(Planner):
    """One-directional RRT over the joint space with the free-floating base propagated.

    The tree is grown on the first :meth:`plan` (or :meth:`build`) and reused for every later
    target: ``planning_time_s`` of that first call includes the growth, later calls only the
    query. ``extras`` carries the vertex, the tree size and its build time.
    """

    name = "rrt"
    Options = RRTOptions

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        robot = self.scenario.robot
        limits = np.concatenate([robot.lower_limits, robot.upper_limits])
        if not np.all(np.isfinite(limits)):
            raise PlanningInputError(
                "RRT samples the joint space within the joint limits; every joint of "
                f"{robot.urdf_path.name} needs finite limits"
            )
        self._tree: RRTTree | None = None
        self._ee_index: tuple[RRTTree, cKDTree] | None = None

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

    def fingerprint(self) -> str:
        """Hash of the problem a tree is valid for: robot, initial state, enlarged obstacles.

        Growth options (size, step, seed) change which tree grows, not whether it is a valid
        collision-free tree of this problem, so they are not part of it.
        """
        sc = self.scenario
        parts = [
            sc.robot.urdf_path.read_text(encoding="utf-8"),
            sc.robot.base_type.value,
            repr(np.asarray(sc.initial.q).tolist()),
            repr(
                [
                    (b.center.tolist(), b.size.tolist(), b.rotation.tolist())
                    for b in sc.enlarged_obstacles
                ]
            ),
        ]
        return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()

    # ------------------------------------------------------------------ growth
    def build(self, progress: Callable[[int], None] | None = None) -> RRTTree:
        """Grow the tree (once); ``progress(n_vertices)`` is called every 1000 vertices."""
        if self._tree is not None:
            return self._tree
        start = time.perf_counter()
        o = self.options
        sc = self.scenario
        robot, checker = sc.robot, sc.checker
        rng = np.random.default_rng(o.seed)
        cap = int(o.vertices)
        n, nq, dim = robot.n_joints, robot.nq, robot.dim
        joints = np.empty((cap, n))
        qs = np.empty((cap, nq))
        parent = np.empty(cap, dtype=np.int64)
        ees = np.empty((cap, dim))
        cost = np.empty(cap)
        reactions = np.empty((cap, robot.nb, n))
        # Clearance and link end points of each vertex: where its edges start.
        clears = np.empty(cap)
        points = np.empty((cap, n + 1, dim))
        q0 = np.array(sc.initial.q, dtype=float)
        joints[0], qs[0], parent[0], cost[0] = robot.joints_of(q0), q0, -1, 0.0
        ees[0] = robot.ee_position(q0)
        reactions[0] = robot.reaction(joints[0])
        index = _NearestIndex(joints)
        count = 1
        index.add(count)
        lo, hi = robot.lower_limits, robot.upper_limits
        max_samples = int(o.max_samples) or 50 * cap
        samples = rejected = 0
        clears[0], points[0] = checker.clearance_and_points(q0)
        if clears[0] <= 0.0:
            raise PlanningInputError("the initial state touches an enlarged obstacle")
        while count < cap and samples < max_samples:
            samples += 1
            x = rng.uniform(lo, hi)
            i = index.nearest(x)
            delta = x - joints[i]
            length = float(math.sqrt(delta @ delta))
            if length < 1e-12:
                rejected += 1
                continue
            if length > o.step:
                delta *= o.step / length
                length = o.step
            edge = self._extend(
                qs[i], reactions[i], joints[i] + delta, length, (clears[i], points[i])
            )
            if edge is None:
                rejected += 1
                continue
            q_new, g_new, clear_new, pts_new = edge
            joints[count] = q_new[robot.nbq :]
            qs[count] = q_new
            parent[count] = i
            ees[count] = pts_new[-1]
            cost[count] = cost[i] + length
            reactions[count] = g_new
            clears[count], points[count] = clear_new, pts_new
            count += 1
            index.add(count)
            if progress is not None and count % 1000 == 0:
                progress(count)
        tree = RRTTree(
            joints[:count].copy(),
            qs[:count].copy(),
            parent[:count].copy(),
            ees[:count].copy(),
            cost[:count].copy(),
            samples,
            rejected,
            time.perf_counter() - start,
            int(o.seed),
            self.fingerprint(),
        )
        self._tree = tree
        return tree

    def _extend(
        self,
        q_from: np.ndarray,
        g_from: np.ndarray,
        joints_to: np.ndarray,
        length: float,
        start: tuple[float, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """Propagate and certify the edge q_from -> joints_to; None if it is rejected.

        Args:
            q_from: Start configuration (nq,).
            g_from: Zero-momentum map G at the start (nb, n).
            joints_to: Joint positions (n,) at the end.
            length: Joint-space length of the edge [rad].
            start: (clearance [m], link end points (n+1, dim)) at ``q_from``, as returned by
                ``CollisionChecker.clearance_and_points``.

        Returns:
            (q, G, clearance, link end points) at the end of the edge.
        """
        o = self.options
        n_sub = max(1, math.ceil(length / o.resolution))
        theta_a = q_from[self.scenario.robot.nbq :]
        q, g = q_from, g_from
        clear_a, pts_a = start
        for k in range(1, n_sub + 1):
            target = theta_a + (joints_to - theta_a) * (k / n_sub)
            out = self._certified_substep(q, g, clear_a, pts_a, target, o.max_bisections)
            if out is None:
                return None
            q, g, clear_a, pts_a = out
        return q, g, clear_a, pts_a

    def _certified_substep(
        self,
        q: np.ndarray,
        g: np.ndarray,
        clear_a: float,
        pts_a: np.ndarray,
        joints_to: np.ndarray,
        depth: int,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        robot, checker = self.scenario.robot, self.scenario.checker
        q_b, g_b = robot.propagate(q, joints_to, g)
        clear_b, pts_b = checker.clearance_and_points(q_b)
        if clear_b <= 0.0:
            return None
        disp = pts_b - pts_a
        moved = _ARC_MARGIN * float(math.sqrt(np.max(np.einsum("ij,ij->i", disp, disp))))
        if moved < clear_a + clear_b:
            return q_b, g_b, clear_b, pts_b
        if depth <= 0:
            return None
        mid = 0.5 * (q[robot.nbq :] + joints_to)
        first = self._certified_substep(q, g, clear_a, pts_a, mid, depth - 1)
        if first is None:
            return None
        return self._certified_substep(*first, joints_to, depth - 1)

    # ------------------------------------------------------------------ queries
    def _plan(self, target: np.ndarray) -> PlanResult:
        tree = self.build()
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
        return min(self.scenario.checker.clearance_and_points(q)[0] for q in traj.q)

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
        g = robot.reaction(tree.joints[index])
        start = self.scenario.checker.clearance_and_points(q)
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
            edge = self._extend(q, g, joints_to, length, start)
            if edge is None:
                return None
            q, g, clear, pts = edge
            start = (clear, pts)
            states.append(q)
        error = target - robot.ee_position(q)
        return states if float(np.linalg.norm(error)) < o.tolerance else None

    def path_trajectory(self, index: int, extension: list | tuple = ()) -> Trajectory:
        """The tree path root -> ``index`` (then ``extension``) at 1 rad/s along the joint path.

        Times are the joint-space arc length [rad] / (1 rad/s); joint rates are constant on
        each edge (those of the outgoing edge at each state, zero at the end) and the base
        velocity is the zero-momentum one. Retime it with :meth:`Trajectory.retimed`.
        """
        tree = self._tree if self._tree is not None else self.build()
        robot = self.scenario.robot
        idx = tree.path(index)
        qs = np.concatenate([tree.q[idx], np.reshape(extension, (-1, robot.nq))])
        th = qs[:, robot.nbq :]
        t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(th, axis=0), axis=1))])
        rates = np.zeros_like(th)
        if len(qs) > 1:
            rates[:-1] = np.diff(th, axis=0) / np.diff(t)[:, None]
        vs = np.zeros((len(qs), robot.nv))
        ees = np.empty((len(qs), robot.dim))
        for k, q in enumerate(qs):
            kin = robot.kinematics(q)
            vs[k, robot.nb :] = rates[k]
            vs[k, : robot.nb] = kin.reaction @ rates[k]
            ees[k] = kin.points[-1]
        return Trajectory.from_states(robot, t, qs, vs, ees)
