"""Distance queries of the collision checker: distances, proximities, clearance, contacts."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_vector
from ovf_pin.errors import GeometryError
from ovf_pin.model import CollisionMode, LinkPoint

__all__ = ["Proximity", "project_to_segment", "reset_warm_start"]


@dataclass(frozen=True)
class Proximity:
    """Closest approach between the arm and one obstacle.

    Attributes:
        obstacle: Obstacle index.
        distance: Signed distance d [m]: positive when apart, negative when penetrating.
        arm_point: Closest point on the arm, P_r (dim,) [m], world frame. In ``SEGMENTS`` mode
            it lies on the link segment; in ``CAPSULES`` and ``URDF`` modes it is the true
            nearest point on the geometry (capsule surface, mesh hull, primitive), which is
            generally off the segment. Planners must use ``arm_point`` with ``joint`` (the
            body it moves with) for J_D, not ``where``.
        obstacle_point: Closest point on the obstacle, P_D (dim,) [m], world frame.
        where: Link and position along its segment: in ``SEGMENTS`` mode the exact location
            of P_r; otherwise the link of ``joint`` and the projection of P_r on that link's
            segment (an approximate location, for plots and diagnostics).
        joint: Pinocchio joint index of the arm-side body that P_r belongs to.
    """

    obstacle: int
    distance: float
    arm_point: np.ndarray
    obstacle_point: np.ndarray
    where: LinkPoint
    joint: int


def project_to_segment(
    a: Sequence[float], b: Sequence[float], p: Sequence[float]
) -> tuple[float, tuple[float, ...]]:
    """Closest point to p on the segment a -> b, in plain floats (any dimension).

    Returns:
        (s in [0, 1], the point a + s (b - a)); s = 0 for a degenerate segment.
    """
    if len(a) == 2:  # the planners' inner loop: plain arithmetic is several times faster
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        ll = dx * dx + dy * dy
        s = 0.0
        if ll > 1e-24:
            s = ((p[0] - ax) * dx + (p[1] - ay) * dy) / ll
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        return s, (ax + s * dx, ay + s * dy)
    ab = [bk - ak for ak, bk in zip(a, b, strict=True)]
    ll = sum(x * x for x in ab)
    s = 0.0
    if ll > 1e-24:
        s = sum((pk - ak) * dk for pk, ak, dk in zip(p, a, ab, strict=True)) / ll
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    return s, tuple(ak + s * dk for ak, dk in zip(a, ab, strict=True))


_NO_GUESS = np.array([1.0, 0.0, 0.0])
_NO_SUPPORT_HINT = np.zeros(2, dtype=np.int32)


def reset_warm_start(gdata: pin.GeometryData) -> None:
    """Forget the GJK warm start of every distance request of ``gdata``.

    Pinocchio's distance requests start each GJK from the previous query's result
    (``enable_cached_gjk_guess``): the nearest points then depend slightly on what was asked
    before (1e-13 m in general; a whole face apart where they are not unique, e.g. parallel
    faces). The field planners reset at the start of every run, so a run's result depends on
    its target and γ set only, not on the runs planned before it or beside it in a batch.
    After the reset the next query equals a fresh ``GeometryData``'s (tested).
    """
    for req in gdata.distanceRequests:
        req.cached_gjk_guess = _NO_GUESS
        req.cached_support_func_guess = _NO_SUPPORT_HINT


class _DistanceQueries:
    """Queries of :class:`~ovf_pin.geometry.CollisionChecker` at one configuration."""

    # ------------------------------------------------------------------ arm queries
    def _compute(self, q: np.ndarray) -> None:
        pin.computeDistances(self.robot.model, self._data, self._gmodel, self._gdata, q)

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distances (n_links, m) [m] between each link and each enlarged obstacle.

        In ``URDF`` mode a link's distance is the smallest over the objects on its joint
        (``inf`` for a link without collision geometry).
        """
        q = self.robot.check_q(q)
        self._compute(q)
        results = self._results
        n, m = self.robot.n_joints, self.n_obstacles
        if self._pairs is not None:
            return np.array(
                [[results[p].min_distance for p in row] for row in self._pairs], dtype=float
            ).reshape(n, m)
        return np.array(
            [
                [min((results[p].min_distance for p in cell), default=math.inf) for cell in row]
                for row in self._link_pairs
            ],
            dtype=float,
        ).reshape(n, m)

    def proximities(self, q: np.ndarray) -> list[Proximity]:
        """For each obstacle, the closest point on the arm P_r, on the obstacle P_D, and d.

        Only the arm-side objects on moving joints count (``obstacle_pairs``); contacts of
        the satellite and self contacts are in :meth:`all_clearance`.

        Args:
            q: Configuration (nq,).

        Returns:
            One :class:`Proximity` per obstacle, in obstacle order.
        """
        q = self.robot.check_q(q)
        return self._proximities(q)

    def _proximities(self, q: np.ndarray) -> list[Proximity]:
        """:meth:`proximities` without input checks, for planner inner loops."""
        pin.computeDistances(self.robot.model, self._data, self._gmodel, self._gdata_obs, q)
        results = self._results_obs
        dim = self.robot.dim
        arm_joint = self._arm_joint
        segments = self.mode is CollisionMode.SEGMENTS
        out = []
        for i, row in enumerate(self.obstacle_pairs):
            best_a = 0
            best_d = math.inf
            for a, p in enumerate(row):
                d = results[p].min_distance
                if d < best_d:
                    best_d = d
                    best_a = a
            r = results[row[best_a]]
            joint = arm_joint[best_a]
            p_arm = r.getNearestPoint1()[:dim].copy()
            p_obs = r.getNearestPoint2()
            where, p_seg = self._locate(joint - 2, p_arm)
            point = p_seg if segments else p_arm
            out.append(Proximity(i, float(best_d), point, p_obs[:dim].copy(), where, joint))
        return out

    def _locate(self, link: int, point: np.ndarray) -> tuple[LinkPoint, np.ndarray]:
        """Project a world point onto link ``link``'s segment: (LinkPoint, point on segment)."""
        oMi = self._data.oMi[self.robot.joint_id(link)]
        dim = self.robot.dim
        a = oMi.translation[:dim].tolist()
        b = oMi.act(self.robot._segment_end_local[link])[:dim].tolist()
        s, p_seg = project_to_segment(a, b, point.tolist())
        return LinkPoint(link, s), np.array(p_seg)

    def all_clearance(self, q: np.ndarray) -> float:
        """Smallest signed distance [m] over every checked pair (inf if there is none).

        The pairs: arm objects and objects fixed to the satellite vs the enlarged obstacles,
        satellite body vs arm, link vs link. This is what stopping rules check: <= 0 is a
        collision.
        """
        q = self.robot.check_q(q)
        self._compute(q)
        return float(min((r.min_distance for r in self._results), default=math.inf))

    def pair_clearances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance (n_pairs,) [m] of every checked pair, in ``collisionPairs`` order.

        The pairs of :meth:`all_clearance`, whose value is the smallest of these.
        """
        q = self.robot.check_q(q)
        self._compute(q)
        return np.fromiter((r.min_distance for r in self._results), float, len(self._results))

    def clearance_over(self, q: np.ndarray, pairs: np.ndarray) -> float:
        """Smallest signed distance [m] over the checked pairs ``pairs`` (indices) only.

        The same query as :meth:`all_clearance` for a subset of its pairs (inf for none):
        where the other pairs are known to be far, what a local search needs at a fraction of
        the cost.
        """
        q = self.robot.check_q(q)
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gmodel, self._gdata, q)
        gmodel, gdata = self._gmodel, self._gdata
        return min(
            (pin.computeDistance(gmodel, gdata, int(k)).min_distance for k in pairs),
            default=math.inf,
        )

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether any checked pair touches or penetrates (see :meth:`all_clearance`)."""
        return self.all_clearance(q) <= 0.0

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[int, int]]:
        """(link, obstacle) pairs that touch or penetrate, link and obstacle indices."""
        d = self.distances(q)
        return [(int(k), int(i)) for k, i in zip(*np.nonzero(d <= 0.0), strict=True)]

    def colliding_objects(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Names of the geometry objects of every touching or penetrating pair, any kind.

        Arm objects are named as in the URDF collision model (``link_k`` for segments and
        capsules), obstacles ``obstacle_i``, the satellite ``satellite_body``.
        """
        q = self.robot.check_q(q)
        self._compute(q)
        objects = self._gmodel.geometryObjects
        return [
            (objects[p.first].name, objects[p.second].name)
            for p, r in zip(self._gmodel.collisionPairs, self._results, strict=True)
            if r.min_distance <= 0.0
        ]

    def min_clearance(self, q: np.ndarray) -> float:
        """Smallest signed distance [m] from the arm to the enlarged obstacles (inf if none)."""
        if self.n_obstacles == 0:
            return float("inf")
        return float(self.distances(q).min())

    # ------------------------------------------------------------------ free queries
    def _point(self, p: np.ndarray, name: str) -> np.ndarray:
        return as_vector(p, self.robot.dim, name, error=GeometryError)

    def segment_hits(self, p0: np.ndarray, p1: np.ndarray, *, enlarged: bool = True) -> list[bool]:
        """For each obstacle, whether the segment p0 -> p1 meets it (e.g. P_ee -> P_T).

        Args:
            p0: Segment start (dim,) [m], world frame.
            p1: Segment end (dim,) [m], world frame.
            enlarged: Test the enlarged obstacles (default) or the real ones.
        """
        a = self._point(p0, "segment start")
        b = self._point(p1, "segment end")
        boxes = self.enlarged if enlarged else self.obstacles
        return [box._intersects_segment(a, b) for box in boxes]

    def obstacle_containing(self, point: np.ndarray, *, enlarged: bool = True) -> int | None:
        """Index of the first obstacle that contains a world point, or ``None``."""
        p = self._point(point, "point")
        boxes = self.enlarged if enlarged else self.obstacles
        for i, box in enumerate(boxes):
            if box.contains(p):
                return i
        return None
