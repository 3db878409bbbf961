"""Shortcutting of RRT paths, with the base re-propagated and every edge re-certified.

An RRT path is a polyline in the joint space. Joining two of its vertices i < j by a straight
edge shortens it, but the satellite's pose depends on the joint path (zero momentum, eq. 15):
after a shortcut the base reaches vertex j in another pose, so every later vertex moves in the
world too. A shortcut is therefore kept only if

* the new edge i -> j and every later edge, re-propagated at zero momentum from the new base
  pose (:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`), pass the RRT's own edge
  certificate (the RRT's edge kernel, ``certified_edge``: sub-steps no longer than
  ``resolution``, the swept motion bounded against the clearances, bisection);
* the end effector still ends within ``max(tolerance, the input's final error)`` of the
  target, if need be after up to ``reconnect_steps`` certified resolved-rate steps
  θ += J_D^# (P_T - P_ee) (the RRT's connection law);
* the path gets shorter in the joint space.

Pairs (i, j) are drawn at random from a seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners.rrt import RRTPlanner
from ovf_pin.planners.rrt.edges import certified_edge
from ovf_pin.planners.rrt.polyline import polyline_trajectory as _polyline
from ovf_pin.trajectory import Trajectory

__all__ = ["ShortcutOptions", "ShortcutResult", "polyline_trajectory", "shortcut"]


@dataclass(frozen=True)
class ShortcutOptions:
    """Options of :func:`shortcut`.

    Attributes:
        attempts: Random vertex pairs tried.
        seed: Seed of the ``numpy.random.Generator`` that draws them.
        reconnect_steps: Resolved-rate steps allowed to bring the end effector back to the
            target after a shortcut moved the base.
    """

    attempts: int = 60
    seed: int = 0
    reconnect_steps: int = 8

    def __post_init__(self) -> None:
        if self.attempts < 0 or self.reconnect_steps < 0:
            raise PlanningInputError("shortcut attempts and reconnect_steps must be >= 0")


@dataclass(frozen=True)
class ShortcutResult:
    """What :func:`shortcut` returns.

    Attributes:
        trajectory: The shortcut path (vertices at 1 rad/s, as :meth:`RRTPlanner.path_trajectory`).
        attempts: Pairs tried.
        accepted: Shortcuts kept.
        length_before: Joint-space length of the input path [rad].
        length_after: Joint-space length of the output path [rad].
        final_error_m: |P_ee - P_T| at the end of the output path [m].
    """

    trajectory: Trajectory
    attempts: int
    accepted: int
    length_before: float
    length_after: float
    final_error_m: float

    def to_dict(self) -> dict[str, float | int]:
        """A JSON-ready dict (no arrays)."""
        return {
            "attempts": self.attempts,
            "accepted": self.accepted,
            "vertices": len(self.trajectory),
            "length_before_rad": self.length_before,
            "length_after_rad": self.length_after,
            "final_error_m": self.final_error_m,
        }


def _length(qs: np.ndarray, nbq: int) -> float:
    return float(np.linalg.norm(np.diff(qs[:, nbq:], axis=0), axis=1).sum())


class _Certifier:
    """Propagates and certifies straight joint-space edges as the RRT does."""

    def __init__(self, planner: RRTPlanner):
        self.planner = planner
        self.robot = planner.scenario.robot
        self.checker = planner.scenario.checker
        self.options = planner.options

    def edge(self, q: np.ndarray, joints_to: np.ndarray) -> np.ndarray | None:
        """q at the end of the certified edge q -> joints_to, or None if it is rejected."""
        robot, o = self.robot, self.options
        theta_a = q[robot.nbq :]
        length = float(np.linalg.norm(joints_to - theta_a))
        if length < 1e-12:
            return q
        g = robot.reaction(theta_a)
        kernel = self.planner._kernel()  # the RRT's own propagation and certificate
        clear, pts = kernel.clearance_and_points(q)
        edge = certified_edge(kernel, q, g, clear, pts, joints_to, length, o.resolution,
                              o.max_bisections)  # fmt: skip
        return None if edge is None else edge[0]

    def reconnect(
        self, qs: list[np.ndarray], target: np.ndarray, bound: float, steps: int
    ) -> list[np.ndarray] | None:
        """``qs`` extended by certified resolved-rate steps until |P_ee - P_T| <= bound."""
        robot = self.robot
        qs = list(qs)
        for k in range(steps + 1):
            kin = robot.kinematics(qs[-1])
            error = target - kin.points[-1]
            if float(np.linalg.norm(error)) <= bound:
                return qs
            if k == steps:
                break
            step = np.linalg.pinv(kin.generalized_jacobian(None)) @ error
            length = float(np.linalg.norm(step))
            if length > self.options.step:
                step *= self.options.step / length
            joints_to = qs[-1][robot.nbq :] + step
            if not robot.within_limits(joints_to):
                return None
            q_next = self.edge(qs[-1], joints_to)
            if q_next is None:
                return None
            qs.append(q_next)
        return None


def shortcut(
    planner: RRTPlanner,
    trajectory: Trajectory,
    target: np.ndarray,
    options: ShortcutOptions | None = None,
) -> ShortcutResult:
    """Shorten an RRT path by random certified shortcuts (see the module docstring).

    Args:
        planner: The RRT planner that made the path (its scenario and certificate options).
        trajectory: The path, e.g. ``PlanResult.trajectory`` of that planner.
        target: P_T (dim,) [m], world frame.
        options: Attempts and seed.

    Returns:
        A :class:`ShortcutResult`; with no shortcut kept, the input path.

    Raises:
        PlanningInputError: A planner that is not an RRT, or a trajectory of another robot.
    """
    if not isinstance(planner, RRTPlanner):
        raise PlanningInputError(f"shortcut needs an RRTPlanner, got {type(planner).__name__}")
    o = options or ShortcutOptions()
    robot = planner.scenario.robot
    trajectory.check_robot(robot)
    target = np.asarray(target, dtype=float)
    cert = _Certifier(planner)
    nbq = robot.nbq
    path = [np.array(q, dtype=float) for q in trajectory.q]
    length_before = _length(trajectory.q, nbq)
    error0 = float(np.linalg.norm(robot.ee_position(path[-1]) - target))
    bound = max(planner.options.tolerance, error0)
    rng = np.random.default_rng(o.seed)
    accepted = 0
    for _ in range(o.attempts):
        if len(path) < 3:
            break
        i, j = sorted(int(x) for x in rng.choice(len(path), size=2, replace=False))
        if j - i < 2:
            continue
        new = path[: i + 1]
        ok = True
        for q_next in path[j:]:
            q_end = cert.edge(new[-1], q_next[nbq:])
            if q_end is None:
                ok = False
                break
            new.append(q_end)
        if not ok:
            continue
        joined = cert.reconnect(new, target, bound, o.reconnect_steps)
        if joined is None or _length(np.array(joined), nbq) >= _length(np.array(path), nbq):
            continue
        path = joined
        accepted += 1
    qs = np.array(path)
    out = polyline_trajectory(planner, qs)
    return ShortcutResult(
        out,
        o.attempts,
        accepted,
        length_before,
        _length(qs, nbq),
        float(np.linalg.norm(out.ee[-1] - target)),
    )


def polyline_trajectory(planner: RRTPlanner, qs: np.ndarray) -> Trajectory:
    """Vertices ``qs`` (N, nq) as a trajectory at 1 rad/s along the joint polyline.

    The convention of :meth:`RRTPlanner.path_trajectory`
    (:func:`ovf_pin.planners.rrt.polyline.polyline_trajectory`).
    """
    return _polyline(planner.scenario.robot, qs)
