"""The satellite attitude modes of the field planners: reading the options, the compiled task.

A free-floating satellite turns whenever the arm moves: with zero momentum its angular
velocity is ω_b = J_b θ̇, J_b (a, n) the angular rows of the base columns of the generalised
Jacobian (a = 1 in the plane, 3 in space). The modes (option ``attitude``):

``"free"``
    The paper's law: the attitude is whatever the path makes it.
``"minimize"``
    The reaction null space: after the field law (and a pose target's orientation task) the
    joint rates get the correction δ = (J_b N)^# (ω_cmd - J_b θ̇_cmd) with N the null space
    of the end-effector task (position, and orientation for a pose target) and
    ω_cmd = gain e_b, e_b the rotation vector that turns the satellite back to its initial
    attitude. The end effector's motion is unchanged; the joints the task leaves free cancel
    the satellite's rotation. It needs spare joints: n > dim + a (position only) for a full
    correction; with fewer, the correction is the least-squares part the spare joints reach.
``"hold"``
    ``"minimize"``'s law, and a run whose satellite turns more than ``attitude_limit_deg``
    from its initial attitude stops with status ``attitude_limit``.
``"target"``
    The law turns the satellite toward ``final_attitude_rpy_deg`` instead, and success also
    needs the final attitude within ``attitude_tolerance_deg``. An arm without spare joints
    cannot steer its attitude along a field path: the ``shooting`` planner reaches a final
    attitude through the path dependence of the base rotation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from ovf_pin.errors import PlanningInputError
from ovf_pin.orientation import rotation_from_rpy
from ovf_pin.planners._kernel import capped_command, jd_at

__all__ = [
    "ATTITUDE_MODES",
    "FREE",
    "HOLD",
    "MINIMIZE",
    "TARGET",
    "add_attitude_task",
    "attitude_angles",
    "base_rotation_of",
    "final_attitude_rotation",
    "shaped_torque",
    "torque_shape",
]

#: The values of the option ``attitude``, in the order of their codes.
ATTITUDE_MODES = ("free", "minimize", "hold", "target")
FREE, MINIMIZE, HOLD, TARGET = range(4)


def mode_code(mode: str) -> int:
    """The compiled code of an ``attitude`` value (it is validated by the options)."""
    return ATTITUDE_MODES.index(mode)


def attitude_angles(value: float | Sequence[float] | None) -> tuple[float, ...] | None:
    """``final_attitude_rpy_deg`` as options hold it: a tuple (one number: a 1-tuple) or None.

    The count and the values are checked by :func:`final_attitude_rotation`, which knows the
    robot's dimension.
    """
    if value is None:
        return None
    return (value,) if isinstance(value, (int, float)) else tuple(value)


def final_attitude_rotation(angles_deg: Sequence[float] | None, dim: int) -> np.ndarray:
    """R_T (3, 3) of ``final_attitude_rpy_deg``: [yaw] in the plane, [roll, pitch, yaw] in 3D.

    Raises:
        PlanningInputError: Missing, the wrong number of angles, or one not finite.
    """
    want = 1 if dim == 2 else 3
    what = "[yaw] (one angle [deg])" if dim == 2 else "[roll, pitch, yaw] [deg]"
    if angles_deg is None:
        raise PlanningInputError(
            f"attitude = 'target' needs final_attitude_rpy_deg = {what}, the satellite's "
            "final attitude in the world frame"
        )
    try:
        values = [float(a) for a in angles_deg]
    except (TypeError, ValueError):
        raise PlanningInputError(
            f"option final_attitude_rpy_deg must be {what}, got {angles_deg!r}"
        ) from None
    if len(values) != want or not all(math.isfinite(a) for a in values):
        raise PlanningInputError(
            f"option final_attitude_rpy_deg must be {want} finite angle(s) {what} for this "
            f"{dim}D robot, got {values}"
        )
    rad = [math.radians(a) for a in values]
    return rotation_from_rpy((0.0, 0.0, rad[0]) if dim == 2 else rad)


@njit(cache=True)
def base_rotation_of(q: np.ndarray, nbq: int, out: np.ndarray) -> None:  # pragma: no cover
    """The satellite's rotation (3, 3), world from satellite frame, of a configuration q.

    Args:
        q: (nq,) configuration: planar base (x, y, cos ψ, sin ψ) when nbq is 4, else the
            free flyer's (x, y, z, qx, qy, qz, qw) (normalised here).
        nbq: The base's configuration size (4 or 7).
        out: (3, 3) written.
    """
    for a in range(3):
        for b in range(3):
            out[a, b] = 0.0
    if nbq == 4:
        c, s = q[2], q[3]
        r = math.sqrt(c * c + s * s)
        c, s = c / r, s / r
        out[0, 0], out[0, 1], out[1, 0], out[1, 1], out[2, 2] = c, -s, s, c, 1.0
        return
    x, y, z, w = q[3], q[4], q[5], q[6]
    r = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / r, y / r, z / r, w / r
    out[0, 0], out[0, 1] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w)
    out[0, 2], out[1, 0] = 2 * (x * z + y * w), 2 * (x * y + z * w)
    out[1, 1], out[1, 2] = 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    out[2, 0], out[2, 1] = 2 * (x * z - y * w), 2 * (y * z + x * w)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def add_attitude_task(
    jac: np.ndarray,
    ee: np.ndarray,
    ee_columns: int,
    posed: bool,
    first: bool,
    e_b: np.ndarray,
    gain: float,
    max_rate: float,
    damping: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Make the joint rates ``out`` (n,) turn the satellite at ω_cmd = gain e_b as well.

    T is the generalised Jacobian of the end-effector task (J_D at P_ee; with ``posed`` also
    the end-effector frame's angular rows), J_b the satellite's angular velocity per joint
    rate, ω_cmd = gain e_b with its norm capped at max_rate, (·)^# damped least squares
    (Gram matrix + damping I) and θ̇ the law's rates ``out``:

    * below the end-effector task (``first`` false; ``minimize``, ``target``): the reaction
      null space correction θ̇ += (J_b N)^# (ω_cmd - J_b θ̇), N = I - T^+ T. The end
      effector moves as the law says; spare joints turn the satellite.
    * above it (``first``; ``hold``): θ̇ <- J_b^+ ω_cmd + (T N_b)^# (T θ̇ - T J_b^+ ω_cmd)
      + N_2 θ̇, N_b = I - J_b^+ J_b the reaction null space and N_2 the null space of both
      tasks. The satellite turns as commanded; the end effector moves as the law says as far
      as the reaction null space allows, and the law's remaining freedom is kept.

    Args:
        jac: (2, r, n) Jacobian data of the slot (:func:`~ovf_pin.planners._kernel.jd_at`).
        ee: P_ee (dim,) [m], world frame.
        ee_columns: The joint columns that move the end effector.
        posed: Whether the end effector's orientation is part of the task (a pose target).
        first: Whether the attitude task ranks above the end-effector task.
        e_b: (3,) rotation vector [rad] that turns the satellite to its reference, world.
        gain: [1/s].
        max_rate: Cap on |ω_cmd| [rad/s].
        damping: Added to the diagonal of the damped Gram matrices [(rad/rad)^2, (m/rad)^2].
        out: (n,) θ̇_cmd [rad/s], updated.
    """
    dim = ee.shape[0]
    n = out.shape[0]
    a = 1 if dim == 2 else 3
    rows = dim + (a if posed else 0)
    task = np.zeros((rows, n))
    jp = np.zeros((dim, n))
    jd_at(jac, ee, ee_columns, jp)
    task[:dim] = jp
    jb = np.zeros((a, n))
    for i in range(a):
        row = 2 if dim == 2 else 3 + i
        for c in range(n):
            jb[i, c] = jac[1, row, c]
            if posed:
                task[dim + i, c] = jac[1, row, c] + (jac[0, row, c] if c < ee_columns else 0.0)
    w_cmd = capped_command(e_b, a, gain, max_rate)
    eye = np.eye(n)
    if not first:
        m = jb @ (eye - np.linalg.pinv(task) @ task)
        out += _damped(m, w_cmd - jb @ out, damping)
        return
    jb_pinv = np.linalg.pinv(jb)
    null_b = eye - jb_pinv @ jb
    rate_b = jb_pinv @ w_cmd
    m = task @ null_b
    rate_t = _damped(m, task @ out - task @ rate_b, damping)
    null_2 = null_b - np.linalg.pinv(m) @ m
    law = null_2 @ out
    for c in range(n):
        out[c] = rate_b[c] + rate_t[c] + law[c]


@njit(cache=True, inline="always")
def _damped(m: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:  # pragma: no cover
    """m^T (m m^T + damping I)^-1 b: the damped least-squares solution of m x = b."""
    gram = m @ m.T
    for i in range(gram.shape[0]):
        gram[i, i] += damping
    return m.T @ np.linalg.solve(gram, b)


@njit(cache=True)
def torque_shape(mass: np.ndarray, nb: int, lam_min: float, out: np.ndarray) -> None:
    # pragma: no cover - compiled
    """S = H* / λ_min(H*) (n, n): the attitude modes' torque shaping.

    H* = M_mm - M_mb M_bb^-1 M_bm is the joint inertia at zero momentum; with
    u = g_u S (θ̇_cmd - θ̇) the joint accelerations H*^-1 u = (g_u / λ_min) (θ̇_cmd - θ̇)
    point along the rate error (velocity-product terms aside), at the largest rate the
    paper's law u = g_u (θ̇_cmd - θ̇) reaches in any direction (the same stiffness ratio).

    Args:
        mass: (nv, nv) the joint-space inertia matrix M [kg, kg m, kg m^2].
        nb: Base velocity dimension.
        lam_min: λ_min(H*) [kg m^2].
        out: (n, n) written.
    """
    g = np.linalg.solve(np.ascontiguousarray(mass[:nb, :nb]), np.ascontiguousarray(mass[:nb, nb:]))
    h = mass[nb:, nb:] - np.ascontiguousarray(mass[nb:, :nb]) @ np.ascontiguousarray(g)
    n = out.shape[0]
    for a in range(n):
        for b in range(n):
            out[a, b] = 0.5 * (h[a, b] + h[b, a]) / lam_min


@njit(cache=True, inline="always")
def shaped_torque(
    shape: np.ndarray, g_u: float, rates: np.ndarray, v: np.ndarray, nb: int, tau: np.ndarray
) -> None:  # pragma: no cover - compiled
    """tau[nb:] = g_u S (θ̇_cmd - θ̇): rates (n,) θ̇_cmd, v (nv,) the velocity, S (n, n)."""
    n = rates.shape[0]
    for a in range(n):
        acc = 0.0
        for b in range(n):
            acc += shape[a, b] * (rates[b] - v[nb + b])
        tau[nb + a] = g_u * acc
