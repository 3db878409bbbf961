"""Mount any URDF arm on a satellite: the satellite-manipulator model of a real arm.

A :class:`Satellite` is a rigid box (mass, size, inertia about its centre of mass). The arm's
URDF is loaded with its collision and visual geometry, its branches off the chain to the end
effector are locked (``pinocchio.buildReducedModel``: their mass stays in the model), and it is
appended to a one-body satellite model at the mount frame (``pinocchio.appendModel``): the arm's
root links merge into the satellite body with their mass. The satellite frame is the frame of
the floating base joint; trajectories give its pose.

Robots shipped by the ``example-robot-data`` package are found by name (:data:`KNOWN_ARMS`);
its share folder is located through the installed distribution's files, never a fixed path.

This module is the public face of mounting: the satellite body is :mod:`ovf_pin.satellite`, the
known arms :mod:`ovf_pin.known_arms`, the model's assembly :mod:`ovf_pin.mounted_model`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pinocchio as pin

from ovf_pin.known_arms import KNOWN_ARMS, ArmSpec, example_robot_data_dir, find_arm
from ovf_pin.model import BaseType, CollisionMode, FreeFloatingRobot
from ovf_pin.mounted_model import MOUNT_FRAME, SATELLITE_FRAME, SATELLITE_JOINT
from ovf_pin.satellite import Satellite

__all__ = [
    "KNOWN_ARMS",
    "MOUNT_FRAME",
    "SATELLITE_FRAME",
    "SATELLITE_JOINT",
    "ArmSpec",
    "Satellite",
    "example_robot_data_dir",
    "find_arm",
    "mount_arm",
]


def mount_arm(
    arm: str | Path | pin.Model | tuple,
    satellite: Satellite,
    *,
    mount_xyz: Sequence[float] = (0.0, 0.0, 0.0),
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    base: BaseType | str = BaseType.FREE_FLYER,
    ee_frame: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    collision: CollisionMode | str = CollisionMode.URDF,
    capsule_radius: float = 0.0,
    srdf: str | Path | None = None,
    visual: bool = False,
    mount_tolerance: float | None = None,
) -> FreeFloatingRobot:
    """Mount an arm on a satellite and return the free-floating system.

    Args:
        arm: A URDF path, the name of a robot of :data:`KNOWN_ARMS`, a ``pinocchio.Model``
            (fixed-base arm), or a tuple (model, collision GeometryModel, visual GeometryModel).
        satellite: The satellite body.
        mount_xyz: Position (3,) [m] of the arm's root frame in the satellite frame.
        mount_rpy: Roll, pitch, yaw (3,) [rad] of the arm's root frame in the satellite frame.
        base: ``"free_flyer"`` or ``"planar"`` (then the arm must move in the XY plane).
        ee_frame: End-effector frame; default: the known arm's (required otherwise).
        locked_joints: Joint name -> value [rad] or [m] for joints held fixed (branches off the
            chain to ``ee_frame``, grippers); a known arm's defaults apply when omitted.
        package_dirs: Folders where ``package://`` meshes are found.
        collision: ``"urdf"`` (the arm's collision geometry), ``"capsules"`` or ``"segments"``.
        capsule_radius: Capsule radius [m] for ``collision="capsules"``.
        srdf: SRDF with disabled self-collision pairs; a known arm's by default.
        visual: Load the visual meshes now; otherwise ``robot.visual_model`` loads them when
            first asked for (the viewer), since DAE meshes take seconds.
        mount_tolerance: Depth [m] to which the arm's collision geometry fixed to the
            satellite or on its first joint may reach into the satellite body at rest
            (contact by design, not checked); deeper is refused as a buried mount when a
            scenario is built. Default :data:`~ovf_pin.geometry.MOUNT_TOLERANCE` (5 mm).

    Raises:
        ModelError: Unknown arm or frame, a branch left unlocked (the message gives the
            ``locked_joints`` line to add), a mimic joint left free, bad satellite data.
        MissingDependencyError: A known arm asked for without example-robot-data.
    """
    return FreeFloatingRobot.mounted(
        arm,
        satellite,
        mount_xyz=mount_xyz,
        mount_rpy=mount_rpy,
        base=base,
        ee_frame=ee_frame,
        locked_joints=locked_joints,
        package_dirs=package_dirs,
        collision=collision,
        capsule_radius=capsule_radius,
        srdf=srdf,
        visual=visual,
        mount_tolerance=mount_tolerance,
    )
