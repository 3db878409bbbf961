"""The planner interface shared by OVF, APF and RRT: options, statuses, results.

A planner is built from a :class:`~ovf_pin.scenario.Scenario` and options, and answers
``plan(target)`` with a :class:`PlanResult`. "No path" is a :class:`Status`, not an exception:
effectiveness maps count it. Misuse (a target of the wrong length, NaN, unknown options)
raises :class:`~ovf_pin.errors.PlanningInputError`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
import time
import types
import typing
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar

import numpy as np

from ovf_pin._compile_time import Stopwatch
from ovf_pin._validation import as_vector
from ovf_pin.errors import PlanningInputError
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import Trajectory

__all__ = [
    "Attempt",
    "PlanResult",
    "Planner",
    "PlannerOptions",
    "Status",
]


class Status(str, Enum):
    """How a planning run ended."""

    SUCCESS = "success"  #: the end effector reached the target within ε
    COLLISION = "collision"  #: a link touched an enlarged obstacle
    JOINT_LIMIT = "joint_limit"  #: a joint left its range
    MAX_STEPS = "max_steps"  #: k_step steps without reaching the target
    LOCAL_MINIMUM = "local_minimum"  #: the motion stalled away from the target
    DIVERGED = "diverged"  #: the integration produced non-finite or exploding states
    TARGET_IN_OBSTACLE = "target_in_obstacle"  #: the target lies in an enlarged obstacle
    UNREACHABLE = "unreachable"  #: the target is farther from the system CoM than the arm reaches
    NO_VERTEX = "no_vertex"  #: (RRT) no tree vertex's end effector lies within tolerance
    ATTITUDE_LIMIT = "attitude_limit"  #: the satellite turned beyond the attitude bound

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Attempt:
    """One run of a planner's inner loop (e.g. one γ set of OVF).

    Attributes:
        status: How it ended.
        steps: Integration steps taken.
        final_distance: |P_ee - P_T| at the end [m].
        min_clearance: Smallest arm-to-enlarged-obstacle distance seen [m].
        label: What distinguishes it (e.g. the γ set).
    """

    status: Status
    steps: int
    final_distance: float
    min_clearance: float
    label: Any = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {
            "status": self.status.value,
            "steps": self.steps,
            "final_distance_m": self.final_distance,
            "min_clearance_m": _json_float(self.min_clearance),
            "label": self.label,
        }


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns.

    Attributes:
        status: :attr:`Status.SUCCESS` or the named failure.
        method: Registry name of the planner ("ovf", "apf", "rrt").
        target: P_T (dim,) [m].
        trajectory: States at every planning step (for a failure, those of the attempt that
            ended closest to the target), or ``None`` when nothing was integrated.
        planning_time_s: Wall time of ``plan`` [s] (``time.perf_counter``), less the time
            spent compiling code (``compile_time_s``).
        steps: Integration steps of the returned trajectory.
        min_clearance_m: Smallest distance from the arm to the enlarged obstacles along the
            returned trajectory [m] (negative: penetration; inf: no obstacles).
        message: A human-readable reason.
        extras: Planner-specific details (OVF: ``gamma``, ``attempts``; RRT: vertex, tree).
        compile_time_s: Wall time of ``plan`` spent compiling the planner's kernels [s]
            (the first plan of a fresh installation; 0 once they are in numba's cache).
    """

    status: Status
    method: str
    target: np.ndarray
    trajectory: Trajectory | None
    planning_time_s: float
    steps: int
    min_clearance_m: float
    message: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    compile_time_s: float = 0.0

    def __post_init__(self) -> None:
        # The trajectory carries the plan's status, so a file written from it says whether
        # the plan succeeded (Trajectory.status).
        traj = self.trajectory
        if traj is not None and traj.status is None:
            object.__setattr__(
                self, "trajectory", traj.with_status(Status(self.status).value, self.message)
            )

    @property
    def success(self) -> bool:
        """Whether the target was reached."""
        return self.status is Status.SUCCESS

    @property
    def final_ee(self) -> np.ndarray | None:
        """Final end-effector position (dim,) [m], or ``None``."""
        return None if self.trajectory is None else self.trajectory.ee[-1].copy()

    @property
    def final_joints(self) -> np.ndarray | None:
        """Final joint positions (n,) [rad], or ``None``."""
        return None if self.trajectory is None else self.trajectory.joints[-1].copy()

    @property
    def final_base(self) -> np.ndarray | None:
        """Final base pose: [x, y, yaw] (planar) or [x, y, z, qx, qy, qz, qw], or ``None``."""
        return None if self.trajectory is None else self.trajectory.base_pose[-1].copy()

    def attitude_figures(self) -> dict[str, float | None]:
        """The satellite's rotation [deg] from its initial orientation: final and largest.

        Keys ``attitude_final_deg`` and ``attitude_max_deg`` (``None`` without a trajectory).
        """
        if self.trajectory is None:
            return {"attitude_final_deg": None, "attitude_max_deg": None}
        return self.trajectory.attitude_figures()

    def summary(self) -> dict[str, Any]:
        """A JSON-ready dict of the result (no trajectory arrays)."""

        def vec(x: np.ndarray | None) -> list[float] | None:
            return None if x is None else [float(v) for v in x]

        out: dict[str, Any] = {
            "status": self.status.value,
            "success": self.success,
            "method": self.method,
            "target": vec(self.target),
            "final_ee": vec(self.final_ee),
            "final_joints": vec(self.final_joints),
            "final_base": vec(self.final_base),
            "final_error_m": (
                None
                if self.trajectory is None
                else float(np.linalg.norm(self.trajectory.ee[-1] - self.target))
            ),
            "gamma": self.extras.get("gamma"),
            **self.attitude_figures(),
            "steps": self.steps,
            "planning_time_s": self.planning_time_s,
            "compile_time_s": self.compile_time_s,
            "min_clearance_m": _json_float(self.min_clearance_m),
            "message": self.message,
        }
        for key, value in self.extras.items():
            if key not in out:
                out[key] = value
        return out


def _json_float(x: float) -> float | None:
    """JSON has no inf/NaN: map them to None."""
    return float(x) if np.isfinite(x) else None


@dataclass(frozen=True)
class PlannerOptions:
    """Base class of planner options: frozen dataclasses with the paper's defaults.

    Subclasses declare typed fields; :meth:`from_mapping` builds one from a dict of overrides
    and rejects unknown keys and values of the wrong type.
    """

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and _optional(hints[f.name]):
                continue
            kind = _base_type(hints[f.name])
            if kind is float:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise PlanningInputError(f"option {f.name} must be a number, got {value!r}")
                if not np.isfinite(value):
                    raise PlanningInputError(f"option {f.name} must be finite, got {value!r}")
                object.__setattr__(self, f.name, float(value))
            elif kind is int:
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    if not (isinstance(value, float) and value.is_integer()):
                        raise PlanningInputError(
                            f"option {f.name} must be an integer, got {value!r}"
                        )
                object.__setattr__(self, f.name, int(value))
            elif kind is bool and not isinstance(value, bool):
                raise PlanningInputError(f"option {f.name} must be true or false, got {value!r}")
        self.validate()

    def validate(self) -> None:
        """Check value ranges; subclasses raise :class:`PlanningInputError` with the fix."""

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None, **more: Any) -> PlannerOptions:
        """Defaults overridden by ``values`` then by keyword arguments."""
        merged = {**(values or {}), **more}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(merged) - names)
        if unknown:
            raise PlanningInputError(
                f"unknown option(s) {unknown} for {cls.__name__}; valid: {sorted(names)}"
            )
        return cls(**merged)

    def replace(self, **changes: Any) -> PlannerOptions:
        """A copy with some options changed."""
        return type(self).from_mapping(self.to_dict(), **changes)

    def to_dict(self) -> dict[str, Any]:
        """The options as a plain dict."""
        return dataclasses.asdict(self)

    def _positive(self, *names: str) -> None:
        for name in names:
            if getattr(self, name) <= 0:
                raise PlanningInputError(
                    f"option {name} must be positive, got {getattr(self, name)!r}"
                )

    def _nonnegative(self, *names: str) -> None:
        for name in names:
            if getattr(self, name) < 0:
                raise PlanningInputError(
                    f"option {name} must be non-negative, got {getattr(self, name)!r}"
                )


def _optional(hint: Any) -> bool:
    """Whether a type hint admits ``None`` (``float | None``)."""
    return typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in (
        typing.get_args(hint)
    )


def _base_type(hint: Any) -> Any:
    """Float for ``float``, int for ``int`` or ``int | None``, etc."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return args[0] if len(args) == 1 else None
    return hint


#: Guards the creation of the planners' per-object busy records.
_BUSY_GUARD = threading.Lock()


class Planner(ABC):
    """A trajectory planner for one scenario.

    Subclasses set :attr:`name` and :attr:`Options`, and implement :meth:`_plan`.

    A planner keeps scratch state between calls (kernels, work arrays, trees), so one planner
    object plans in one thread at a time: :meth:`plan` called from a second thread while the
    first is planning raises :class:`PlanningInputError` (make one planner per thread).

    Args:
        scenario: The robot, initial state, obstacles and safe zone.
        options: Options; defaults are the paper's, then the scenario's overrides for this
            planner, then ``overrides``.
        **overrides: Individual option overrides.
    """

    name: ClassVar[str]
    Options: ClassVar[type[PlannerOptions]]
    #: Whether one tree, grown once, answers every target of a map (the paper's RRT): a
    #: map then grows it first, stores it beside the results and reuses it on resume.
    shares_a_tree: ClassVar[bool] = False
    #: Whether its paths are joint-space polylines that ``planners.shortcut`` can shorten
    #: with the planner's edge certificate before retiming (the RRT's).
    shortcuts_paths: ClassVar[bool] = False
    #: The option that takes the scenario target's position tolerance, if any.
    tolerance_option: ClassVar[str | None] = None
    #: Whether the planner reaches a target orientation (a pose target).
    plans_poses: ClassVar[bool] = False
    #: The satellite attitude modes (option ``attitude``, :mod:`~ovf_pin.planners._attitude`)
    #: the planner honours. ``("free",)``: it has no ``attitude`` option, the satellite turns
    #: as the path makes it (RRT, OMPL).
    attitude_modes: ClassVar[tuple[str, ...]] = ("free",)

    def __init__(self, scenario: Scenario, options: PlannerOptions | None = None, **overrides: Any):
        if not isinstance(scenario, Scenario):
            raise PlanningInputError(f"expected a Scenario, got {type(scenario).__name__}")
        self.scenario = scenario
        if options is None:
            options = self.Options.from_mapping(
                {**self._target_options(scenario), **scenario.options_for(self.name)}, **overrides
            )
        elif not isinstance(options, self.Options):
            raise PlanningInputError(
                f"{type(self).__name__} takes {self.Options.__name__}, got {type(options).__name__}"
            )
        elif overrides:
            options = options.replace(**overrides)
        self.options = options

    @classmethod
    def _target_options(cls, scenario: Scenario) -> dict[str, Any]:
        """Options the scenario's ``[target]`` gives (its tolerances, its orientation).

        Below the scenario's ``[planner.*]`` table and the caller's overrides: the position
        tolerance goes to :attr:`tolerance_option`. A planner without :attr:`plans_poses`
        refuses a target orientation here.
        """
        if scenario.target_orientation is not None and not cls.plans_poses:
            raise PlanningInputError(
                f"planner {cls.name!r} plans to points; the scenario's target has an "
                "orientation: plan it with ovf, apf or auto"
            )
        if cls.tolerance_option is None or scenario.position_tolerance is None:
            return {}
        return {cls.tolerance_option: scenario.position_tolerance}

    def check_target(self, target: Any) -> np.ndarray:
        """Return the target as a (dim,) array or raise :class:`PlanningInputError`."""
        if target is None:
            if self.scenario.default_target is None:
                raise PlanningInputError(
                    f"scenario {self.scenario.name!r} has no default target; give one"
                )
            return self.scenario.default_target.copy()
        return as_vector(
            target, self.scenario.robot.dim, "target P_T [m]", error=PlanningInputError
        )

    def plan(self, target: Any = None) -> PlanResult:
        """Plan from the scenario's initial state to the target.

        Args:
            target: P_T (dim,) [m], world frame; the scenario's default if ``None``.

        Returns:
            A :class:`PlanResult`; failures are statuses.

        Raises:
            PlanningInputError: A target of the wrong length or not finite.
        """
        p_t = self.check_target(target)
        with self._exclusive():
            watch = Stopwatch()
            pre = self._precheck(p_t)
            if pre is not None:
                return self._prechecked(p_t, pre, watch.start)
            result = self._plan(p_t)
            return dataclasses.replace(
                result, planning_time_s=watch.work_s, compile_time_s=watch.compile_s
            )

    @contextlib.contextmanager
    def _exclusive(self) -> Iterator[None]:
        """Mark this planner busy in the calling thread for the block (re-entrant in it).

        Raises:
            PlanningInputError: Another thread is planning with this object.
        """
        me = threading.get_ident()
        with _BUSY_GUARD:
            owner, depth = self.__dict__.get("_busy", (None, 0))
            if owner is not None and owner != me:
                raise PlanningInputError(
                    f"this {type(self).__name__} is already planning in another thread; make "
                    "one planner per thread (its kernels and work arrays are not shared safely)"
                )
            self._busy = (me, depth + 1)
        try:
            yield
        finally:
            with _BUSY_GUARD:
                owner, depth = self._busy
                self._busy = (None, 0) if depth <= 1 else (owner, depth - 1)

    def _prechecked(self, target: np.ndarray, pre: tuple[Status, str], start: float) -> PlanResult:
        """The result of a target that :meth:`_precheck` decided (``start``: perf_counter)."""
        status, message = pre
        return PlanResult(
            status,
            self.name,
            target,
            None,
            time.perf_counter() - start,
            0,
            self.scenario.checker.min_clearance(self.scenario.initial.q),
            message,
        )

    def _start_geometry(self) -> tuple[Any, float, np.ndarray]:
        """(satellite box at the initial pose or None, reach from the CoM [m], CoM (dim,) [m]).

        Fixed by the (frozen) scenario, so computed once per planner.
        """
        cached = self.__dict__.get("_start_geometry_cache")
        if cached is None:
            sc = self.scenario
            cached = (
                sc.robot.satellite_box(sc.initial.q),
                sc.robot.max_reach_from_com(),
                np.array(sc.robot.center_of_mass(sc.initial.q)[: sc.robot.dim], dtype=float),
            )
            self._start_geometry_cache = cached
        return cached

    def _precheck(self, target: np.ndarray) -> tuple[Status, str] | None:
        """Statuses decided before planning: target in an obstacle or out of reach."""
        sc = self.scenario
        i = sc.checker.obstacle_containing(target, enlarged=True)
        if i is not None:
            real = sc.checker.obstacle_containing(target, enlarged=False) is not None
            where = "inside" if real else "in the safe zone of"
            name = sc.field_obstacles[i].name or str(i)
            return Status.TARGET_IN_OBSTACLE, f"target {target.tolist()} is {where} obstacle {name}"
        body, reach, com = self._start_geometry()
        if body is not None and body.contains(target):
            return (
                Status.TARGET_IN_OBSTACLE,
                f"target {target.tolist()} is inside the satellite body (at its initial pose)",
            )
        gap = math.hypot(*(target - com))  # no overflow for a target at 1e300 m
        if gap > reach + 1e-9:
            distance = f"{gap:.3f}" if gap < 1e6 else f"{gap:.3e}"
            return (
                Status.UNREACHABLE,
                f"target is {distance} m from the system centre of mass, which stays fixed; "
                f"the arm reaches at most {reach:.3f} m from it",
            )
        return None

    @abstractmethod
    def _plan(self, target: np.ndarray) -> PlanResult:
        """Plan to a checked target; ``planning_time_s`` is filled in by :meth:`plan`."""
