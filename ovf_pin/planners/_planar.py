"""Planar fast path for the inner loop of the force-field planners, in Python floats.

At every step OVF and APF need the link end points, the generalized Jacobian J_D (eq. 16) at
a few points, the closest points between the links and each obstacle, and whether the segment
P_ee -> P_T meets each obstacle. The numpy reference (:class:`~ovf_pin.model.Kinematics`,
:class:`~ovf_pin.geometry.CollisionChecker`, :meth:`~ovf_pin.obstacles.Box.intersects_segment`)
spends most of its time in NumPy call overhead on 2-vectors. This module computes the same
quantities with Python floats around the same Pinocchio and Coal calls (one
``computeJointJacobians``, one ``crba``, one ``computeDistances`` per step).
``tests/test_planar_kernel.py`` checks every quantity against the reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ovf_pin.geometry import project_to_segment
from ovf_pin.model import _solve
from ovf_pin.obstacles import segment_meets_box
from ovf_pin.scenario import Scenario

__all__ = ["PlanarFrame", "PlanarKernel", "pinv_apply"]

#: A closest approach: (d, P_r x, P_r y, P_D x, P_D y, link index, s along the link).
Approach = tuple[float, float, float, float, float, int, float]


def pinv_apply(
    row_x: Sequence[float], row_y: Sequence[float], cols: int, fx: float, fy: float
) -> list[float]:
    """J^# f for the 2 x ``cols`` block J = [row_x[:cols]; row_y[:cols]] (Moore-Penrose).

    Closed forms through the Gram matrix; ``numpy.linalg.pinv`` when it is (nearly) singular.
    """
    if cols == 1:
        a, b = row_x[0], row_y[0]
        g = a * a + b * b
        if g > 1e-20:
            return [(a * fx + b * fy) / g]
    else:
        sxx = sxy = syy = 0.0
        for i in range(cols):
            a, b = row_x[i], row_y[i]
            sxx += a * a
            sxy += a * b
            syy += b * b
        det = sxx * syy - sxy * sxy
        tr = sxx + syy
        if cols >= 2 and tr > 0.0 and abs(det) > 1e-10 * tr * tr:
            wx = (syy * fx - sxy * fy) / det
            wy = (sxx * fy - sxy * fx) / det
            return [row_x[i] * wx + row_y[i] * wy for i in range(cols)]
    jac = np.array([row_x[:cols], row_y[:cols]], dtype=float)
    return (np.linalg.pinv(jac) @ np.array([fx, fy])).tolist()


class PlanarFrame:
    """The data of one configuration, in floats.

    Attributes:
        points: (x, y) of P_1..P_n then P_ee [m], world frame.
        approaches: One :data:`Approach` per obstacle (against the enlarged obstacles).
    """

    __slots__ = ("_base", "_joint", "approaches", "points")

    def __init__(
        self,
        points: list[tuple[float, float]],
        joint: tuple[list[float], list[float], list[float]],
        base: tuple[list[float], list[float], list[float]],
        approaches: list[Approach],
    ):
        self.points = points
        self._joint = joint
        self._base = base
        self.approaches = approaches

    @property
    def ee(self) -> tuple[float, float]:
        """P_ee (x, y) [m]."""
        return self.points[-1]

    def jd(self, link: int, px: float, py: float) -> tuple[list[float], list[float]]:
        """Rows (x, y) of J_D (eq. 16) at the world point (px, py) on link ``link``.

        A point p moves with each spatial column [v_O; ω] as v_O + ω_z ẑ × p. Joints up to
        ``link`` move it directly; every joint moves it through the base reaction G, which
        enters through the precomputed products of the base columns with G.
        """
        jx, jy, wz = self._joint
        bx, by, bw = self._base
        row_x = [bx[i] - py * bw[i] for i in range(len(bx))]
        row_y = [by[i] + px * bw[i] for i in range(len(by))]
        for i in range(link + 1):
            row_x[i] += jx[i] - py * wz[i]
            row_y[i] += jy[i] + px * wz[i]
        return row_x, row_y


class PlanarKernel:
    """Evaluates :class:`PlanarFrame` for a planar scenario.

    Args:
        scenario: A scenario whose robot has a planar base.
    """

    def __init__(self, scenario: Scenario):
        robot = scenario.robot
        if robot.dim != 2:
            raise ValueError("PlanarKernel needs a planar robot")
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        checker = scenario.checker
        self._gmodel = checker._gmodel
        self._gdata = pin.GeometryData(checker._gmodel)
        for req, ref in zip(
            self._gdata.distanceRequests, checker._gdata.distanceRequests, strict=True
        ):
            req.gjk_tolerance = ref.gjk_tolerance
            req.enable_signed_distance = ref.enable_signed_distance
        self._cdata = robot.model.createData()
        self._pairs = checker._pairs
        self._m = checker.n_obstacles
        # Wrappers of the Coal results are live references: fetch them once, per obstacle
        # then per link (indexing the result vector creates a new wrapper on every access).
        results = list(self._gdata.distanceResults)
        self._by_obstacle = [[results[row[i]] for row in self._pairs] for i in range(self._m)]
        self._nb = robot.nb
        self._boxes = [
            (
                float(b.center[0]),
                float(b.center[1]),
                float(b.rotation[0, 0]),
                float(b.rotation[1, 0]),
                float(b.half_size[0]),
                float(b.half_size[1]),
            )
            for b in checker.enlarged
        ]

    def evaluate(self, q: np.ndarray) -> PlanarFrame:
        """Points, Jacobian data and closest approaches at ``q`` (nq,)."""
        model, data, nb = self._model, self._data, self._nb
        pin.computeJointJacobians(model, data, q)
        rows = data.J[(0, 1, 5), :]  # linear x, y and angular z rows (3, nv), world frame
        points = [tuple(p) for p in self._robot._points_from(data).tolist()]
        M = pin.crba(model, data, q)
        g = -_solve(M[:nb, :nb], M[:nb, nb:])  # zero-momentum base map (nb, n), eq. (15)
        jx, jy, wz = rows[:, nb:].tolist()
        bx, by, bw = (rows[:, :nb] @ g).tolist()
        return PlanarFrame(points, (jx, jy, wz), (bx, by, bw), self._approaches(q, points))

    def _approaches(self, q: np.ndarray, points: list[tuple[float, float]]) -> list[Approach]:
        pin.computeDistances(self._model, self._cdata, self._gmodel, self._gdata, q)
        out: list[Approach] = []
        for per_link in self._by_obstacle:
            best_k, best_d, best_r = 0, math.inf, None
            for k, r in enumerate(per_link):
                d = r.min_distance
                if d < best_d:
                    best_k, best_d, best_r = k, d, r
            p_arm = best_r.getNearestPoint1()
            p_obs = best_r.getNearestPoint2()
            s, (rx, ry) = project_to_segment(
                points[best_k], points[best_k + 1], (float(p_arm[0]), float(p_arm[1]))
            )
            out.append((float(best_d), rx, ry, float(p_obs[0]), float(p_obs[1]), best_k, s))
        return out

    def to_local(self, i: int, x: float, y: float) -> tuple[float, float]:
        """A world point in the frame of enlarged obstacle ``i`` [m]."""
        cx, cy, c, s, _, _ = self._boxes[i]
        dx, dy = x - cx, y - cy
        return c * dx + s * dy, -s * dx + c * dy

    def half_size(self, i: int) -> tuple[float, float]:
        """Half side lengths of enlarged obstacle ``i`` [m]."""
        return self._boxes[i][4], self._boxes[i][5]

    def blocks(self, ax: float, ay: float, bx: float, by: float) -> list[bool]:
        """For each enlarged obstacle, whether the closed segment a -> b meets it (slab test)."""
        out = []
        for cx, cy, c, s, hx, hy in self._boxes:
            dax, day = ax - cx, ay - cy
            dbx, dby = bx - cx, by - cy
            out.append(
                segment_meets_box(
                    (c * dax + s * day, -s * dax + c * day),
                    (c * dbx + s * dby, -s * dbx + c * dby),
                    (hx, hy),
                )
            )
        return out
