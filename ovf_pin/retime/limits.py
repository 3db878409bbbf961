"""What bounds a retiming: the joint velocity and effort limits, and the retiming options."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ovf_pin.errors import TrajectoryError

if TYPE_CHECKING:
    from ovf_pin.model import FreeFloatingRobot

__all__ = ["JointLimits", "RetimeOptions"]


@dataclass(frozen=True)
class JointLimits:
    """Joint velocity and effort limits; ``inf`` where a joint is unlimited.

    Attributes:
        velocity: |θ̇| bounds (n,) [rad/s] (m/s for a prismatic joint).
        effort: |τ| bounds (n,) [N m] (N for a prismatic joint).
        joint_names: Names of the n joints.
    """

    velocity: np.ndarray
    effort: np.ndarray
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("velocity", "effort"):
            x = np.array(getattr(self, name), dtype=float).reshape(-1)
            if x.shape != (n,):
                raise TrajectoryError(f"{name} limits have shape {x.shape}; need ({n},)")
            x = np.where(np.isfinite(x) & (x > 0.0), x, np.inf)  # zero/missing: unlimited
            x.setflags(write=False)
            object.__setattr__(self, name, x)

    @classmethod
    def from_robot(cls, robot: FreeFloatingRobot) -> JointLimits:
        """The URDF's limits: ``model.velocityLimit`` and ``model.effortLimit`` of the joints."""
        nb = robot.nb
        return cls(
            robot.model.velocityLimit[nb:].copy(),
            robot.model.effortLimit[nb:].copy(),
            robot.joint_names,
        )

    def unlimited(self) -> dict[str, list[str]]:
        """Names of the joints without a velocity or an effort limit."""
        names = self.joint_names
        return {
            "velocity": [names[k] for k in np.flatnonzero(~np.isfinite(self.velocity))],
            "effort": [names[k] for k in np.flatnonzero(~np.isfinite(self.effort))],
        }

    @property
    def any_finite(self) -> bool:
        """Whether at least one limit bounds the motion."""
        return bool(np.isfinite(self.velocity).any() or np.isfinite(self.effort).any())


@dataclass(frozen=True)
class RetimeOptions:
    """Options of :func:`retime`.

    Attributes:
        margin: Fraction of every limit kept in reserve for what happens between grid points
            (TOPP-RA enforces the limits at its grid points only).
        subdivisions: Grid points per planned step of a Hermite path (1: the planned states).
        stall_fraction: A planned state whose |θ̇| is at most this fraction of the largest
            one is a stop of the Hermite path (the motion comes to rest there): near-stops
            make the path parameter's speed span many decades, which TOPP-RA cannot solve.
        refinements: How often intervals whose midpoint exceeds a limit are halved.
        max_grid_step: Largest joint-space length of a grid interval on a polyline [rad].
        min_segment_points: Fewest grid intervals per rest-to-rest piece.
        max_substep: Largest joint-space length of one RKMK4 sub-step of the base
            re-propagation [rad].
        corner_tolerance: Consecutive polyline segments whose directions differ by less than
            this angle [rad] are merged (no stop between them).
    """

    margin: float = 0.02
    subdivisions: int = 1
    stall_fraction: float = 1e-3
    refinements: int = 16
    max_grid_step: float = 0.01
    min_segment_points: int = 20
    max_substep: float = 0.01
    corner_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        if not 0.0 <= self.margin < 1.0:
            raise TrajectoryError(f"retime margin must be in [0, 1), got {self.margin}")
        if self.subdivisions < 1 or self.min_segment_points < 1:
            raise TrajectoryError("retime subdivisions and min_segment_points must be >= 1")
        if not (self.max_grid_step > 0.0 and self.max_substep > 0.0):
            raise TrajectoryError("retime max_grid_step and max_substep must be positive [rad]")
