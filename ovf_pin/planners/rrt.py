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

Goal bias (beyond the paper, option ``goal_bias``): with that probability per iteration the
vertex whose end effector is nearest the target is extended toward it by certified
resolved-rate steps instead of toward a random sample; the tree then belongs to one target
and is grown per query (see :class:`RRTOptions`).

Speed: the sub-step algebra (G at the middle and end, the RKMK4 stages with the base's
right Jacobian, the certificate, the link end points and the nearest-neighbour buffer) runs
compiled (:mod:`ovf_pin.planners._rrt_kernel`, numba) around the Pinocchio CRBA, integrate and
Coal distance calls; the tree is the one of the plain NumPy formulation kept in
``tests/rrt_reference.py`` (same parents and joints, base poses within 1e-15). With the
compiled batch of :mod:`ovf_pin._native` (and the paper's segments), whole edges and the plain
tree's whole growth loop run compiled too, those calls made by C++ (``RrtCalls``): the same
tree bit for bit, about 3x faster; Python then only draws the sample blocks and rebuilds
the KD-tree.
"""

from __future__ import annotations

import hashlib
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.spatial import cKDTree

from ovf_pin import _native
from ovf_pin._compile_time import Stopwatch
from ovf_pin._native import phases
from ovf_pin.errors import PlanningInputError, TrajectoryError
from ovf_pin.model import CollisionMode
from ovf_pin.model.propagation import propagate_segment
from ovf_pin.planners import _rrt_kernel
from ovf_pin.planners.base import Planner, PlannerOptions, PlanResult, Status
from ovf_pin.trajectory import Trajectory

__all__ = ["RRTOptions", "RRTPlanner", "RRTTree"]

#: Margin on the chord displacement for the arc travelled by a point in a short sub-step.
_ARC_MARGIN = 1.05
#: Samples drawn from the generator at once (the same stream as one draw per sample).
_SAMPLE_BLOCK = 256
#: Largest number of resolved-rate steps of one goal-biased extension.
_GOAL_STEPS = 10
#: Vertices added before the joint-space KD-tree is rebuilt (they are searched by brute force
#: until then): a rebuild costs O(N log N), the brute force O(buffer) per sample; at 100 000
#: case-1 vertices 4096 spends about as much on each, ~1 s in all, against ~3 s with 1000.
_REBUILD_EVERY = 4096
_ARG1 = pin.ArgumentPosition.ARG1


#: Largest RRTOptions.max_bisections: 2^-60 of a sub-step is below double precision.
MAX_BISECTIONS = 60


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
        time_limit: Stop growing after this wall time of growth [s], compilation of kernels
            not counted (0: no limit). A tree
            cut by time depends on the machine's speed; the default keeps the tree a function
            of the seed.
        t_f: Time of motion the returned path is retimed to for output [s].
        goal_bias: Probability per iteration of a goal-biased extension instead of a random
            one (beyond the paper, for 6-7-DoF arms; 0: the paper's RRT). The vertex whose
            end effector is nearest the target is extended toward it by certified
            resolved-rate steps θ += J_D^# e (up to 10 per extension, each one edge with
            the same certificate and zero-momentum propagation). The tree then depends on
            the target: it is grown per query, stops at the first vertex within
            ``tolerance`` of the target (``vertices`` is the cap) and carries the target in
            its fingerprint.
        goal_step: Task-space length of one resolved-rate step, |e| <= goal_step [m]; the
            joint step is also kept within ``step``.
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
    goal_bias: float = 0.0
    goal_step: float = 0.02
    time_limit: float = 0.0

    def validate(self) -> None:
        """At least one vertex besides the root; positive lengths; tolerance >= 0."""
        if self.vertices < 2:
            raise PlanningInputError(
                f"option vertices must be at least 2 (the root and one more), got {self.vertices}"
            )
        self._positive("step", "resolution", "t_f", "goal_step")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise PlanningInputError(
                f"option goal_bias is a probability in [0, 1], got {self.goal_bias!r}"
            )
        self._nonnegative(
            "tolerance", "connect_radius", "max_bisections", "max_samples", "seed", "time_limit"
        )
        if self.max_bisections > MAX_BISECTIONS:
            raise PlanningInputError(
                f"option max_bisections must be at most {MAX_BISECTIONS} (each halves the "
                f"sub-step: {MAX_BISECTIONS} already reach 1e-18 of it), got {self.max_bisections}"
            )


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
        build_time_s: Wall time of the growth [s], less the time spent compiling kernels.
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
    """Nearest neighbour in the joint space: a KD-tree rebuilt now and then plus a buffer.

    Vertices [0, indexed) are in the KD-tree, [indexed, count) in a buffer searched by brute
    force. Samples are queried against the KD-tree in blocks (:meth:`prefetch`): one
    ``cKDTree.query`` for many samples instead of one call per sample, the answer unchanged.
    """

    def __init__(self, points: np.ndarray, rebuild_every: int | None = None):
        self._points = points  # (capacity, n), rows [0, count) valid
        self._count = 0
        self._indexed = 0
        self._kd: cKDTree | None = None
        self._rebuild_every = _REBUILD_EVERY if rebuild_every is None else int(rebuild_every)
        self._block: np.ndarray | None = None  # samples (B, n) prefetched against the KD-tree
        self._block_d2: list[float] = []
        self._block_i: list[int] = []
        self._block_kd: cKDTree | None = None

    def add(self, count: int) -> None:
        self._count = count
        if count - self._indexed >= self._rebuild_every:
            # Unbalanced, uncompacted: built about twice as fast; the nearest vertex and its
            # distance are the same (exact search either way).
            self._kd = cKDTree(self._points[:count], balanced_tree=False, compact_nodes=False)
            self._indexed = count

    def prefetch(self, block: np.ndarray) -> None:
        """Remember the samples (B, n) that :meth:`nearest_in_block` will be asked about."""
        self._block = block
        self._block_kd = None

    def block_answers(self, j: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """The KD-tree's nearest vertex and squared distance (B,) for rows >= j of the block.

        For :func:`~ovf_pin.planners._rrt_kernel.grow_block`: the numbers
        :meth:`nearest_in_block` starts from (re-queried when the KD-tree was rebuilt), and
        whether there is a KD-tree yet.
        """
        if self._kd is None:
            return np.zeros(len(self._block), np.int64), np.zeros(len(self._block)), False
        if self._requery(j):
            self._answers = (
                np.array(self._block_i, dtype=np.int64),
                np.array(self._block_d2, dtype=float),
            )
        return (*self._answers, True)

    def _requery(self, j: int) -> bool:
        """Query rows >= j of the block again if the KD-tree was rebuilt; whether it was."""
        if self._block_kd is self._kd:
            return False
        d, i = self._kd.query(self._block[j:])
        self._block_d2 = [0.0] * j + [float(x) ** 2 for x in d]
        self._block_i = [0] * j + i.tolist()
        self._block_kd = self._kd
        return True

    def nearest_in_block(self, j: int) -> int:
        """Nearest vertex to row ``j`` of the prefetched block (same answer as a single query)."""
        best_i, best_d = -1, math.inf
        if self._kd is not None:
            self._requery(j)
            best_i, best_d = self._block_i[j], self._block_d2[j]
        lo, hi = self._indexed, self._count
        if hi > lo:
            k = _rrt_kernel.nearest_row(self._points, lo, hi, self._block[j], best_d)
            if k >= 0:
                best_i = k
        return best_i


class _EdgeKernel:
    """Zero-momentum propagation and certification of straight joint-space edges.

    The arithmetic of :meth:`~ovf_pin.model.FreeFloatingRobot.propagate` (one RKMK4 step per
    sub-step, G = -M_bb^-1 M_bm from CRBA) and of
    :meth:`~ovf_pin.geometry.CollisionChecker.clearance_and_points` (one
    ``pin.computeDistances`` pass and the link end points), with its own Pinocchio and Coal
    data: per sub-step two ``pin.crba``, one ``pin.integrate`` and one
    ``pin.computeDistances``; the small dense algebra between them (the solves, the RKMK
    stages with the base's right Jacobian, the certificate, the forward kinematics of the link
    end points) is compiled in :mod:`ovf_pin.planners._rrt_kernel`. The Coal distance results
    are fetched once as wrappers (Pinocchio's containers hand out references, so they see
    every later pass).

    Args:
        robot: The robot (planar or free-flyer base, any number of 1-DoF joints).
        checker: Its collision checker; the geometry model and distance requests are copied.
    """

    def __init__(self, robot: Any, checker: Any):
        model = robot.model
        self.model = model
        self.nb, self.nbq, self.nv, self.dim = robot.nb, robot.nbq, robot.nv, robot.dim
        self._crba_data = model.createData()
        self._scratch_q = pin.neutral(model)  # base pose of the CRBA calls (M ignores it)
        self._gmodel = checker.geometry_model
        self._fk_data = model.createData()
        self._gdata = checker.geometry_data("all")  # the checker's request settings
        self._results = list(self._gdata.distanceResults)
        # Real geometry (capsules, meshes), or a satellite body that moves with the base: the
        # checker's witnesses and per-pair motion bounds certify every point of every body.
        # The paper's segments keep the compiled link-point certificate (the same float).
        self._checker = checker
        self._generic = checker.mode is not CollisionMode.SEGMENTS or robot.satellite is not None
        self._joint_placements = [
            self._fk_data.oMi[robot.joint_id(k)] for k in range(robot.n_joints)
        ]
        frame = model.frames[robot._ee_frame_id]
        self._ee_placement = self._fk_data.oMi[frame.parentJoint]
        self._ee_local = frame.placement.translation.copy()
        self.n_points = robot.n_joints + 1
        joint_ids = [robot.joint_id(k) for k in range(robot.n_joints)]
        # Link end points by the compiled forward kinematics of the chain when the end
        # effector hangs on the last joint and the base is planar (nq 4) or a free flyer
        # (nq 7), as for every FreeFloatingRobot; else read them from Pinocchio's
        # placements after the distance pass.
        self._chain = None
        if frame.parentJoint == joint_ids[-1] and robot.nbq in (4, 7):
            try:
                self._chain = _rrt_kernel.chain_of(model, joint_ids)
            except ValueError:  # a joint type the compiled kinematics does not know
                self._chain = None
        # Whole edges in one compiled call (the paper's segments and the compiled link
        # points), its Pinocchio/Coal calls through the native batch; else sub-step by
        # sub-step from Python (the same numbers, slower).
        self._calls = None
        if not self._generic and self._chain is not None and (native := _native.load()):
            self._calls = native.RrtCalls(
                model, self._crba_data, self._fk_data, self._gmodel, self._gdata
            )
            self._fns = phases.rrt_addresses(native)

    def reaction(self, joints: np.ndarray) -> np.ndarray:
        """G (nb, n) = -M_bb^-1 M_bm at joint positions ``joints`` (n,)."""
        q = self._scratch_q
        q[self.nbq :] = joints
        m = pin.crba(self.model, self._crba_data, q)
        nb = self.nb
        _, _, x, info = _dgesv(m[:nb, :nb], m[:nb, nb:])
        if info != 0:
            raise PlanningInputError(f"singular base inertia at joints {joints.tolist()}")
        return -x

    def clearance_and_points(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest arm-obstacle distance [m] and the link end points (n+1, dim) at ``q``.

        With real geometry: the smallest distance over every checked pair and the checker's
        witnesses (:meth:`~ovf_pin.geometry.CollisionChecker.clearance_and_witness`; the last
        row is the end effector).
        """
        if self._generic:
            return self._checker.clearance_and_witness(q)
        pin.computeDistances(self.model, self._fk_data, self._gmodel, self._gdata, q)
        clearance = min([r.min_distance for r in self._results], default=math.inf)
        dim = self.dim
        if self._chain is not None:
            pts = _rrt_kernel.link_points(q, self.nbq, *self._chain, self._ee_local, dim)
            return float(clearance), pts
        pts = np.empty((self.n_points, dim))
        for k, placement in enumerate(self._joint_placements):
            pts[k] = placement.translation[:dim]
        pts[-1] = self._ee_placement.act(self._ee_local)[:dim]
        return float(clearance), pts

    def grow(
        self,
        q_from: np.ndarray,
        g_from: np.ndarray,
        clear_from: float,
        pts_from: np.ndarray,
        joints_to: np.ndarray,
        length: float,
        resolution: float,
        max_bisections: int,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """:func:`_grow_edge` in one compiled call (only when ``self._calls`` is set)."""
        calls = self._calls
        code, q, g, clear, pts = _rrt_kernel.grow_edge(
            self._fns, calls.address, q_from, np.ascontiguousarray(g_from), float(clear_from),
            pts_from, joints_to, float(length), float(resolution), int(max_bisections),
            _ARC_MARGIN, (self.nbq, *self._chain, self._ee_local, self.dim),
        )  # fmt: skip
        if code == _rrt_kernel.EDGE_DONE:
            return q, g, clear, pts
        if code == _rrt_kernel.EDGE_REJECTED:
            return None
        raise RuntimeError(f"the native RRT sub-step failed: {calls.last_error}")

    def substep(
        self,
        q: np.ndarray,
        g: np.ndarray,
        clear_a: float,
        pts_a: np.ndarray,
        joints_to: np.ndarray,
        depth: int,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """Propagate q -> ``joints_to`` at zero momentum and certify it; None if rejected.

        The end must be clear; the motion in between is certified when every link point
        moves less than the clearances at both ends (see the module docstring), else the
        sub-step is halved up to ``depth`` times.

        Args:
            q: Start configuration (nq,).
            g: G (nb, n) at the start joints.
            clear_a: Clearance at the start [m].
            pts_a: Link end points (n+1, dim) at the start [m].
            joints_to: Joint positions (n,) at the end.
            depth: Bisections left.

        Returns:
            (q, G, clearance, link end points) at the end.
        """
        theta_a = q[self.nbq :]
        try:
            q_b, g_b = propagate_segment(
                self.model, self._crba_data, self._scratch_q, q, joints_to, g
            )
        except ZeroDivisionError:
            raise PlanningInputError(
                f"singular base inertia or RKMK Jacobian between joints {theta_a.tolist()} and "
                f"{joints_to.tolist()}; check the URDF's satellite <inertial>"
            ) from None
        clear_b, pts_b = self.clearance_and_points(q_b)
        if clear_b <= 0.0:
            return None
        if self._generic:
            ok = self._checker.certifies(clear_a, pts_a, clear_b, pts_b, _ARC_MARGIN)
        else:
            ok = _rrt_kernel.certified(pts_a, pts_b, clear_a + clear_b, _ARC_MARGIN)
        if ok:
            return q_b, g_b, clear_b, pts_b
        if depth <= 0:
            return None
        mid = 0.5 * (theta_a + joints_to)
        first = self.substep(q, g, clear_a, pts_a, mid, depth - 1)
        if first is None:
            return None
        return self.substep(*first, joints_to, depth - 1)


def _grow_edge(
    kernel: _EdgeKernel,
    q_from: np.ndarray,
    g_from: np.ndarray,
    clear_from: float,
    pts_from: np.ndarray,
    joints_to: np.ndarray,
    length: float,
    resolution: float,
    max_bisections: int,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
    """Propagate and certify the edge q_from -> joints_to in sub-steps; None if rejected.

    Args:
        kernel: The edge kernel of the scenario.
        q_from: Start configuration (nq,).
        g_from: Zero-momentum map G (nb, n) at the start.
        clear_from: Clearance at the start [m].
        pts_from: Link end points (n+1, dim) at the start [m], world frame.
        joints_to: Joint positions (n,) at the end.
        length: Joint-space length of the edge [rad].
        resolution: Largest sub-step length [rad].
        max_bisections: How often a sub-step may be halved.

    Returns:
        (q (nq,), G (nb, n), clearance [m], link end points (n+1, dim)) at the end.
    """
    if kernel._calls is not None:
        try:
            return kernel.grow(
                q_from, g_from, clear_from, pts_from, joints_to, length, resolution,
                max_bisections,
            )  # fmt: skip
        except ZeroDivisionError:
            raise PlanningInputError(
                f"singular base inertia or RKMK Jacobian on the edge from joints "
                f"{q_from[kernel.nbq :].tolist()} to {np.asarray(joints_to).tolist()}; check "
                "the URDF's satellite <inertial>"
            ) from None
    n_sub = max(1, math.ceil(length / resolution))
    theta_a = q_from[kernel.nbq :]
    q, g, clear, pts = q_from, g_from, clear_from, pts_from
    substep = kernel.substep
    for k in range(1, n_sub + 1):
        target = theta_a + (joints_to - theta_a) * (k / n_sub)
        out = substep(q, g, clear, pts, target, max_bisections)
        if out is None:
            return None
        q, g, clear, pts = out
    return q, g, clear, pts


class _Growth:
    """The arrays of a growing tree, and what each vertex's edges start from.

    Args:
        kernel: The scenario's edge kernel.
        robot: The robot.
        q0: Root configuration (nq,).
        capacity: Largest number of vertices.

    Raises:
        PlanningInputError: If the root touches an enlarged obstacle.
    """

    def __init__(self, kernel: _EdgeKernel, robot: Any, q0: np.ndarray, capacity: int):
        self.kernel = kernel
        self.capacity = capacity
        n, nbq = robot.n_joints, robot.nbq
        self._nbq = nbq
        self.joints = np.empty((capacity, n))
        self.q = np.empty((capacity, robot.nq))
        self.parent = np.empty(capacity, dtype=np.int64)
        self.ee = np.empty((capacity, robot.dim))
        self.cost = np.empty(capacity)
        self.blocked = np.zeros(capacity, dtype=bool)  # goal extension from it failed
        self.joints[0], self.q[0], self.parent[0], self.cost[0] = q0[nbq:], q0, -1, 0.0
        g0 = kernel.reaction(self.joints[0])
        clear0, pts0 = kernel.clearance_and_points(q0)
        # G (cap, nb, n), clearance (cap,) [m] and link end points (cap, n+1, dim) [m] (the
        # checker's witnesses with real geometry) of each vertex: where its edges start.
        self.reactions = np.empty((capacity, *g0.shape))
        self.clears = np.empty(capacity)
        self.points = np.empty((capacity, *pts0.shape))
        self.reactions[0], self.clears[0], self.points[0] = g0, clear0, pts0
        self.ee[0] = robot.ee_position(q0)
        if clear0 <= 0.0:
            raise PlanningInputError("the initial state touches an enlarged obstacle")
        self.count = 1

    def start_of(self, i: int) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """(q, G, clearance, link end points) of vertex i: where its edges start."""
        return self.q[i], self.reactions[i], float(self.clears[i]), self.points[i]

    def add(
        self, edge: tuple[np.ndarray, np.ndarray, float, np.ndarray], i: int, length: float
    ) -> int:
        """Append the end of a certified edge from vertex i; returns the new vertex count."""
        k = self.count
        q_new, self.reactions[k], self.clears[k], pts = edge
        self.points[k] = pts
        self.joints[k] = q_new[self._nbq :]
        self.q[k] = q_new
        self.parent[k] = i
        self.ee[k] = pts[-1]
        self.cost[k] = self.cost[i] + length
        self.count = k + 1
        return self.count

    def reached(self, goal: np.ndarray, tolerance: float) -> bool:
        """Whether the newest vertex's end effector lies within ``tolerance`` [m] of goal."""
        diff = self.ee[self.count - 1] - goal
        return math.sqrt(diff @ diff) <= tolerance

    def nearest_open(self, goal: np.ndarray) -> int:
        """The vertex whose end effector is nearest goal, not blocked; -1 if all are."""
        diff = self.ee[: self.count] - goal
        d2 = np.einsum("ij,ij->i", diff, diff)
        d2[self.blocked[: self.count]] = np.inf
        i = int(np.argmin(d2))
        return i if np.isfinite(d2[i]) else -1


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
        self._edge_kernel: _EdgeKernel | None = None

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
    def build(self, progress: Callable[[int], None] | None = None, target: Any = None) -> RRTTree:
        """Grow the tree (once); ``progress(n_vertices)`` is called every 1000 vertices.

        Args:
            progress: Called with the vertex count every 1000 vertices.
            target: P_T (dim,) [m] for a goal-biased tree (``goal_bias > 0``): the tree is
                grown toward it and stops at the first vertex within ``tolerance`` of it.
                Ignored (the paper's target-free tree) when ``goal_bias == 0``.

        Raises:
            PlanningInputError: Another thread is planning or building with this planner.
        """
        with self._exclusive():
            return self._build_tree(progress, target)

    def _build_tree(self, progress: Callable[[int], None] | None, target: Any) -> RRTTree:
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
        compiled = goal is None and kernel._calls is not None  # the same tree, faster
        # The limit counts the growth: not the set-up, not the compilation of kernels.
        limit = o.time_limit if o.time_limit > 0.0 else math.inf
        growing = Stopwatch()
        if compiled:
            samples, rejected = self._grow_compiled(
                grown, index, rng, max_samples, progress, limit, growing
            )
        while not compiled and grown.count < cap and samples < max_samples:
            if limit < math.inf and growing.work_s > limit:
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
            x = block[j]
            j += 1
            theta_i = grown.joints[i]
            delta = x - theta_i
            length = math.sqrt(delta @ delta)
            if length < 1e-12:
                rejected += 1
                continue
            if length > step:
                delta *= step / length
                length = step
            edge = _grow_edge(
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
        growth = np.array([o.step, o.resolution, o.max_bisections, _ARC_MARGIN], dtype=float)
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
                grown.clears, grown.points, growth,
                (kernel.nbq, *kernel._chain, kernel._ee_local, kernel.dim),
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
                edge = _grow_edge(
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

    def _kernel(self) -> _EdgeKernel:
        if self._edge_kernel is None:
            self._edge_kernel = _EdgeKernel(self.scenario.robot, self.scenario.checker)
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
            edge = _grow_edge(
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


def polyline_trajectory(robot: Any, qs: np.ndarray) -> Trajectory:
    """Vertices ``qs`` (N, nq) as a trajectory at 1 rad/s along the joint polyline.

    Times are the joint-space arc length [rad] / (1 rad/s); each state carries the constant
    rates of its outgoing edge (zero at the end) and the zero-momentum base velocity.
    Repeated vertices are dropped.
    """
    th = qs[:, robot.nbq :]
    steps = np.linalg.norm(np.diff(th, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-12])
    qs, th = qs[keep], th[keep]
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
