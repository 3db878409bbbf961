"""End-effector orientation targets: rotations from user input and the orientation error.

A pose target is a position P_T and an orientation R_T (3, 3) of the end-effector frame in
the world frame. Users give R_T as roll-pitch-yaw angles (``rpy``: R = R_z(y) R_y(p) R_x(r),
the URDF convention) or a quaternion [x, y, z, w]; in the plane as one angle about z.

The orientation error of R_ee against R_T is the rotation vector e_R = θ u of
R_T R_ee^T (world frame): turning the end effector by θ about u (world axes) aligns it with
the target. Its norm θ in [0, π] is the error angle that success tests compare with the
orientation tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from ovf_pin.errors import PlanningInputError

__all__ = ["orientation_error", "rotation_from_quaternion", "rotation_from_rpy", "target_rotation"]


def rotation_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """R = R_z(y) R_y(p) R_x(r) (3, 3) of roll, pitch, yaw [rad] (the URDF convention)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotation_from_quaternion(quat: Sequence[float]) -> np.ndarray:
    """R (3, 3) of a quaternion [x, y, z, w] (normalised here; it must not be zero)."""
    x, y, z, w = (float(a) for a in quat)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not norm > 1e-12 or not math.isfinite(norm):
        raise PlanningInputError(f"quaternion {list(quat)} has no direction (norm {norm:g})")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def target_rotation(orientation: Sequence[float], dim: int) -> np.ndarray:
    """R_T (3, 3) of a planner's ``target_orientation``: [angle] in the plane, [r, p, y] in 3D.

    Raises:
        PlanningInputError: The wrong number of angles for the robot, or one not finite.
    """
    values = [float(a) for a in orientation]
    want = 1 if dim == 2 else 3
    if len(values) != want:
        what = "one angle about z [rad]" if dim == 2 else "roll, pitch, yaw [rad]"
        raise PlanningInputError(
            f"option target_orientation must be {what} for this {dim}D robot, got {values}"
        )
    if not all(math.isfinite(a) for a in values):
        raise PlanningInputError(f"option target_orientation must be finite, got {values}")
    return rotation_from_rpy((0.0, 0.0, values[0]) if dim == 2 else values)


@njit(cache=True)
def orientation_error(r_ee: np.ndarray, r_target: np.ndarray, out: np.ndarray) -> float:
    """e_R (3,) = θ u of R_T R_ee^T into ``out`` (world frame); returns θ [rad] in [0, π].

    Args:
        r_ee: R_ee (3, 3), the end-effector frame in the world.
        r_target: R_T (3, 3).
        out: (3,) written.
    """  # pragma: no cover - compiled
    e = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += r_target[a, c] * r_ee[b, c]
            e[a, b] = acc
    cos_t = 0.5 * (e[0, 0] + e[1, 1] + e[2, 2] - 1.0)
    wx, wy, wz = e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]
    sin_t = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    theta = math.atan2(sin_t, cos_t)  # accurate at 0 and π, where acos is not
    if theta < 1e-6:  # θ u ≈ vee(E - E^T) / 2
        out[0], out[1], out[2] = 0.5 * wx, 0.5 * wy, 0.5 * wz
    elif theta < math.pi - 1e-6:
        k = theta / (2.0 * sin_t)
        out[0], out[1], out[2] = k * wx, k * wy, k * wz
    else:  # θ ≈ π: the axis from the symmetric part, its sign from the skew part
        ux = math.sqrt(max(0.0, 0.5 * (e[0, 0] + 1.0)))
        uy = math.sqrt(max(0.0, 0.5 * (e[1, 1] + 1.0)))
        uz = math.sqrt(max(0.0, 0.5 * (e[2, 2] + 1.0)))
        if ux >= uy and ux >= uz:
            uy = math.copysign(uy, e[0, 1] + e[1, 0])
            uz = math.copysign(uz, e[0, 2] + e[2, 0])
        elif uy >= uz:
            ux = math.copysign(ux, e[0, 1] + e[1, 0])
            uz = math.copysign(uz, e[1, 2] + e[2, 1])
        else:
            ux = math.copysign(ux, e[0, 2] + e[2, 0])
            uy = math.copysign(uy, e[1, 2] + e[2, 1])
        out[0], out[1], out[2] = theta * ux, theta * uy, theta * uz
    return theta
