"""Distances and collisions between the arm's link segments and box obstacles, on Coal.

The links are line segments between consecutive joints (Rybus 2022, Section 3.1); each is a
zero-radius Coal capsule attached to its Pinocchio joint. The obstacles, enlarged by the safe
zone, are Coal boxes fixed in the world (a planar rectangle becomes a prism of depth
:data:`PLANAR_DEPTH` about the plane z = 0, so in-plane distances are exact). One Pinocchio
``GeometryModel`` holds every link/obstacle pair and ``pin.computeDistances`` evaluates them
all in one call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_nonnegative, as_vector
from ovf_pin.errors import GeometryError
from ovf_pin.model import FreeFloatingRobot, LinkPoint
from ovf_pin.obstacles import Box

__all__ = ["PLANAR_DEPTH", "CollisionChecker", "Proximity", "project_to_segment"]

#: Extent [m] along z of the prism that stands for a planar rectangle in Coal. Penetration
#: depths (negative signed distances) are exact in the plane while shallower than half of it.
PLANAR_DEPTH = 100.0


@dataclass(frozen=True)
class Proximity:
    """Closest approach between the arm and one obstacle.

    Attributes:
        obstacle: Obstacle index.
        distance: Signed distance d [m]: positive when apart, negative when penetrating.
        arm_point: Closest point on the arm, P_r (dim,) [m], world frame.
        obstacle_point: Closest point on the obstacle, P_D (dim,) [m], world frame.
        where: Link and position along it of P_r.
    """

    obstacle: int
    distance: float
    arm_point: np.ndarray
    obstacle_point: np.ndarray
    where: LinkPoint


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


def _capsule_placement(end_local: np.ndarray) -> pin.SE3:
    """Placement of a capsule (axis z, centred) that spans 0 -> ``end_local``."""
    length = float(np.linalg.norm(end_local))
    if length < 1e-12:
        return pin.SE3(np.eye(3), np.zeros(3))
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), end_local / length)
    return pin.SE3(rot.matrix(), 0.5 * end_local)


class CollisionChecker:
    """Geometric queries between a robot's link segments and a set of box obstacles.

    Args:
        robot: The robot whose links are checked.
        obstacles: Real obstacles, planar (robot.dim == 2) or spatial (robot.dim == 3).
        safe_zone: z_Γ [m]; every query uses the obstacles enlarged by it (each side length
            + z_Γ), except where a method says otherwise.

    Raises:
        GeometryError: Obstacles of the wrong dimension or a negative safe zone.

    Contract read by the planners' field kernel (:mod:`ovf_pin.planners._kernel`); any
    change of the arm geometry (e.g. meshes instead of segments) must keep it:

    * :attr:`geometry_model`: a ``pin.GeometryModel`` holding the arm objects and the
      enlarged obstacles, evaluated with ``pin.computeDistances`` (signed distances).
    * :attr:`obstacle_pairs`: for each obstacle i, the indices into
      ``geometry_model.collisionPairs`` of the pairs (arm object, enlarged obstacle i). The
      FIRST object of each pair is the arm-side object; its ``parentJoint`` is the Pinocchio
      joint of the body it is on (1 = the satellite base, >= 2 the arm joints), and its
      nearest point (``getNearestPoint1``) is a world point on that body.
    * :attr:`enlarged`: the enlarged :class:`~ovf_pin.obstacles.Box` obstacles, in obstacle
      order, for the blocking test of the segment P_ee -> P_T.
    """

    def __init__(self, robot: FreeFloatingRobot, obstacles: Sequence[Box], safe_zone: float = 0.0):
        self.robot = robot
        self.safe_zone = as_nonnegative(safe_zone, "safe zone", error=GeometryError)
        self.obstacles: tuple[Box, ...] = tuple(obstacles)
        for i, box in enumerate(self.obstacles):
            if not isinstance(box, Box):
                raise GeometryError(f"obstacle {i} is a {type(box).__name__}, not a Box")
            if box.dim != robot.dim:
                raise GeometryError(
                    f"obstacle {i} ({box.name!r}) is {box.dim}D but the robot moves in "
                    f"{robot.dim}D; use Box.{'planar' if robot.dim == 2 else 'spatial'}"
                )
        self.enlarged: tuple[Box, ...] = tuple(b.enlarged(self.safe_zone) for b in self.obstacles)
        self._build()

    def _build(self) -> None:
        robot = self.robot
        gmodel = pin.GeometryModel()
        n = robot.n_joints
        for k in range(n):
            end_local = robot._segment_end_local[k]
            shape = coal.Capsule(0.0, float(np.linalg.norm(end_local)))
            obj = pin.GeometryObject(
                f"link_{k}", robot.joint_id(k), _capsule_placement(end_local), shape
            )
            gmodel.addGeometryObject(obj)
        for i, box in enumerate(self.enlarged):
            if box.dim == 2:
                size = [box.size[0], box.size[1], PLANAR_DEPTH]
                rot = np.eye(3)
                rot[:2, :2] = box.rotation
                center = [box.center[0], box.center[1], 0.0]
            else:
                size, rot, center = box.size, box.rotation, box.center
            obj = pin.GeometryObject(
                f"obstacle_{i}", 0, pin.SE3(rot, np.asarray(center, float)), coal.Box(*size)
            )
            gmodel.addGeometryObject(obj)
        self._pairs = [[0] * len(self.enlarged) for _ in range(n)]
        for k in range(n):
            for i in range(len(self.enlarged)):
                self._pairs[k][i] = len(gmodel.collisionPairs)
                gmodel.addCollisionPair(pin.CollisionPair(k, n + i))
        self._gmodel = gmodel
        self._gdata = pin.GeometryData(gmodel)
        for req in self._gdata.distanceRequests:
            req.gjk_tolerance = 1e-9
            req.enable_signed_distance = True
        self._data = robot.model.createData()

    @property
    def geometry_model(self) -> pin.GeometryModel:
        """The Pinocchio geometry model: link capsules first, then enlarged obstacles."""
        return self._gmodel

    @property
    def obstacle_pairs(self) -> list[list[int]]:
        """Per obstacle, the collision-pair indices (arm object first) that involve it."""
        return [[row[i] for row in self._pairs] for i in range(self.n_obstacles)]

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles m."""
        return len(self.obstacles)

    # ------------------------------------------------------------------ arm queries
    def _compute(self, q: np.ndarray) -> None:
        pin.computeDistances(self.robot.model, self._data, self._gmodel, self._gdata, q)

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distances (n_links, m) [m] between each link segment and each obstacle."""
        q = self.robot.check_q(q)
        self._compute(q)
        results = self._gdata.distanceResults
        return np.array(
            [[results[p].min_distance for p in row] for row in self._pairs], dtype=float
        ).reshape(self.robot.n_joints, self.n_obstacles)

    def proximities(self, q: np.ndarray) -> list[Proximity]:
        """For each obstacle, the closest point on the arm P_r, on the obstacle P_D, and d.

        Args:
            q: Configuration (nq,).

        Returns:
            One :class:`Proximity` per obstacle, in obstacle order.
        """
        q = self.robot.check_q(q)
        return self._proximities(q)

    def _proximities(self, q: np.ndarray) -> list[Proximity]:
        """:meth:`proximities` without input checks, for planner inner loops."""
        self._compute(q)
        results = self._gdata.distanceResults
        pairs = self._pairs
        n_links, m = len(pairs), self.n_obstacles
        dim = self.robot.dim
        out = []
        for i in range(m):
            best = None
            best_d = np.inf
            for k in range(n_links):
                r = results[pairs[k][i]]
                if r.min_distance < best_d:
                    best_d = r.min_distance
                    best = (k, r)
            k, r = best
            p_arm = r.getNearestPoint1()
            p_obs = r.getNearestPoint2()
            where, p_seg = self._locate(k, p_arm[:dim])
            out.append(Proximity(i, float(best_d), p_seg, p_obs[:dim].copy(), where))
        return out

    def _locate(self, link: int, point: np.ndarray) -> tuple[LinkPoint, np.ndarray]:
        """Project a world point onto link ``link``'s segment: (LinkPoint, point on segment)."""
        oMi = self._data.oMi[self.robot.joint_id(link)]
        dim = self.robot.dim
        a = oMi.translation[:dim].tolist()
        b = oMi.act(self.robot._segment_end_local[link])[:dim].tolist()
        s, p_seg = project_to_segment(a, b, point.tolist())
        return LinkPoint(link, s), np.array(p_seg)

    def clearance_and_points(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest arm-obstacle distance [m] and the link end points (n+1, dim) at ``q``.

        One distance pass for motion certification (RRT): no input checks, ``q`` must be a
        valid (nq,) array. Points are the joints P_1..P_n and the end effector, world frame.
        """
        self._compute(q)
        results = self._gdata.distanceResults
        clearance = min((r.min_distance for r in results), default=float("inf"))
        return float(clearance), self.robot._points_from(self._data)

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether any link segment touches or penetrates any enlarged obstacle."""
        return bool(np.any(self.distances(q) <= 0.0))

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[int, int]]:
        """(link, obstacle) pairs that touch or penetrate, link and obstacle indices."""
        d = self.distances(q)
        return [(int(k), int(i)) for k, i in zip(*np.nonzero(d <= 0.0), strict=True)]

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
