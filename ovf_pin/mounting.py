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

from pathlib import Path
from typing import Any

import pinocchio as pin

from ovf_pin.known_arms import KNOWN_ARMS, ArmSpec, example_robot_data_dir, find_arm
from ovf_pin.model import FreeFloatingRobot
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
    arm: str | Path | pin.Model | tuple, satellite: Satellite, **options: Any
) -> FreeFloatingRobot:
    """Mount an arm on a satellite and return the free-floating system.

    Args:
        arm: A URDF path, the name of a robot of :data:`KNOWN_ARMS`, a ``pinocchio.Model``
            (fixed-base arm), or a tuple (model, collision GeometryModel, visual GeometryModel).
        satellite: The satellite body.
        **options: Keyword options, with the signature and defaults of
            :func:`~ovf_pin.mounted_model.build_mounted_model`:

            - ``mount_xyz``: position (3,) [m] of the arm's root frame in the satellite frame
              (default the origin);
            - ``mount_rpy``: roll, pitch, yaw (3,) [rad] of the arm's root frame in the
              satellite frame (default zero);
            - ``base``: ``"free_flyer"`` (the default) or ``"planar"`` (then the arm must move
              in the XY plane);
            - ``ee_frame``: end-effector frame; default: the known arm's (required otherwise);
            - ``locked_joints``: joint name -> value [rad] or [m] for joints held fixed
              (branches off the chain to ``ee_frame``, grippers); a known arm's defaults apply
              when omitted;
            - ``package_dirs``: folders where ``package://`` meshes are found;
            - ``collision``: ``"urdf"`` (the arm's collision geometry, the default),
              ``"capsules"`` or ``"segments"``;
            - ``capsule_radius``: capsule radius [m] for ``collision="capsules"`` (default 0);
            - ``srdf``: SRDF with disabled self-collision pairs; a known arm's by default;
            - ``visual``: load the visual meshes now (default False); otherwise
              ``robot.visual_model`` loads them when first asked for (the viewer), since DAE
              meshes take seconds;
            - ``mount_tolerance``: depth [m] to which the arm's collision geometry fixed to the
              satellite or on its first joint may reach into the satellite body at rest
              (contact by design, not checked); deeper is refused as a buried mount when a
              scenario is built. Default :data:`~ovf_pin.geometry.MOUNT_TOLERANCE` (5 mm).

    Raises:
        ModelError: Unknown arm or frame, a branch left unlocked (the message gives the
            ``locked_joints`` line to add), a mimic joint left free, bad satellite data.
        MissingDependencyError: A known arm asked for without example-robot-data.
    """
    return FreeFloatingRobot.mounted(arm, satellite, **options)
