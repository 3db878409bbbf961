"""Coal shapes of the collision scene: link capsules, boxes, convex hulls, signed distances."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ovf_pin.errors import ModelError
from ovf_pin.meshes import check_hull_points
from ovf_pin.obstacles import Box

__all__ = ["PLANAR_DEPTH", "SATELLITE_OBJECT"]

#: Extent [m] along z of the prism that stands for a planar rectangle in Coal. Penetration
#: depths (negative signed distances) are exact in the plane while shallower than half of it.
PLANAR_DEPTH = 100.0

#: Name of the satellite body's geometry object (as mounting.py names it).
SATELLITE_OBJECT = "satellite_body"


def _capsule_placement(end_local: np.ndarray) -> pin.SE3:
    """Placement of a capsule (axis z, centred) that spans 0 -> ``end_local``."""
    length = float(np.linalg.norm(end_local))
    if length < 1e-12:
        return pin.SE3(np.eye(3), np.zeros(3))
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), end_local / length)
    return pin.SE3(rot.matrix(), 0.5 * end_local)


def _box_object(name: str, joint: int, box: Box) -> pin.GeometryObject:
    """A Coal box of ``box`` on ``joint`` (0: the world; 1: the satellite, ``box`` in its frame).

    A planar rectangle becomes a prism of depth :data:`PLANAR_DEPTH` about the plane z = 0.
    """
    if box.dim == 2:
        size = [box.size[0], box.size[1], PLANAR_DEPTH]
        rot = np.eye(3)
        rot[:2, :2] = box.rotation
        center = [box.center[0], box.center[1], 0.0]
    else:
        size, rot, center = box.size, box.rotation, box.center
    return pin.GeometryObject(name, joint, pin.SE3(rot, np.asarray(center, float)), coal.Box(*size))


def _signed_distance(
    shape_a: coal.CollisionGeometry,
    place_a: pin.SE3,
    shape_b: coal.CollisionGeometry,
    place_b: pin.SE3,
) -> float:
    """Signed distance [m] between two placed Coal shapes (negative: penetration depth)."""
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-9
    res = coal.DistanceResult()
    tf_a = coal.Transform3s(place_a.rotation, place_a.translation)
    tf_b = coal.Transform3s(place_b.rotation, place_b.translation)
    return float(coal.distance(shape_a, tf_a, shape_b, tf_b, req, res))


def _convex_hull(mesh: coal.BVHModelBase, what: str) -> coal.ConvexBase:
    """The convex hull of a triangle mesh (on a clone: the robot's mesh is left as it is).

    Args:
        mesh: The collision mesh (Coal BVH), vertices in [m].
        what: The mesh and its link, for messages.

    Raises:
        ModelError: The mesh is flat, collinear, a point or not finite (qhull would crash the
            process on it), or qhull fails.
    """
    check_hull_points(np.array(mesh.vertices(), dtype=float), what)
    clone = mesh.clone()
    try:
        clone.buildConvexHull(False, "Qt")
    except Exception as exc:  # qhull's own errors, on what the check above lets through
        raise ModelError(
            f"{what} has no convex hull ({exc}); fix the mesh or pass convex_hulls=False"
        ) from None
    return clone.convex
