"""The collision checker: a robot's geometry against box obstacles, built, queried, certified."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ovf_pin._validation import as_nonnegative
from ovf_pin.errors import GeometryError
from ovf_pin.geometry.certificate import _MotionCertificate
from ovf_pin.geometry.mount import _MountCheck
from ovf_pin.geometry.queries import _DistanceQueries
from ovf_pin.geometry.scene import _Scene
from ovf_pin.model import CollisionMode, FreeFloatingRobot
from ovf_pin.obstacles import Box

__all__ = ["CollisionChecker"]


class CollisionChecker(_Scene, _MountCheck, _DistanceQueries, _MotionCertificate):
    """Geometric queries between a robot's geometry and a set of box obstacles.

    Contract for planners (kept stable; the field kernels rely on it):

    * ``geometry_model``: the ``pin.GeometryModel`` of every checked object and pair; evaluate
      it with ``pin.computeDistances(robot.model, data, geometry_model, gdata, q)`` on a
      ``gdata = checker.geometry_data("obstacles")`` (only the obstacle pairs active, several
      times cheaper on real arms) or ``checker.geometry_data("all")`` of your own.
    * ``obstacle_pairs``: ``list[list[int]]``; ``obstacle_pairs[i]`` holds the indices into
      ``geometry_model.collisionPairs`` of the pairs (arm-side object, enlarged obstacle i),
      the arm-side object FIRST (so ``getNearestPoint1`` is P_r and ``getNearestPoint2``
      P_D). The arm-side objects are those on the moving joints (Pinocchio joints >= 2); the
      object's ``parentJoint`` is the joint of the body it is on (use it for J_D at P_r).
    * ``enlarged``: the obstacles grown by the safe zone (tuple of :class:`Box`).
    * ``base_pairs``, ``satellite_pairs``, ``self_pairs``: the other pairs (objects fixed to
      the satellite vs obstacles; satellite body vs arm; link vs link). They count for
      :meth:`all_clearance` (stopping rules, RRT) but not for :meth:`proximities`.
    * Motion certificate: ``clear, w = clearance_and_witness(q)`` at both ends of a motion,
      then ``certifies(clear_a, w_a, clear_b, w_b, margin)`` (or the global form
      ``margin * motion_bound(w_a, w_b) < clear_a + clear_b``); ``w[-1]`` is P_ee and
      ``witness_shape`` the array shape, for preallocated storage.

    Args:
        robot: The robot whose geometry is checked (its ``collision_mode`` selects segments,
            capsules or the URDF geometry).
        obstacles: Real obstacles, planar (robot.dim == 2) or spatial (robot.dim == 3).
        safe_zone: z_Γ [m]; every query uses the obstacles enlarged by it (each side length
            + z_Γ), except where a method says otherwise. Satellite and self contacts use the
            real geometry.
        rest: The configuration (nq,) at which the mount is measured (the scenario's initial
            state); default: the satellite at the origin and every joint at 0 (clipped to
            its limits).
        convex_hulls: In ``URDF`` mode, replace meshes by their convex hulls (default; about
            300 times faster per separated pair, conservative, true penetration depths).
            ``False`` keeps the triangle meshes (Coal then gives no penetration depth).

    Raises:
        GeometryError: Obstacles of the wrong dimension, a negative safe zone, or ``URDF``
            mode without collision geometry on the arm.
        ModelError: An SRDF that cannot be read, a mesh without a convex hull, a mount that
            buries geometry in the satellite (key ``robot.mount_xyz``).
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        obstacles: Sequence[Box],
        safe_zone: float = 0.0,
        *,
        convex_hulls: bool = True,
        rest: np.ndarray | None = None,
    ):
        self.robot = robot
        self._rest = None if rest is None else robot.check_q(rest)
        self.safe_zone = as_nonnegative(safe_zone, "safe zone", error=GeometryError)
        world = tuple(obstacles)
        attached = tuple(robot.satellite.appendages) if robot.satellite is not None else ()
        for kind, boxes in (("obstacle", world), ("satellite appendage", attached)):
            for i, box in enumerate(boxes):
                if not isinstance(box, Box):
                    raise GeometryError(f"{kind} {i} is a {type(box).__name__}, not a Box")
                if box.dim != robot.dim:
                    raise GeometryError(
                        f"{kind} {i} ({box.name!r}) is {box.dim}D but the robot moves in "
                        f"{robot.dim}D; use Box.{'planar' if robot.dim == 2 else 'spatial'}"
                    )
        #: Number of world-fixed obstacles: ``obstacles[:n_world]``; the others are the
        #: satellite's appendages (they move with it).
        self.n_world = len(world)
        self.appendages_local: tuple[Box, ...] = attached
        #: World obstacles, then the appendages at the rest pose (``rest``) in the world frame.
        self.obstacles: tuple[Box, ...] = world + self._attached_world(attached)
        self.enlarged: tuple[Box, ...] = tuple(b.enlarged(self.safe_zone) for b in self.obstacles)
        self.mode: CollisionMode = robot.collision_mode
        self.convex_hulls = bool(convex_hulls)
        self._build()
