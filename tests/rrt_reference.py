"""The RRT growth as it was before the batched kernel: the reference the fast growth must match.

A plain transcription of the tree growth of ``ovf_pin.planners.rrt`` at commit 2b0d847, built
on the robot's public ``propagate`` and the checker's ``clearance_and_points``: one KD-tree
query per sample, one ``propagate`` and one distance pass per sub-step, bisection by
recursion. :func:`grow_reference` returns the vertex arrays, so a test (and
``benchmarks/bench_rrt_tree.py --compare``) can check that the fast growth builds the same
tree for the same seed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

_ARC_MARGIN = 1.05


class _NearestIndex:
    """Nearest neighbour in the joint space: a KD-tree rebuilt now and then plus a buffer."""

    def __init__(self, points: np.ndarray, rebuild_every: int = 1000):
        self._points = points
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


def _certified_substep(robot, checker, q, g, clear_a, pts_a, joints_to, depth):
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
    first = _certified_substep(robot, checker, q, g, clear_a, pts_a, mid, depth - 1)
    if first is None:
        return None
    return _certified_substep(robot, checker, *first, joints_to, depth - 1)


def _extend(robot, checker, options, q_from, g_from, joints_to, length, start):
    n_sub = max(1, math.ceil(length / options.resolution))
    theta_a = q_from[robot.nbq :]
    q, g = q_from, g_from
    clear_a, pts_a = start
    for k in range(1, n_sub + 1):
        target = theta_a + (joints_to - theta_a) * (k / n_sub)
        out = _certified_substep(
            robot, checker, q, g, clear_a, pts_a, target, options.max_bisections
        )
        if out is None:
            return None
        q, g, clear_a, pts_a = out
    return q, g, clear_a, pts_a


def grow_reference(scenario, options) -> dict[str, np.ndarray | int]:
    """Grow the tree of ``options`` (an ``RRTOptions``) the pre-kernel way.

    Returns:
        ``joints`` (N, n), ``q`` (N, nq), ``parent`` (N,), ``ee`` (N, dim), ``cost`` (N,),
        ``samples`` and ``rejected``.
    """
    o = options
    robot, checker = scenario.robot, scenario.checker
    rng = np.random.default_rng(o.seed)
    cap = int(o.vertices)
    n, nq, dim = robot.n_joints, robot.nq, robot.dim
    joints = np.empty((cap, n))
    qs = np.empty((cap, nq))
    parent = np.empty(cap, dtype=np.int64)
    ees = np.empty((cap, dim))
    cost = np.empty(cap)
    reactions = np.empty((cap, robot.nb, n))
    clears = np.empty(cap)
    points = np.empty((cap, n + 1, dim))
    q0 = np.array(scenario.initial.q, dtype=float)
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
        edge = _extend(
            robot,
            checker,
            o,
            qs[i],
            reactions[i],
            joints[i] + delta,
            length,
            (clears[i], points[i]),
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
    return {
        "joints": joints[:count].copy(),
        "q": qs[:count].copy(),
        "parent": parent[:count].copy(),
        "ee": ees[:count].copy(),
        "cost": cost[:count].copy(),
        "samples": samples,
        "rejected": rejected,
    }
