"""Distances and collisions between the robot's geometry and box obstacles, on Coal.

What stands for the arm depends on ``robot.collision_mode``:

* ``SEGMENTS`` (the paper's, Rybus 2022, Section 3.1): each link is the line segment between
  consecutive joints, a zero-radius Coal capsule attached to its Pinocchio joint.
* ``CAPSULES``: the same segments swept by a sphere of radius ``robot.capsule_radius``.
* ``URDF``: the objects of ``robot.collision_model`` (the arm's URDF collision geometry):
  meshes are replaced by their convex hulls (Coal's qhull), which contain them, so a hull
  distance never exceeds the mesh distance (conservative) and GJK/EPA give true signed
  distances (penetration depths) at a fraction of the cost of a BVH traversal; primitives
  (boxes, cylinders, ...) are used as they are.

The obstacles, enlarged by the safe zone, are Coal boxes fixed in the world (a planar
rectangle becomes a prism of depth :data:`PLANAR_DEPTH` about the plane z = 0, so in-plane
distances are exact). When the robot was mounted on a :class:`~ovf_pin.mounting.Satellite`,
the satellite body (its box; planar: its rectangle) is checked against every arm body that is
neither fixed to it nor on the first moving joint; in ``URDF`` mode the geometry fixed to the
satellite and on the first moving joint is measured against it at rest: deeper than
:data:`MOUNT_TOLERANCE` inside is a buried mount (refused, naming the link and the mount
offset that clears it), touching within it is contact by design (not checked), and a first
moving link clear of it at rest is checked like the others. In ``URDF`` mode, non-adjacent links are
checked against each other (self-collision), minus the pairs the robot's SRDF disables. One
Pinocchio ``GeometryModel`` holds every pair and ``pin.computeDistances`` evaluates them all in
one call.

Motion certificate (RRT edges): :meth:`CollisionChecker.clearance_and_witness` returns, with
the clearance, a witness array per configuration (bounding-sphere centres and rotations of
the moving bodies, each body pair's distance, the link end points);
:meth:`CollisionChecker.motion_bound` bounds how much any pair's distance can change between
two witnesses and :meth:`CollisionChecker.certifies` applies that bound pair by pair. In
``SEGMENTS`` mode without a satellite both reduce exactly to the paper's bound on the link
end points.
"""

from __future__ import annotations

from ovf_pin.geometry.checker import CollisionChecker
from ovf_pin.geometry.mount import MOUNT_TOLERANCE as MOUNT_TOLERANCE
from ovf_pin.geometry.queries import Proximity, project_to_segment, reset_warm_start
from ovf_pin.geometry.shapes import PLANAR_DEPTH
from ovf_pin.geometry.shapes import SATELLITE_OBJECT as SATELLITE_OBJECT

__all__ = [
    "PLANAR_DEPTH",
    "CollisionChecker",
    "Proximity",
    "project_to_segment",
    "reset_warm_start",
]
