"""The satellite body an arm is mounted on: a rigid box with its mass, inertia and appendages."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin._validation import as_number
from ovf_pin.errors import ModelError
from ovf_pin.obstacles import Box

__all__ = ["Satellite"]


@dataclass(frozen=True)
class Satellite:
    """The satellite body: a rigid box centred on the satellite frame, which is its CoM.

    Attributes:
        mass: Mass [kg], appendages included.
        size: Side lengths (3,) [m] along the satellite frame's axes.
        inertia: Principal moments (ixx, iyy, izz) [kg m^2] about the CoM, or ``None`` for the
            uniform box of that mass and size (give them when the appendages matter).
        appendages: Boxes fixed to the satellite (solar arrays, antennas, a docking fixture),
            each a :class:`~ovf_pin.obstacles.Box` in the satellite frame (spatial for a
            free-flying base, planar for a planar one). They move with the satellite; the arm
            avoids them as it avoids the obstacles (safe zone included) and they are checked
            against the obstacles. Their mass is in ``mass`` and ``inertia``.
    """

    mass: float
    size: tuple[float, float, float]
    inertia: tuple[float, float, float] | None = None
    appendages: tuple[Box, ...] = ()

    def __post_init__(self) -> None:
        mass = as_number(self.mass, "satellite mass [kg]", error=ModelError)
        size = _positive_triple(self.size, "satellite size [m]")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "size", size)
        if self.inertia is not None:
            inertia = _positive_triple(self.inertia, "satellite inertia [kg m^2]")
            a, b, c = sorted(inertia)
            if c > a + b + 1e-12 * c:
                raise ModelError(
                    f"satellite inertia {list(inertia)} violates the triangle inequality "
                    "(no rigid body has it: each principal moment must be at most the sum of "
                    "the other two)"
                )
            object.__setattr__(self, "inertia", inertia)
        appendages = tuple(self.appendages)
        for i, box in enumerate(appendages):
            if not isinstance(box, Box):
                raise ModelError(
                    f"satellite appendage {i} is a {type(box).__name__}, not a Box (use "
                    "Box.spatial or Box.planar, in the satellite frame)"
                )
        object.__setattr__(self, "appendages", appendages)

    @property
    def principal_inertia(self) -> np.ndarray:
        """(ixx, iyy, izz) [kg m^2] about the CoM: the given ones or the uniform box's."""
        if self.inertia is not None:
            return np.array(self.inertia, dtype=float)
        a, b, c = self.size
        m = self.mass
        return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (``appendages`` only when there are some)."""
        out: dict[str, Any] = {
            "mass": self.mass,
            "size": list(self.size),
            "inertia": None if self.inertia is None else list(self.inertia),
        }
        if self.appendages:
            out["appendages"] = [
                {
                    "name": box.name,
                    "center": box.center.tolist(),
                    "size": box.size.tolist(),
                    "rotation": box.rotation.tolist(),
                }
                for box in self.appendages
            ]
        return out


def _positive_triple(value: Any, name: str) -> tuple[float, float, float]:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be 3 positive numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ModelError(f"{name} must be 3 positive numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))
