"""The collision scene: one Pinocchio geometry model of arm, obstacles, satellite, pairs."""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ovf_pin.errors import GeometryError, ModelError
from ovf_pin.geometry.shapes import (
    PLANAR_DEPTH,
    SATELLITE_OBJECT,
    _box_object,
    _capsule_placement,
    _convex_hull,
)
from ovf_pin.model import CollisionMode
from ovf_pin.obstacles import Box

__all__ = ["BULK_OBJECTS"]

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


class _Scene:
    """Builds the geometry model of :class:`~ovf_pin.geometry.CollisionChecker` and its pairs."""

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
