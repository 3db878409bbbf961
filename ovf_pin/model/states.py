"""Value types of the model: a state (q, v), the total momentum, a point on a link."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ovf_pin._validation import as_vector
from ovf_pin.errors import ConfigurationError

__all__ = ["LinkPoint", "Momentum", "State"]


@dataclass(frozen=True)
class State:
    """A state of the satellite-manipulator system.

    Attributes:
        q: Configuration (nq,): base position, base orientation (cos/sin of the yaw for a
            planar base, quaternion x, y, z, w for a free flyer), then joint positions [rad]/[m].
        v: Velocity (nv,): base velocity in the base frame, then joint rates [rad/s]/[m/s].
    """

    q: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        q = as_vector(self.q, None, "state q")
        v = as_vector(self.v, None, "state v")
        q.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)


class Momentum(NamedTuple):
    """Total momentum of the system, world frame.

    Attributes:
        linear: Linear momentum (3,) [kg m/s].
        angular: Angular momentum about the world origin (3,) [kg m^2/s].
    """

    linear: np.ndarray
    angular: np.ndarray


@dataclass(frozen=True)
class LinkPoint:
    """A point on the segment that stands for a link.

    Attributes:
        link: Link index k in 0..n-1 (link k runs from joint k to joint k+1 or the end effector).
        s: Position along the segment in [0, 1] (0 at joint k, 1 at the far end).

    Raises:
        ConfigurationError: A link index that is not an integer, or s outside [0, 1] (it
            would extrapolate beyond the link).
    """

    link: int
    s: float

    def __post_init__(self) -> None:
        if isinstance(self.link, bool) or not isinstance(self.link, (int, np.integer)):
            raise ConfigurationError(f"LinkPoint link must be an integer index, got {self.link!r}")
        s = self.s
        if isinstance(s, bool):
            raise ConfigurationError(f"LinkPoint s must be a number in [0, 1], got {s!r}")
        if isinstance(s, (int, float, np.integer, np.floating)) and not 0.0 <= float(s) <= 1.0:
            raise ConfigurationError(
                f"LinkPoint s = {float(s):g} is outside [0, 1]: s = 0 is joint k, 1 the far end "
                "of the link (it would extrapolate beyond the link)"
            )
