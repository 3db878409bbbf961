"""What a retiming returns: its status and :class:`RetimeResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from ovf_pin.retime.limits import JointLimits

if TYPE_CHECKING:
    from ovf_pin.retime.time_law import TimeLaw
    from ovf_pin.trajectory import Trajectory

__all__ = ["RetimeResult", "RetimeStatus"]


class RetimeStatus(str, Enum):
    """How a retiming ended."""

    OK = "ok"  #: rest to rest within the limits
    TF_TOO_SHORT = "tf_too_short"  #: the requested t_f is shorter than the time-optimal law
    LIMITS_INFEASIBLE = "limits_infeasible"  #: TOPP-RA found no law within the limits
    NO_LIMITS = "no_limits"  #: nothing bounds the speed: no time-optimal law exists; give t_f

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class RetimeResult:
    """What :func:`retime` returns.

    Attributes:
        status: :attr:`RetimeStatus.OK` or the named failure.
        mode: ``"time_optimal"`` or ``"t_f"``.
        path_kind: ``"hermite"`` or ``"polyline"``.
        trajectory: The rest-to-rest trajectory (base re-propagated), or ``None`` on failure.
        duration_s: Its time of motion [s] (NaN on failure).
        optimal_duration_s: Time of the time-optimal law [s] (NaN if there is none).
        limits: The limits used (``inf``: unlimited).
        peak_rate: max |θ̇| per joint (n,) [rad/s] over the grid points and interval midpoints.
        peak_torque: max |τ| per joint (n,) [N m], reduced dynamics, same points (both
            one-sided values at each grid point).
        torques: τ (N, n) [N m] at the output samples (the interval that starts there).
        accelerations: θ̈ (N, n) [rad/s^2] at the output samples, same convention.
        stops: Number of rest-to-rest pieces; the arm stops between them (corners of a
            polyline, near-stops of a Hermite path).
        message: A human-readable reason.
        law: The time law (for tracking), or ``None``.
    """

    status: RetimeStatus
    mode: str
    path_kind: str
    trajectory: Trajectory | None
    duration_s: float
    optimal_duration_s: float
    limits: JointLimits
    peak_rate: np.ndarray
    peak_torque: np.ndarray
    torques: np.ndarray
    accelerations: np.ndarray
    stops: int
    message: str = ""
    law: TimeLaw | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """Whether the retiming succeeded."""
        return self.status is RetimeStatus.OK

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: duration, per-joint peaks against limits, status."""

        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        joints = []
        for k, name in enumerate(self.limits.joint_names):
            vl, el = self.limits.velocity[k], self.limits.effort[k]
            joints.append(
                {
                    "joint": name,
                    "peak_rate_rad_s": num(self.peak_rate[k]),
                    "velocity_limit_rad_s": num(vl),
                    "peak_torque_nm": num(self.peak_torque[k]),
                    "effort_limit_nm": num(el),
                    "rate_fraction": num(self.peak_rate[k] / vl),
                    "torque_fraction": num(self.peak_torque[k] / el),
                }
            )
        traj = self.trajectory
        return {
            "status": self.status.value,
            "mode": self.mode,
            "path": self.path_kind,
            "duration_s": num(self.duration_s),
            "optimal_duration_s": num(self.optimal_duration_s),
            "rest_to_rest": bool(
                traj is not None
                and np.all(traj.joint_rates[0] == 0.0)
                and np.all(traj.joint_rates[-1] == 0.0)
            ),
            "stops": self.stops,
            "samples": 0 if traj is None else len(traj),
            "unlimited": self.limits.unlimited(),
            "joints": joints,
            "message": self.message,
        }


def _failure(
    status: RetimeStatus, mode: str, kind: str, limits: JointLimits, message: str, t_opt: float
) -> RetimeResult:
    n = len(limits.joint_names)
    nan = np.full(n, np.nan)
    return RetimeResult(
        status, mode, kind, None, math.nan, t_opt, limits, nan, nan, np.empty((0, n)),
        np.empty((0, n)), 0, message,
    )  # fmt: skip
