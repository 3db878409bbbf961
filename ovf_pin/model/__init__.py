"""The free-floating satellite-manipulator model on Pinocchio.

A :class:`FreeFloatingRobot` is built from any URDF whose root link is the satellite body and
whose joints form a serial chain of 1-DoF joints (revolute or prismatic). The satellite gets a
floating base: planar (``pinocchio.JointModelPlanar``, motion in the world XY plane) or spatial
(``pinocchio.JointModelFreeFlyer``). Gravity is zero (free fall, Rybus 2022, eq. 18).

Conventions:
    * ``q`` (nq,) and ``v`` (nv,) are Pinocchio's configuration and velocity. The base velocity
      inside ``v`` is expressed in the *base (satellite) frame*, as Pinocchio does. Use
      :meth:`FreeFloatingRobot.base_velocity_world` and :meth:`FreeFloatingRobot.velocity` to
      work with world-frame base velocities.
    * Positions are world-frame vectors with ``robot.dim`` components: 2 for a planar base
      (x, y), 3 for a spatial one. Units are SI: [m], [rad], [kg], [s].
    * Links are numbered 0..n-1 in code; link k is the segment from joint k to joint k+1 (the
      last one ends at the end-effector frame). The paper numbers them 1..n.
    * Configuration arithmetic goes through ``pin.integrate`` / ``pin.difference``, never ``+``
      on raw ``q`` (it holds cos/sin or a quaternion).
"""

from __future__ import annotations

# The private helpers (``as`` re-exports) are imported from here by other modules.
from ovf_pin.model._numeric import _ARG1 as _ARG1
from ovf_pin.model._numeric import _solve as _solve
from ovf_pin.model._numeric import _vec as _vec
from ovf_pin.model.kinematics import Kinematics
from ovf_pin.model.robot import FreeFloatingRobot
from ovf_pin.model.robot import load_urdf_models as load_urdf_models
from ovf_pin.model.states import LinkPoint, Momentum, State
from ovf_pin.model_kinds import BaseType, CollisionMode

__all__ = [
    "BaseType",
    "CollisionMode",
    "FreeFloatingRobot",
    "Kinematics",
    "LinkPoint",
    "Momentum",
    "State",
]
