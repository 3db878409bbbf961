"""The target grid Π_T of an effectiveness map: a regular grid of positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovf_pin.errors import OvfPinError

__all__ = ["TargetGrid"]


@dataclass(frozen=True)
class TargetGrid:
    """A regular grid of target positions Π_T (Section 4.4).

    Attributes:
        lower: Lower corner (dim,) [m], world frame.
        upper: Upper corner (dim,) [m].
        shape: Points per axis (dim,), x first.
    """

    lower: np.ndarray
    upper: np.ndarray
    shape: tuple[int, ...]

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=float)
        hi = np.array(self.upper, dtype=float)
        shape = tuple(int(s) for s in self.shape)
        if lo.shape != hi.shape or lo.ndim != 1 or len(shape) != lo.shape[0]:
            raise OvfPinError("grid lower, upper and shape must have the same length")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise OvfPinError("grid bounds must be finite")
        if np.any(hi <= lo):
            raise OvfPinError(f"grid upper bounds {hi.tolist()} must exceed lower {lo.tolist()}")
        if any(s < 1 for s in shape):
            raise OvfPinError(f"grid needs at least one point per axis, got {shape}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "shape", shape)

    @property
    def dim(self) -> int:
        """Number of axes (2 or 3)."""
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of targets |Π_T|."""
        return int(np.prod(self.shape))

    def axes(self) -> list[np.ndarray]:
        """Coordinates along each axis [m]; a single point sits at the lower bound."""
        return [
            np.linspace(lo, hi, n) if n > 1 else np.array([lo])
            for lo, hi, n in zip(self.lower, self.upper, self.shape, strict=True)
        ]

    def points(self) -> np.ndarray:
        """All targets (size, dim) [m], x varying fastest."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([m.ravel(order="F") for m in mesh], axis=1)

    def with_shape(self, n: int) -> TargetGrid:
        """The same area sampled with n points per axis."""
        return TargetGrid(self.lower, self.upper, (int(n),) * self.dim)
