"""The arrays of a growing RRT tree, and the state each vertex's edges start from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners.rrt.edges import EdgeKernel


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

    def __init__(self, kernel: EdgeKernel, robot: Any, q0: np.ndarray, capacity: int):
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
