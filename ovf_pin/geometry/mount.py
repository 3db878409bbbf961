"""The mount check: arm geometry at the satellite at rest is buried, in contact or clear."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ovf_pin.errors import ModelError
from ovf_pin.geometry.shapes import SATELLITE_OBJECT, _signed_distance
from ovf_pin.model import CollisionMode, FreeFloatingRobot

__all__ = ["MOUNT_TOLERANCE"]

#: Depth [m] to which collision geometry fixed to the satellite or on the first moving joint
#: may reach into the satellite body at rest: such a pair touches by design (a base plate
#: flush with the mount face; real meshes reach up to ~3 mm below their frame) and is not
#: checked. Deeper is a buried mount, refused at load. A robot's
#: ``description["mount_tolerance"]`` (``mount_arm(mount_tolerance=...)``) overrides it.
MOUNT_TOLERANCE = 0.005


def _link_of(robot: FreeFloatingRobot, obj: pin.GeometryObject) -> str:
    """'link NAME' of a collision object (the frame it hangs on), for messages."""
    frames = robot.model.frames
    if 0 <= obj.parentFrame < len(frames):
        return f"link {frames[obj.parentFrame].name!r}"
    return f"the body of joint {robot.model.names[obj.parentJoint]!r}"


class _MountCheck:
    """Measures the mount of :class:`~ovf_pin.geometry.CollisionChecker` (URDF mode) at rest."""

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
