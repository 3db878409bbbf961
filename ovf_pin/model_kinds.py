"""The kinds of satellite-manipulator model: its floating base, and what stands for its links.

:class:`BaseType` is the floating joint of the satellite; :class:`CollisionMode` what the
distance queries use for the links. Both are re-exported by :mod:`ovf_pin.model`.
"""

from __future__ import annotations

from enum import Enum

from ovf_pin.errors import ModelError

__all__ = ["BaseType", "CollisionMode"]


class BaseType(str, Enum):
    """The floating joint that carries the satellite."""

    PLANAR = "planar"  #: x, y, yaw in the world XY plane (nq 4, nv 3)
    FREE_FLYER = "free_flyer"  #: full 3D pose (nq 7 with quaternion, nv 6)

    @classmethod
    def parse(cls, value: BaseType | str) -> BaseType:
        """Return the base type named by ``value`` ("planar" or "free_flyer")."""
        if isinstance(value, BaseType):
            return value
        try:
            return cls(str(value).lower().replace("-", "_"))
        except ValueError:
            names = ", ".join(repr(b.value) for b in cls)
            raise ModelError(f"unknown base type {value!r}; use one of {names}") from None


class CollisionMode(str, Enum):
    """What stands for the links in distance queries."""

    SEGMENTS = "segments"  #: zero-radius segments between joint origins (the paper's)
    CAPSULES = "capsules"  #: capsules of a given radius around those segments
    URDF = "urdf"  #: the URDF's collision geometry (meshes and primitives)

    @classmethod
    def parse(cls, value: CollisionMode | str) -> CollisionMode:
        """Return the mode named by ``value``."""
        if isinstance(value, CollisionMode):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = ", ".join(repr(b.value) for b in cls)
            raise ModelError(f"unknown collision mode {value!r}; use one of {names}") from None
