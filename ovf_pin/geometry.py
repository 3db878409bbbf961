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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_nonnegative, as_vector
from ovf_pin.errors import GeometryError, ModelError
from ovf_pin.meshes import check_hull_points
from ovf_pin.model import CollisionMode, FreeFloatingRobot, LinkPoint
from ovf_pin.obstacles import Box

__all__ = [
    "PLANAR_DEPTH",
    "CollisionChecker",
    "Proximity",
    "project_to_segment",
    "reset_warm_start",
]

#: Extent [m] along z of the prism that stands for a planar rectangle in Coal. Penetration
#: depths (negative signed distances) are exact in the plane while shallower than half of it.
PLANAR_DEPTH = 100.0

#: Name of the satellite body's geometry object (as mounting.py names it).
SATELLITE_OBJECT = "satellite_body"

#: Depth [m] to which collision geometry fixed to the satellite or on the first moving joint
#: may reach into the satellite body at rest: such a pair touches by design (a base plate
#: flush with the mount face; real meshes reach up to ~3 mm below their frame) and is not
#: checked. Deeper is a buried mount, refused at load. A robot's
#: ``description["mount_tolerance"]`` (``mount_arm(mount_tolerance=...)``) overrides it.
MOUNT_TOLERANCE = 0.005

_SQRT2 = math.sqrt(2.0)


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


def _capsule_placement(end_local: np.ndarray) -> pin.SE3:
    """Placement of a capsule (axis z, centred) that spans 0 -> ``end_local``."""
    length = float(np.linalg.norm(end_local))
    if length < 1e-12:
        return pin.SE3(np.eye(3), np.zeros(3))
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), end_local / length)
    return pin.SE3(rot.matrix(), 0.5 * end_local)


def _shape_points(shape: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """Points (k, 3) in the shape's frame and a swept radius r [m] that cover the shape.

    The shape lies within r of the points' convex hull, so bounding the points' motion and
    adding r bounds the motion of every point of the shape.
    """
    if isinstance(shape, coal.BVHModelBase):
        return np.array(shape.vertices(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(shape, coal.ConvexBase):
        return np.array(shape.points(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        return _corners(-h, h), 0.0
    if isinstance(shape, coal.Capsule):
        return np.array([[0.0, 0.0, -shape.halfLength], [0.0, 0.0, shape.halfLength]]), float(
            shape.radius
        )
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3)), float(shape.radius)
    shape.computeLocalAABB()  # anything else: the corners of its local bounding box
    box = shape.aabb_local
    return _corners(np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)), 0.0


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box lo..hi."""
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


@dataclass(frozen=True)
class _Sphere:
    """A bounding sphere of the geometry rigidly attached to one joint (motion certificate).

    Attributes:
        joint: Pinocchio joint index.
        center: Centre c (3,) [m] in the joint frame.
        radius: rho [m]: every point x of the geometry has |x - c| <= rho (planar: the
            in-plane part of R_0 (x - c), R_0 the joint's rotation at the neutral
            configuration, so that world rotations are Rz(phi) R_0).
        rot0_rows: The first ``dim`` rows of R_0 (dim, 3), used in the plane only.
    """

    joint: int
    center: np.ndarray
    radius: float
    rot0_rows: np.ndarray


#: From this many obstacles on, they go into the GeometryModel in one compiled step.
BULK_OBJECTS = 256


def _add_objects(gmodel: pin.GeometryModel, objects: list[pin.GeometryObject]) -> None:
    """Add geometry objects in order, as ``addGeometryObject`` on each would.

    Pinocchio's ``addGeometryObject`` copies the ngeoms x ngeoms pair map per object (cubic
    in the count: 3 000 obstacles took 20 s). From :data:`BULK_OBJECTS` objects on, the
    compiled batch (:mod:`ovf_pin._native`) appends them with one resize; without it (no
    compiler, ``OVF_PIN_NATIVE=0``) they are added one by one.
    """
    if len(objects) >= BULK_OBJECTS:
        from ovf_pin import _native

        native = _native.load()
        if native is not None:
            native.append_geometry_objects(gmodel, list(objects))
            return
    for obj in objects:
        gmodel.addGeometryObject(obj)


class CollisionChecker:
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

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        robot = self.robot
        n, m = robot.n_joints, len(self.enlarged)
        gmodel = pin.GeometryModel()
        if self.mode is CollisionMode.URDF:
            arm, fixed = self._urdf_objects()
            if not arm:
                raise GeometryError(
                    f"{robot.urdf_path}: collision = 'urdf' but no link after the satellite has "
                    "<collision> geometry; add it to the URDF or use collision = 'capsules' "
                    "(with capsule_radius) or 'segments'"
                )
        else:
            radius = self.robot.capsule_radius if self.mode is CollisionMode.CAPSULES else 0.0
            arm = []
            for k in range(n):
                end_local = robot._segment_end_local[k]
                shape = coal.Capsule(radius, float(np.linalg.norm(end_local)))
                arm.append(
                    pin.GeometryObject(
                        f"link_{k}", robot.joint_id(k), _capsule_placement(end_local), shape
                    )
                )
            fixed = []
        if robot.satellite is not None:
            fixed.insert(0, self._satellite_object())
        for obj in arm:
            gmodel.addGeometryObject(obj)
        first_obstacle = gmodel.ngeoms
        boxes = []
        for i, box in enumerate(self.enlarged):
            if i < self.n_world:
                obj = _box_object(f"obstacle_{i}", 0, box)
            else:  # on the satellite: placed in its frame, moved by its joint
                local = self.appendages_local[i - self.n_world].enlarged(self.safe_zone)
                obj = _box_object(f"obstacle_{i}", 1, local)
            boxes.append(obj)
        _add_objects(gmodel, boxes)
        first_fixed = gmodel.ngeoms
        for obj in fixed:
            gmodel.addGeometryObject(obj)
        # The appendages at their real size, against the world obstacles.
        attached_real = [
            _box_object(f"appendage_{k}", 1, box) for k, box in enumerate(self.appendages_local)
        ]
        for obj in attached_real:
            gmodel.addGeometryObject(obj)
        n_arm = len(arm)
        self._arm_joint = [int(obj.parentJoint) for obj in arm]
        # Obstacle pairs first, arm-object-major (segments: pair index k * m + i, as the
        # planar kernel's ``_pairs[k][i]`` expects).
        per_object = [[0] * m for _ in range(n_arm)]
        for a in range(n_arm):
            for i in range(m):
                per_object[a][i] = len(gmodel.collisionPairs)
                gmodel.addCollisionPair(pin.CollisionPair(a, first_obstacle + i))
        self.obstacle_pairs: list[list[int]] = [
            [per_object[a][i] for a in range(n_arm)] for i in range(m)
        ]
        self.base_pairs: list[int] = []
        for f in range(len(fixed) + len(attached_real)):
            for i in range(self.n_world):  # the appendages are fixed to the satellite too
                self.base_pairs.append(len(gmodel.collisionPairs))
                gmodel.addCollisionPair(pin.CollisionPair(first_fixed + f, first_obstacle + i))
        self.satellite_pairs: list[int] = []
        #: (object name, rest distance [m]) of the geometry that touches the satellite body
        #: by design (within the mount tolerance): not checked.
        self.mount_contacts: tuple[tuple[str, float], ...] = ()
        if robot.satellite is not None:
            clear_at_rest = self._check_mount(arm, fixed)
            for a in range(n_arm):
                # Beyond the first moving joint always; on it where clear of the body at rest.
                if self._arm_joint[a] >= 3 or a in clear_at_rest:
                    self.satellite_pairs.append(len(gmodel.collisionPairs))
                    gmodel.addCollisionPair(pin.CollisionPair(a, first_fixed))
        self.self_pairs: list[int] = []
        if self.mode is CollisionMode.URDF:
            links = [(a, obj) for a, obj in enumerate(arm)]
            links += [
                (first_fixed + f, obj)
                for f, obj in enumerate(fixed)
                if obj.name != SATELLITE_OBJECT
            ]
            for a, b in self._self_pair_candidates(links):
                self.self_pairs.append(len(gmodel.collisionPairs))
                gmodel.addCollisionPair(pin.CollisionPair(a, b))
        self._gmodel = gmodel
        self._gdata = self.geometry_data("all")
        self._results = list(self._gdata.distanceResults)  # live wrappers, fetched once
        # Proximities need the obstacle pairs only (several times cheaper on real arms: the
        # self and satellite pairs are close, hence slow); segments keep the shared data.
        if self.mode is CollisionMode.SEGMENTS:
            self._gdata_obs, self._results_obs = self._gdata, self._results
        else:
            self._gdata_obs = self.geometry_data("obstacles")
            self._results_obs = list(self._gdata_obs.distanceResults)
        self._data = robot.model.createData()
        # Per link and obstacle, the pairs of the objects on that link (distances()).
        self._link_pairs = [
            [
                [per_object[a][i] for a in range(n_arm) if self._arm_joint[a] == robot.joint_id(k)]
                for i in range(m)
            ]
            for k in range(n)
        ]
        # The planar kernel reads _pairs[k][i] (one object per link): segments and capsules.
        self._pairs = per_object if self.mode is not CollisionMode.URDF else None
        attached_enlarged = [
            gmodel.geometryObjects[first_obstacle + i] for i in range(self.n_world, m)
        ]
        self._build_certificate(
            arm,
            fixed + attached_real + attached_enlarged,
            first_fixed,
            range(first_obstacle + self.n_world, first_obstacle + m),
        )

    def _attached_world(self, attached: tuple[Box, ...]) -> tuple[Box, ...]:
        """The appendages (satellite frame) as world boxes at the rest configuration."""
        if not attached:
            return ()
        robot = self.robot
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, self._rest_configuration())
        frame = data.oMi[1]
        out = []
        for box in attached:
            if box.dim == 2:
                rot = frame.rotation[:2, :2]
                center = rot @ box.center + frame.translation[:2]
                angle = box.angle + math.atan2(rot[1, 0], rot[0, 0])
                out.append(Box.planar(center, box.size[0], box.size[1], angle, box.name))
            else:
                center = frame.rotation @ box.center + frame.translation
                out.append(Box.spatial(center, box.size, frame.rotation @ box.rotation, box.name))
        return tuple(out)

    def _rest_configuration(self) -> np.ndarray:
        """The configuration at which the mount is measured (see ``rest``)."""
        if self._rest is not None:
            return self._rest
        robot = self.robot
        joints = np.clip(np.zeros(robot.n_joints), robot.lower_limits, robot.upper_limits)
        base = [0.0, 0.0, 0.0] if robot.dim == 2 else [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        return robot.configuration(base, joints)

    def _check_mount(
        self, arm: list[pin.GeometryObject], fixed: list[pin.GeometryObject]
    ) -> set[int]:
        """Measure the mount (URDF mode); returns the first-link objects clear of the body.

        Raises:
            ModelError: Geometry deeper than the mount tolerance inside the satellite body.
        """
        if self.mode is not CollisionMode.URDF:
            return set()  # a segment or capsule of link 0 starts at the mount by construction
        robot = self.robot
        tol = float(robot.description.get("mount_tolerance", MOUNT_TOLERANCE))
        sat = self._satellite_object()
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, self._rest_configuration())
        frame = data.oMi[1]  # the satellite frame
        body = frame * sat.placement
        candidates = [(a, obj) for a, obj in enumerate(arm) if obj.parentJoint == 2]
        candidates += [(None, obj) for obj in fixed if obj.name != SATELLITE_OBJECT]
        clear, contacts, buried = set(), [], []
        for a, obj in candidates:
            place = data.oMi[obj.parentJoint] * obj.placement
            d = _signed_distance(obj.geometry, place, sat.geometry, body)
            if d < -tol:
                buried.append((d, obj, frame.inverse() * place))
            elif d <= 0.0:
                contacts.append((obj.name, d))
            elif a is not None:
                clear.add(a)
        self.mount_contacts = tuple(contacts)
        if buried:
            d, obj, place_sat = min(buried, key=lambda b: b[0])
            raise ModelError(
                f"the mount buries the arm in the satellite: {_link_of(robot, obj)} (collision "
                f"object {obj.name!r}) reaches {-d * 1e3:.1f} mm inside the satellite body at "
                f"rest, more than the mount tolerance of {tol * 1e3:.1f} mm. "
                + self._mount_advice(obj, place_sat, sat, tol),
                key="robot.mount_xyz",
            )
        return clear

    def _mount_advice(
        self, obj: pin.GeometryObject, place_sat: pin.SE3, sat: pin.GeometryObject, tol: float
    ) -> str:
        """A mount offset that clears ``obj`` (placed at ``place_sat`` in the satellite frame)."""
        mount = np.asarray(self.robot.description.get("mount_xyz", (0.0, 0.0, 0.0)), float)
        half = np.asarray(sat.geometry.halfSide, dtype=float)
        ratio = np.abs(mount) / half
        axis = int(np.argmax(ratio)) if np.any(ratio > 0.0) else 2
        normal = np.zeros(3)
        normal[axis] = 1.0 if mount[axis] >= 0.0 else -1.0
        shift = 0.0
        for _ in range(40):  # move out along the face normal until the object clears
            moved = pin.SE3(place_sat.rotation, place_sat.translation + shift * normal)
            d = _signed_distance(obj.geometry, moved, sat.geometry, sat.placement)
            if d >= -0.5 * tol:
                break
            shift += -d - 0.5 * tol + 1e-4
        suggested = mount + normal * math.ceil(shift * 1e4) / 1e4
        face = ("+" if normal[axis] > 0 else "-") + "xyz"[axis]
        return (
            f"Move the mount {shift * 1e3:.1f} mm out along the satellite's {face} face normal, "
            f"e.g. mount_xyz = {[round(float(x), 4) for x in suggested]} (satellite frame, [m]), "
            "or raise mount_tolerance if this contact is meant"
        )

    def _satellite_object(self) -> pin.GeometryObject:
        """The satellite box on joint 1 (planar: its rectangle as a deep prism)."""
        size = list(self.robot.satellite.size)
        if self.robot.dim == 2:
            size[2] = PLANAR_DEPTH
        return pin.GeometryObject(SATELLITE_OBJECT, 1, pin.SE3.Identity(), coal.Box(*size))

    def _urdf_objects(self) -> tuple[list[pin.GeometryObject], list[pin.GeometryObject]]:
        """Copies of the collision objects: (on moving joints, fixed to the satellite).

        The satellite box is left out (it is rebuilt from ``robot.satellite``); meshes become
        convex hulls when asked for. The robot's own geometry is not modified.
        """
        arm, fixed = [], []
        for obj in self.robot.collision_model.geometryObjects:
            if obj.name == SATELLITE_OBJECT and obj.parentJoint == 1:
                continue
            shape = obj.geometry
            if self.convex_hulls and isinstance(shape, coal.BVHModelBase):
                shape = _convex_hull(shape, self._mesh_name(obj))
            copy = pin.GeometryObject(
                obj.name, int(obj.parentJoint), int(obj.parentFrame), obj.placement, shape
            )
            (arm if obj.parentJoint >= 2 else fixed).append(copy)
        return arm, fixed

    def _mesh_name(self, obj: pin.GeometryObject) -> str:
        """``"URDF: collision mesh 'FILE' of link 'LINK'"``, for messages."""
        model = self.robot.model
        frame = int(obj.parentFrame)
        link = model.frames[frame].name if 0 < frame < model.nframes else obj.name
        mesh = obj.meshPath or obj.name
        return f"{self.robot.urdf_path}: collision mesh '{mesh}' of link '{link}'"

    def _self_pair_candidates(
        self, links: list[tuple[int, pin.GeometryObject]]
    ) -> list[tuple[int, int]]:
        """Object pairs on non-adjacent joints (not the same, not parent/child), minus SRDF."""
        parents = self.robot.model.parents
        allowed = self._srdf_allowed(links) if self.robot.srdf_path is not None else None
        out = []
        for x in range(len(links)):
            for y in range(x + 1, len(links)):
                (a, oa), (b, ob) = links[x], links[y]
                ja, jb = int(oa.parentJoint), int(ob.parentJoint)
                if ja == jb or parents[ja] == jb or parents[jb] == ja:
                    continue
                if allowed is not None and frozenset((oa.name, ob.name)) not in allowed:
                    continue
                out.append((a, b) if a < b else (b, a))
        return sorted(out)

    def _srdf_allowed(self, links: list[tuple[int, pin.GeometryObject]]) -> set[frozenset[str]]:
        """Name pairs left after ``pin.removeCollisionPairs`` with the robot's SRDF."""
        path = Path(self.robot.srdf_path)
        if not path.is_file():
            raise ModelError(f"SRDF not found: {path} (robot.srdf_path)")
        every = pin.GeometryModel()
        for _, obj in links:
            every.addGeometryObject(obj)
        every.addAllCollisionPairs()
        try:
            pin.removeCollisionPairs(self.robot.model, every, str(path))
        except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
            raise ModelError(f"{path}: cannot apply the SRDF's disabled pairs: {exc}") from None
        names = [o.name for o in every.geometryObjects]
        return {frozenset((names[p.first], names[p.second])) for p in every.collisionPairs}

    def _build_certificate(
        self,
        arm: list[pin.GeometryObject],
        fixed: list[pin.GeometryObject],
        first_fixed: int,
        attached: range = range(0),
    ) -> None:
        """Bodies, bounding spheres and body pairs for :meth:`motion_bound`.

        Body indices: links 0..n-1 (segments/capsules mode) or one sphere per joint carrying
        arm objects (URDF mode), then the sphere of the objects fixed to the satellite (joint
        1: ``fixed``, the appendages included), then the static world (bound 0).
        ``attached``: geometry indices in the obstacle range that are on the satellite.
        """
        robot = self.robot
        n = robot.n_joints
        segments_like = self.mode is not CollisionMode.URDF
        self._segments_like = segments_like
        self._link_radius = robot.capsule_radius if self.mode is CollisionMode.CAPSULES else 0.0
        spheres: list[_Sphere] = []
        joint_body: dict[int, int] = {}
        if not segments_like:
            by_joint: dict[int, list[pin.GeometryObject]] = {}
            for obj in arm:
                by_joint.setdefault(int(obj.parentJoint), []).append(obj)
            for j in sorted(by_joint):
                joint_body[j] = len(spheres)
                spheres.append(self._sphere(j, by_joint[j]))
        if fixed:
            joint_body[1] = len(spheres)
            spheres.append(self._sphere(1, fixed))
        n_links = n if segments_like else 0
        self._spheres = spheres
        # Blocks of the witness: one per sphere, plus one per link when capsules have a radius.
        self._link_blocks = segments_like and self._link_radius > 0.0
        self._block_joints = [s.joint for s in spheres]
        if self._link_blocks:
            self._block_joints += [robot.joint_id(k) for k in range(n)]
        self._n_blocks = len(self._block_joints)
        # Per block: the centre in the joint frame (links: the joint origin) and, in the plane,
        # R_0's first two rows so that R R_0^T restricted to the plane is the 2D rotation.
        centers = [s.center for s in spheres]
        rot0 = [s.rot0_rows for s in spheres]
        if self._link_blocks:
            link_rot0 = self._neutral_rotations([robot.joint_id(k) for k in range(n)])
            centers += [np.zeros(3)] * n
            rot0 += [r[: robot.dim] for r in link_rot0]
        self._block_centers = np.array(centers, dtype=float).reshape(-1, 3)
        self._block_rot0_t = np.array([r.T for r in rot0], dtype=float).reshape(
            -1, 3, robot.dim
        )  # (n_blocks, 3, dim)
        dim = robot.dim
        self._legacy_bound = segments_like and not self._link_blocks and not fixed
        self._n_bodies = n_links + len(spheres)
        world = self._n_bodies

        def body_of(index: int) -> int:
            if index >= first_fixed or index in attached:
                return n_links + joint_body[1]
            if index < len(arm):
                j = int(arm[index].parentJoint)
                return j - 2 if segments_like else n_links + joint_body[j]
            return world  # an obstacle

        def block_of(body: int) -> int | None:
            if body >= n_links:
                return body - n_links  # spheres are the first blocks
            return len(spheres) + body if self._link_blocks else None

        # Body pairs: (body, world) or (frame body with a block, other body). The relative
        # bound is |Δ(R_f^T (c_o - c_f))| + rho_o ||Δ(R_f^T R_o)||: the frame's radius does
        # not enter, so the larger body (the satellite) is the frame.
        keyed = []
        for p in self._gmodel.collisionPairs:
            x, y = body_of(p.first), body_of(p.second)
            if x == world or (y != world and y >= n_links > x):
                x, y = y, x  # the world second; a sphere (the satellite) frames a link
            elif y != world and x >= n_links and y >= n_links:
                if spheres[y - n_links].radius > spheres[x - n_links].radius:
                    x, y = y, x  # the bigger body frames the pair: its radius drops out
            keyed.append((x, y))
        body_pairs = sorted(set(keyed))
        index = {bp: i for i, bp in enumerate(body_pairs)}
        pair_bp = np.array([index[k] for k in keyed], dtype=np.int64)
        self._bp_order = np.argsort(pair_bp, kind="stable")
        self._bp_starts = np.searchsorted(pair_bp[self._bp_order], np.arange(len(body_pairs)))
        self.body_pairs: tuple[tuple[int, int], ...] = tuple(
            (x, -1 if y == world else y) for x, y in body_pairs
        )
        self._bp_a = np.array([x for x, _ in body_pairs], dtype=np.int64)
        self._bp_b = np.array([y for _, y in body_pairs], dtype=np.int64)
        rel = [i for i, (x, y) in enumerate(body_pairs) if y != world]
        self._rel_sphere = np.array([i for i in rel if body_pairs[i][1] >= n_links], np.int64)
        self._rel_link = np.array([i for i in rel if body_pairs[i][1] < n_links], np.int64)
        self._rs_frame = np.array([block_of(body_pairs[i][0]) for i in self._rel_sphere], np.int64)
        self._rs_block = np.array([block_of(body_pairs[i][1]) for i in self._rel_sphere], np.int64)
        self._rs_radius = np.array(
            [spheres[body_pairs[i][1] - n_links].radius for i in self._rel_sphere], dtype=float
        )
        self._rl_frame = np.array([block_of(body_pairs[i][0]) for i in self._rel_link], np.int64)
        self._rl_link = np.array([body_pairs[i][1] for i in self._rel_link], np.int64)
        n_bp = len(body_pairs)
        self._n_bp = n_bp
        self._n_pairs = len(keyed)
        # Witness rows: blocks, then the body-pair distances (dim per row), then the points.
        self._dist_row = self._n_blocks * (dim + 1)
        n_dist_rows = 0 if self._legacy_bound else -(-n_bp // dim)
        self._points_row = self._dist_row + n_dist_rows
        self.witness_shape: tuple[int, int] = (self._points_row + n + 1, dim)
        self.body_joints: tuple[int, ...] = tuple(
            [robot.joint_id(k) for k in range(n_links)] + [s.joint for s in spheres]
        )
        self._sphere_radii = np.array([s.radius for s in spheres], dtype=float)

    def _sphere(self, joint: int, objects: list[pin.GeometryObject]) -> _Sphere:
        """Bounding sphere of objects on one joint, in that joint's frame."""
        pts, swept = [], []
        for obj in objects:
            local, r = _shape_points(obj.geometry)
            place = obj.placement
            pts.append(local @ place.rotation.T + place.translation)
            swept.append(np.full(len(local), r))
        p = np.vstack(pts)
        r = np.concatenate(swept)
        center = 0.5 * (p.min(axis=0) + p.max(axis=0))
        (rot0,) = self._neutral_rotations([joint])
        dim = self.robot.dim
        offsets = (p - center) @ rot0.T  # R_0 (x - c), rows
        radius = float(np.max(np.linalg.norm(offsets[:, :dim], axis=1) + r))
        return _Sphere(joint, center, radius, rot0[:dim].copy())

    def geometry_data(self, pairs: str = "all") -> pin.GeometryData:
        """A new ``pin.GeometryData`` of :attr:`geometry_model` set up as the checker's own.

        Distance requests get ``gjk_tolerance = 1e-9`` and signed distances; only the chosen
        pairs stay active, so ``pin.computeDistances`` skips the others.

        Args:
            pairs: ``"all"`` (what :meth:`all_clearance` checks) or ``"obstacles"`` (the
                ``obstacle_pairs``, what the field needs at each step).

        Raises:
            GeometryError: Another value of ``pairs``.
        """
        if pairs not in ("all", "obstacles"):
            raise GeometryError(f"pairs must be 'all' or 'obstacles', got {pairs!r}")
        gdata = pin.GeometryData(self._gmodel)
        for req in gdata.distanceRequests:
            req.gjk_tolerance = 1e-9
            req.enable_signed_distance = True
        if pairs == "obstacles":
            keep = {p for row in self.obstacle_pairs for p in row}
            for p in range(len(self._gmodel.collisionPairs)):
                if p not in keep:
                    gdata.deactivateCollisionPair(p)
        return gdata

    @property
    def geometry_model(self) -> pin.GeometryModel:
        """The Pinocchio geometry model: arm objects, enlarged obstacles, satellite objects."""
        return self._gmodel

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles m."""
        return len(self.obstacles)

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

    def clearance_and_points(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest distance over every pair [m] and the link end points (n+1, dim) at ``q``.

        One distance pass for motion certification (RRT): no input checks, ``q`` must be a
        valid (nq,) array. Points are the joints P_1..P_n and the end effector, world frame.
        Only a valid certificate in ``SEGMENTS`` mode without a satellite; use
        :meth:`clearance_and_witness` with :meth:`motion_bound` in general.
        """
        self._compute(q)
        clearance = min((r.min_distance for r in self._results), default=float("inf"))
        return float(clearance), self.robot._points_from(self._data)

    def clearance_and_witness(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest distance over every pair [m] and the motion witness W at ``q``.

        W (``witness_shape``: (rows, dim)) holds, per body that needs it, its bounding-sphere
        centre (world) and its rotation (dim rows), then the link end points P_1..P_n, P_ee
        as its LAST n+1 rows (so ``W[-1]`` is P_ee). In ``SEGMENTS`` mode without a satellite
        W is exactly the end points of :meth:`clearance_and_points`. No input checks: ``q``
        must be a valid (nq,) array.
        """
        self._compute(q)
        points = self.robot._points_from(self._data)
        if self._legacy_bound:  # the paper's: clearance and link end points, as RRT had them
            clearance = min((r.min_distance for r in self._results), default=float("inf"))
            return float(clearance), points
        dim = self.robot.dim
        w = np.empty(self.witness_shape)
        oMi = self._data.oMi
        h = np.array([oMi[j].homogeneous for j in self._block_joints])  # (n_blocks, 4, 4)
        rot = h[:, :3, :3]
        blocks = w[: self._dist_row].reshape(self._n_blocks, dim + 1, dim)
        centers = h[:, :3, 3] + (rot @ self._block_centers[:, :, None])[:, :, 0]
        blocks[:, 0] = centers[:, :dim]
        blocks[:, 1:] = rot if dim == 3 else rot[:, :2] @ self._block_rot0_t
        flat = w[self._dist_row : self._points_row].reshape(-1)
        flat[self._n_bp :] = math.inf
        clearance = math.inf
        if self._n_bp:
            d = np.fromiter((r.min_distance for r in self._results), float, self._n_pairs)
            flat[: self._n_bp] = np.minimum.reduceat(d[self._bp_order], self._bp_starts)
            clearance = float(flat[: self._n_bp].min())
        w[self._points_row :] = points
        return float(clearance), w

    def _neutral_rotations(self, joints: list[int]) -> list[np.ndarray]:
        """World rotations (3, 3) of the given joints at the neutral configuration."""
        data = self.robot.model.createData()
        pin.forwardKinematics(self.robot.model, data, pin.neutral(self.robot.model))
        return [data.oMi[j].rotation.copy() for j in joints]

    def body_motion_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body, an upper bound [m] on the displacement of any of its points, a -> b.

        Bodies (``body_joints`` gives their Pinocchio joints): the links in ``SEGMENTS`` and
        ``CAPSULES`` modes, else one per joint with arm geometry; then the objects fixed to
        the satellite, if any. A point x = c + R u of a body with bounding sphere (c, rho)
        moves by |Δx| <= |Δc| + ||ΔR||_2 rho, and for a difference of two rotations
        ||ΔR||_2 = ||ΔR||_F / sqrt(2) exactly (R_a^T R_b - I has singular values
        2 sin(θ/2), 2 sin(θ/2), 0). A segment's points are convex combinations of its end
        points, so they move at most max(|ΔP_k|, |ΔP_k+1|); a capsule adds r ||ΔR||_2.

        Args:
            w_a: Witness at the first configuration (``witness_shape``).
            w_b: Witness at the second configuration.

        Returns:
            Bounds (n_bodies,) [m]. The displacement between the two configurations only:
            along a path between them, bound each sub-step (as RRT does with its arc margin).
        """
        dim = self.robot.dim
        row0 = self._points_row
        d = w_b[row0:] - w_a[row0:]
        dp = np.sqrt(np.einsum("ij,ij->i", d, d))
        out = np.empty(self._n_bodies)
        n_spheres = len(self._spheres)
        if self._n_blocks:
            blocks_a = w_a[: self._dist_row].reshape(self._n_blocks, dim + 1, dim)
            blocks_b = w_b[: self._dist_row].reshape(self._n_blocks, dim + 1, dim)
            dc = np.linalg.norm(blocks_b[:, 0] - blocks_a[:, 0], axis=1)
            rot = np.linalg.norm(blocks_b[:, 1:] - blocks_a[:, 1:], axis=(1, 2)) / _SQRT2
        if self._segments_like:
            n = self.robot.n_joints
            out[:n] = np.maximum(dp[:-1], dp[1:])
            if self._link_blocks:
                out[:n] += self._link_radius * rot[n_spheres:]
            first = n
        else:
            first = 0
        if n_spheres:
            out[first:] = dc[:n_spheres] + self._sphere_radii * rot[:n_spheres]
        return out

    def pair_motion_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body pair (``body_pairs``), a bound [m] on the change of its distance, a -> b.

        A body against the world (obstacles): the body's bound (:meth:`body_motion_bounds`).
        Two bodies: the smaller of the sum of both bounds and the motion of the second body
        seen from the first one's frame, |Δ(R_a^T (c_b - c_a))| + rho_b ||Δ(R_a^T R_b)||_2
        (link: its end points in that frame, plus r ||Δ(R_a^T R_b)||_2): their distance depends
        on their relative pose alone, so the reaction of the satellite, which turns both, does
        not count.

        Returns:
            Bounds (len(body_pairs),) [m].
        """
        bounds = np.append(self.body_motion_bounds(w_a, w_b), 0.0)  # last: the world
        out = bounds[self._bp_a] + bounds[self._bp_b]
        if len(self._rel_sphere) == 0 and len(self._rel_link) == 0:
            return out
        return np.minimum(out, self._relative_bounds(w_a, w_b))

    def _relative_bounds(self, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
        """Per body pair, the motion [m] of the second body's points in the first's frame.

        ``inf`` for pairs with the world. Unlike the distance bound, this also bounds the
        displacement of each point in that frame (what the tests sample).
        """
        out = np.full(self._n_bp, math.inf)
        dim = self.robot.dim
        nb = self._n_blocks
        blocks_a = w_a[: self._dist_row].reshape(nb, dim + 1, dim)
        blocks_b = w_b[: self._dist_row].reshape(nb, dim + 1, dim)
        if len(self._rel_sphere):
            f, g = self._rs_frame, self._rs_block
            turned = []
            for blocks in (blocks_a, blocks_b):
                c, rot = blocks[:, 0], blocks[:, 1:]
                rot_t = rot[f].transpose(0, 2, 1)
                c_rel = (rot_t @ (c[g] - c[f])[:, :, None])[:, :, 0]  # R_a^T (c_b - c_a)
                turned.append((c_rel, rot_t @ rot[g]))
            moved = np.linalg.norm(turned[1][0] - turned[0][0], axis=1)
            spin = np.linalg.norm(turned[1][1] - turned[0][1], axis=(1, 2)) / _SQRT2
            out[self._rel_sphere] = moved + self._rs_radius * spin
        if len(self._rel_link):
            f, k = self._rl_frame, self._rl_link
            ends = []
            for w, blocks in ((w_a, blocks_a), (w_b, blocks_b)):
                pts = w[self._points_row :]
                c, rot = blocks[:, 0], blocks[:, 1:]
                rot_t = rot[f].transpose(0, 2, 1)
                ends.append(
                    (
                        (rot_t @ (pts[k] - c[f])[:, :, None])[:, :, 0],
                        (rot_t @ (pts[k + 1] - c[f])[:, :, None])[:, :, 0],
                    )
                )
            rel = np.maximum(
                np.linalg.norm(ends[1][0] - ends[0][0], axis=1),
                np.linalg.norm(ends[1][1] - ends[0][1], axis=1),
            )
            if self._link_blocks:
                g = len(self._spheres) + k
                ra = blocks_a[f, 1:].transpose(0, 2, 1) @ blocks_a[g, 1:]
                rb = blocks_b[f, 1:].transpose(0, 2, 1) @ blocks_b[g, 1:]
                rel = rel + self._link_radius * np.linalg.norm(rb - ra, axis=(1, 2)) / _SQRT2
            out[self._rel_link] = rel
        return out

    def pair_distances(self, w: np.ndarray) -> np.ndarray:
        """Per body pair (``body_pairs``), its smallest signed distance [m] stored in ``w``."""
        if self._legacy_bound:
            raise GeometryError(
                "segments without a satellite keep the paper's witness (the link end points) "
                "without pair distances; use the clearance"
            )
        return w[self._dist_row : self._points_row].reshape(-1)[: self._n_bp]

    def motion_bound(self, w_a: np.ndarray, w_b: np.ndarray) -> float:
        """Upper bound [m] on the change of any checked pair's distance between two witnesses.

        The largest of :meth:`pair_motion_bounds` (obstacles do not move; a self or satellite
        pair counts the relative motion of its bodies). If ``motion_bound(w_a, w_b) < clear_a
        + clear_b`` (both from :meth:`clearance_and_witness`), no pair can reach contact on a
        motion from a to b along which every point moves by at most that bound (RRT adds an
        arc margin). :meth:`certifies` is the sharper per-pair form of that test. In
        ``SEGMENTS`` mode without a satellite it is the largest displacement of a link end
        point, the same float as RRT's point certificate.
        """
        if self._legacy_bound:
            d = w_b - w_a
            return float(math.sqrt(np.max(np.einsum("ij,ij->i", d, d))))
        if self._n_bp == 0:
            return 0.0
        return float(np.max(self.pair_motion_bounds(w_a, w_b)))

    def certifies(
        self,
        clear_a: float,
        w_a: np.ndarray,
        clear_b: float,
        w_b: np.ndarray,
        margin: float = 1.0,
    ) -> bool:
        """Whether the motion a -> b is certified collision-free, pair by pair.

        For every body pair p: ``margin * bound_p < d_p(a) + d_p(b)``, with bound_p from
        :meth:`pair_motion_bounds` and d_p the pair's distances stored in the witnesses. Along
        a motion on which every point travels at most ``margin`` times its chord bound, the
        distance of p at any instant is >= (d_p(a) + d_p(b) - margin bound_p) / 2 > 0. It
        certifies at least every motion that ``margin * motion_bound < clear_a + clear_b``
        does; in ``SEGMENTS`` mode without a satellite it is exactly that test (the paper's
        RRT, bitwise).

        Args:
            clear_a: Clearance [m] at a (from :meth:`clearance_and_witness`).
            w_a: Witness at a.
            clear_b: Clearance [m] at b.
            w_b: Witness at b.
            margin: Factor >= 1 on the chord bounds for the arc travelled (RRT: 1.05).
        """
        if self._legacy_bound:
            return margin * self.motion_bound(w_a, w_b) < clear_a + clear_b
        if self._n_bp == 0:
            return True
        need = margin * self.pair_motion_bounds(w_a, w_b)
        return bool(np.all(need < self.pair_distances(w_a) + self.pair_distances(w_b)))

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


def _link_of(robot: FreeFloatingRobot, obj: pin.GeometryObject) -> str:
    """'link NAME' of a collision object (the frame it hangs on), for messages."""
    frames = robot.model.frames
    if 0 <= obj.parentFrame < len(frames):
        return f"link {frames[obj.parentFrame].name!r}"
    return f"the body of joint {robot.model.names[obj.parentJoint]!r}"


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
