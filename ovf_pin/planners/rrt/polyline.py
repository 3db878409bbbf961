"""A joint-space polyline as a trajectory at 1 rad/s, the base at zero momentum."""

from __future__ import annotations

from typing import Any

import numpy as np

from ovf_pin.trajectory import Trajectory

__all__ = ["polyline_trajectory"]


def polyline_trajectory(robot: Any, qs: np.ndarray) -> Trajectory:
    """Vertices ``qs`` (N, nq) as a trajectory at 1 rad/s along the joint polyline.

    Times are the joint-space arc length [rad] / (1 rad/s); each state carries the constant
    rates of its outgoing edge (zero at the end) and the zero-momentum base velocity.
    Repeated vertices are dropped.
    """
    th = qs[:, robot.nbq :]
    steps = np.linalg.norm(np.diff(th, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-12])
    qs, th = qs[keep], th[keep]
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(th, axis=0), axis=1))])
    rates = np.zeros_like(th)
    if len(qs) > 1:
        rates[:-1] = np.diff(th, axis=0) / np.diff(t)[:, None]
    vs = np.zeros((len(qs), robot.nv))
    ees = np.empty((len(qs), robot.dim))
    for k, q in enumerate(qs):
        kin = robot.kinematics(q)
        vs[k, robot.nb :] = rates[k]
        vs[k, : robot.nb] = kin.reaction @ rates[k]
        ees[k] = kin.points[-1]
    return Trajectory.from_states(robot, t, qs, vs, ees)
