"""The scenario: robot, initial state, obstacles, safe zone and targets, checked when built."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin._overlap import boxes_overlap
from ovf_pin._validation import as_nonnegative
from ovf_pin.errors import ModelError, OvfPinError, ScenarioError
from ovf_pin.geometry import CollisionChecker
from ovf_pin.model import FreeFloatingRobot, State
from ovf_pin.obstacles import Box
from ovf_pin.scenario.grid import TargetGrid

__all__ = ["MAX_COORDINATE", "Scenario"]

#: Largest coordinate [m] of the base position and obstacles a scenario accepts.
MAX_COORDINATE = 1.0e6


@dataclass(frozen=True)
class Scenario:
    """A planning problem family: robot, initial state, obstacles, safe zone, targets.

    Build one in code or with :func:`load_scenario`. Construction checks that the initial
    state is within joint limits and collision-free against the enlarged obstacles.

    Attributes:
        robot: The satellite-manipulator model.
        initial: Initial state x(t=0); the paper starts at rest.
        obstacles: Real obstacles Γ_1..Γ_m.
        safe_zone: z_Γ [m], added to each side length of every obstacle for planning.
        name: Short name.
        description: Free text.
        default_target: Target P_T (dim,) [m] used when none is given, or ``None``.
        target_orientation: Orientation of the end-effector frame at the target, world frame
            [rad] ([angle] planar, [roll, pitch, yaw] spatial), or ``None`` (a point target);
            the field planners take it as their ``target_orientation``.
        position_tolerance: The target's position tolerance [m] (the field planners' ε, the
            RRT's ``tolerance``), or ``None`` for the planners' own.
        orientation_tolerance: The target's orientation tolerance [rad], or ``None``.
        grid: Target grid for effectiveness maps, or ``None``.
        planner_options: Per-planner option overrides, e.g. ``{"ovf": {"k_step": 3000}}``;
            checked against the planners' options when a planner is made.
        path: The file it was loaded from, if any.
    """

    robot: FreeFloatingRobot
    initial: State
    obstacles: tuple[Box, ...] = ()
    safe_zone: float = 0.0
    name: str = "scenario"
    description: str = ""
    default_target: np.ndarray | None = None
    target_orientation: tuple[float, ...] | None = None
    position_tolerance: float | None = None
    orientation_tolerance: float | None = None
    grid: TargetGrid | None = None
    planner_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    path: Path | None = None
    checker: CollisionChecker = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        robot = self.robot
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(
            self, "safe_zone", as_nonnegative(self.safe_zone, "safe_zone", error=ScenarioError)
        )
        q, v = self.initial.q, self.initial.v
        if q.shape != (robot.nq,) or v.shape != (robot.nv,):
            raise ScenarioError(
                f"initial state has q {q.shape}, v {v.shape}; the robot needs "
                f"({robot.nq},), ({robot.nv},)",
                path=self.path,
                key="initial",
            )
        try:
            robot.check_base_orientation(q)
        except OvfPinError as exc:
            raise ScenarioError(str(exc), path=self.path, key="initial.base_pose") from None
        try:
            robot.check_joint_limits(robot.joints_of(q))
        except OvfPinError as exc:
            raise ScenarioError(str(exc), path=self.path, key="initial.joints") from None
        self._check_start(q, v)
        try:
            checker = CollisionChecker(robot, self.obstacles, self.safe_zone, rest=q)
        except ModelError as exc:  # the robot's collision geometry (a mesh, the SRDF, the mount)
            key = getattr(exc, "key", None) or "robot"
            raise ScenarioError(str(exc), path=self.path, key=key) from None
        except OvfPinError as exc:
            key = getattr(exc, "key", None) or "obstacles"
            raise ScenarioError(str(exc), path=self.path, key=key) from None
        pairs = checker.colliding_pairs(q)
        if pairs:
            names = ", ".join(
                f"link {k} with obstacle {i} ({checker.obstacles[i].name or i})" for k, i in pairs
            )
            raise ScenarioError(
                f"initial state is in collision with the enlarged obstacles: {names}; move "
                "the obstacles, reduce safe_zone or change the initial joints",
                path=self.path,
                key="initial",
            )
        body = robot.satellite_box(q)
        if body is not None:
            for i, big in enumerate(checker.enlarged[: checker.n_world]):  # not appendages
                if big.dim == body.dim and boxes_overlap(body, big):
                    raise ScenarioError(
                        f"obstacle {self.obstacles[i].name or i} (enlarged by the safe zone) "
                        "overlaps the satellite body at the initial state; move the obstacle, "
                        "reduce safe_zone or move the satellite (initial base_pose)",
                        path=self.path,
                        key=f"obstacles[{i}]",
                    )
        if checker.mode.value != "segments" or robot.satellite is not None:
            contacts = checker.colliding_objects(q)
            if contacts:
                names = ", ".join(f"{a} with {b}" for a, b in contacts)
                raise ScenarioError(
                    f"initial state is in collision ({names}): the arm's collision geometry "
                    "touches an enlarged obstacle, the satellite body or itself; move the "
                    "obstacles, reduce safe_zone or change the initial joints",
                    path=self.path,
                    key="initial",
                )
        object.__setattr__(self, "checker", checker)
        if self.default_target is not None:
            t = np.array(self.default_target, dtype=float)
            if t.shape != (robot.dim,) or not np.all(np.isfinite(t)):
                raise ScenarioError(
                    f"default target must be {robot.dim} finite numbers, got {t.tolist()}",
                    path=self.path,
                    key="target.default",
                )
            object.__setattr__(self, "default_target", t)
        if self.grid is not None and self.grid.dim != robot.dim:
            raise ScenarioError(
                f"grid has {self.grid.dim} axes but the robot moves in {robot.dim}D",
                path=self.path,
                key="grid",
            )

    def _check_start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Refuse starts no plan can leave: joints at a limit, far coordinates, momentum.

        The planners stop as ``joint_limit`` as soon as a joint is not strictly inside its
        range, so a joint exactly at a limit, or whose lower limit equals its upper one, would
        end every plan at step 0. Coordinates beyond :data:`MAX_COORDINATE` lose all
        precision (1e300 m read as a collision). The system starts with zero momentum
        (conserved along any plan, Section 2); joint rates are fine with the zero-momentum
        base velocity (``robot.state`` computes it).
        """
        robot = self.robot
        theta = robot.joints_of(q)
        for name, x, lo, hi in zip(
            robot.joint_names, theta, robot.lower_limits, robot.upper_limits, strict=True
        ):
            if lo == hi:
                raise ScenarioError(
                    f"joint {name} has lower limit = upper limit = {float(lo):g}: it cannot "
                    "move and every plan would stop at step 0; widen its range in the URDF or "
                    "lock the joint",
                    path=self.path,
                    key="initial.joints",
                )
            if x == lo or x == hi:
                side = "lower" if x == lo else "upper"
                raise ScenarioError(
                    f"initial joint {name} = {float(x):g} is exactly at its {side} limit; the "
                    "planners need every joint strictly inside its range (the plan would stop "
                    "at step 0 as joint_limit): move it inside",
                    path=self.path,
                    key="initial.joints",
                )
        far = [float(x) for x in q[: robot.dim] if abs(x) > MAX_COORDINATE]
        if far:
            raise ScenarioError(
                f"initial base position {[float(x) for x in q[: robot.dim]]} m is beyond "
                f"{MAX_COORDINATE:g} m from the origin; put the scenario near the origin",
                path=self.path,
                key="initial.base_pose",
            )
        for i, box in enumerate(self.obstacles):
            if np.any(np.abs(box.center) > MAX_COORDINATE) or np.any(box.size > MAX_COORDINATE):
                raise ScenarioError(
                    f"obstacle {box.name or i} has a centre or size beyond {MAX_COORDINATE:g} m "
                    f"(centre {box.center.tolist()}, size {box.size.tolist()}); use coordinates "
                    "near the origin",
                    path=self.path,
                    key=f"obstacles[{i}]",
                )
        if np.any(v != 0.0):
            mom = robot.momentum(q, v)
            size = float(np.linalg.norm(mom.linear) + np.linalg.norm(mom.angular))
            scale = robot.link_momentum_scale(q, v) + robot.total_mass * float(
                np.linalg.norm(v[: robot.nb])
            )
            if size > 1e-9 * max(1.0, scale):
                raise ScenarioError(
                    f"initial state has non-zero momentum (|p| + |L| = {size:.3g}): the system "
                    "must start with zero momentum (at rest, or joint rates with the "
                    "zero-momentum base velocity of robot.state(..., joint_rates=...)); "
                    "remove the base velocity",
                    path=self.path,
                    key="initial",
                )

    @property
    def enlarged_obstacles(self) -> tuple[Box, ...]:
        """The world obstacles enlarged by the safe zone (``obstacles``, one to one)."""
        return self.checker.enlarged[: self.checker.n_world]

    @property
    def field_obstacles(self) -> tuple[Box, ...]:
        """What the planners avoid: the obstacles, then the satellite's appendages.

        The appendages are at their initial pose, in the world frame; real size (the checker
        enlarges them by the safe zone).
        """
        return self.checker.obstacles

    def options_for(self, planner: str) -> dict[str, Any]:
        """The option overrides this scenario gives for ``planner`` (may be empty)."""
        return dict(self.planner_options.get(planner, {}))

    def with_target(
        self,
        orientation: Sequence[float] | None = None,
        orientation_tolerance: float | None = None,
        position_tolerance: float | None = None,
    ) -> Scenario:
        """This scenario with a pose target: the given fields replaced, the rest shared.

        Args:
            orientation: [angle] (planar) or [roll, pitch, yaw] [rad], world frame.
            orientation_tolerance: [rad].
            position_tolerance: [m].

        Raises:
            ScenarioError: Angles of the wrong count or not finite, a tolerance <= 0.
        """
        out = copy.copy(self)  # the checker is shared: the geometry does not change
        if orientation is not None:
            object.__setattr__(out, "target_orientation", _orientation(self.robot.dim, orientation))
        for name, value in (
            ("orientation_tolerance", orientation_tolerance),
            ("position_tolerance", position_tolerance),
        ):
            if value is not None:
                object.__setattr__(out, name, _tolerance(name, value))
        return out

    def at_rest_from(self, q: np.ndarray) -> Scenario:
        """This scenario started at rest from configuration q (nq,); the rest shared.

        The geometry and its checker are shared; q is taken as given (a state that a planner
        reached, on a path it certified), not re-checked against the obstacles.
        """
        out = copy.copy(self)
        state = State(np.array(q, dtype=float), np.zeros(self.robot.nv))
        object.__setattr__(out, "initial", state)
        return out


def _orientation(dim: int, angles: Sequence[float]) -> tuple[float, ...]:
    """[angle] (planar) or [roll, pitch, yaw] [rad] as floats, checked."""
    try:
        values = tuple(float(a) for a in angles)
    except (TypeError, ValueError):
        raise ScenarioError(f"target orientation must be angles [rad], got {angles!r}") from None
    want = 1 if dim == 2 else 3
    if len(values) != want or not all(math.isfinite(a) for a in values):
        what = "one angle about z" if dim == 2 else "roll, pitch and yaw"
        raise ScenarioError(
            f"target orientation must be {what} (finite) for this {dim}D robot, got {values}"
        )
    return values


def _tolerance(name: str, value: Any) -> float:
    """A positive finite tolerance."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        raise ScenarioError(f"target {name} must be a positive number, got {value!r}")
    if not math.isfinite(value):
        raise ScenarioError(f"target {name} must be finite, got {value!r}")
    return float(value)
