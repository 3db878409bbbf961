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
