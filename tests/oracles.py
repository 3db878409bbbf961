"""Independent computations the tests compare the library against (no library shortcuts)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from ovf_pin import Box, FreeFloatingRobot


def momentum_independent(robot: FreeFloatingRobot, q: np.ndarray, v: np.ndarray):
    """Total momentum from each body's world velocity: Σ m v_c and Σ (I ω + c × m v_c).

    Returns:
        (linear (3,) [kg m/s], angular about the world origin (3,) [kg m^2/s]).
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    lin = np.zeros(3)
    ang = np.zeros(3)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        omi = data.oMi[j]
        c = omi.act(inertia.lever)
        vel = data.v[j]
        v_c = omi.rotation @ (vel.linear + np.cross(vel.angular, inertia.lever))
        w = omi.rotation @ vel.angular
        i_world = omi.rotation @ inertia.inertia @ omi.rotation.T
        lin += inertia.mass * v_c
        ang += i_world @ w + np.cross(c, inertia.mass * v_c)
    return lin, ang


def links_clear(robot: FreeFloatingRobot, boxes: Iterable[Box], q: np.ndarray) -> bool:
    """No link segment meets any of the boxes (exact slab test, independent of Coal)."""
    segs = robot.link_segments(q)
    return not any(box.intersects_segment(a, b) for box in boxes for a, b in segs)


def momentum_drift(robot: FreeFloatingRobot, traj) -> tuple[float, float]:
    """Largest |momentum component| along a trajectory and the largest link momentum.

    Returns:
        (drift [kg m/s or kg m^2/s] by :func:`momentum_independent`, scale [kg m/s] from
        ``robot.link_momentum_scale``).
    """
    drift = scale = 0.0
    for q, v in zip(traj.q, traj.v, strict=True):
        lin, ang = momentum_independent(robot, q, v)
        drift = max(drift, float(np.max(np.abs(lin))), float(np.max(np.abs(ang))))
        scale = max(scale, robot.link_momentum_scale(q, v))
    return drift, scale
