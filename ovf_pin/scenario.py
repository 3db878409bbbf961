"""Scenarios: a robot, its initial state, obstacles, safe zone, targets; TOML files.

A scenario file (TOML) looks like::

    name = "case1"
    description = "Rybus (2022), Section 4.3"
    safe_zone = 0.04                     # z_Γ [m]

    [robot]
    urdf = "../urdf/planar_2dof.urdf"    # relative to this file
    base = "planar"                      # or "free_flyer"
    ee_frame = "end_effector"

    [initial]
    base_pose = [0.0, 0.0, 0.0]          # x [m], y [m], yaw [rad]
    joints = [0.982, -2.608]             # [rad]; or joints_deg = [...]

    [[obstacles]]
    name = "Γ1"
    center = [0.9, -0.215]               # [m]
    width = 0.06                         # [m]
    height = 0.21                        # [m]
    angle_deg = 0.0                      # or angle = ... [rad]

    [target]
    default = [1.0, -0.25]               # [m]
    # orientation_deg = 30.0             # a pose target: the hand's angle (planar) [deg],
    #                                    # or orientation_rpy_deg = [r, p, y] /
    #                                    # orientation_quat = [x, y, z, w] in 3D
    # position_tolerance = 0.002         # [m]; orientation_tolerance_deg = 2.0

    [grid]                               # the effectiveness-map targets Π_T
    x = [0.7, 1.6]                       # [m]
    y = [-0.4, 0.5]                      # [m]
    n = 64                               # n x n points (or nx, ny)

    [planner.ovf]                        # optional option overrides, per planner
    k_step = 2000

Angles are radians unless the key ends in ``_deg``. A spatial (free_flyer) scenario gives
``base_pose = [x, y, z, qx, qy, qz, qw]`` (or ``base_position`` + ``base_rpy``/``base_rpy_deg``)
and obstacles with ``center`` (3), ``size`` (3) and an optional ``rpy``/``rpy_deg``.

The file is data: ``[planner.*]`` tables are read as tables of overrides here, and checked
against the planners' options when a planner is made
(:func:`~ovf_pin.planners.registry.make_planner`, in the file's and key's name).
"""

from __future__ import annotations

import base64
import copy
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin._overlap import boxes_overlap
from ovf_pin._validation import as_nonnegative
from ovf_pin.errors import ModelError, OvfPinError, ScenarioError
from ovf_pin.geometry import CollisionChecker
from ovf_pin.known_arms import KNOWN_ARMS
from ovf_pin.meshes import MeshReference, mesh_references
from ovf_pin.model import BaseType, FreeFloatingRobot, State
from ovf_pin.mounting import mount_arm
from ovf_pin.obstacles import Box
from ovf_pin.satellite import Satellite

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "BUNDLED_SCENARIOS",
    "Scenario",
    "TargetGrid",
    "bundled_scenario_path",
    "load_scenario",
    "resolve_scenario_path",
    "scenario_bundle",
    "scenario_from_bundle",
]

#: Names of the scenario files shipped with ovf_pin.
BUNDLED_SCENARIOS = (
    "case1",
    "case2",
    "case3",
    "spatial_demo",
    "spatial_wall",
    "ur5_satellite",
    "panda_satellite",
    "ur5_solar_array",
)


@dataclass(frozen=True)
class TargetGrid:
    """A regular grid of target positions Π_T (Section 4.4).

    Attributes:
        lower: Lower corner (dim,) [m], world frame.
        upper: Upper corner (dim,) [m].
        shape: Points per axis (dim,), x first.
    """

    lower: np.ndarray
    upper: np.ndarray
    shape: tuple[int, ...]

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=float)
        hi = np.array(self.upper, dtype=float)
        shape = tuple(int(s) for s in self.shape)
        if lo.shape != hi.shape or lo.ndim != 1 or len(shape) != lo.shape[0]:
            raise OvfPinError("grid lower, upper and shape must have the same length")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise OvfPinError("grid bounds must be finite")
        if np.any(hi <= lo):
            raise OvfPinError(f"grid upper bounds {hi.tolist()} must exceed lower {lo.tolist()}")
        if any(s < 1 for s in shape):
            raise OvfPinError(f"grid needs at least one point per axis, got {shape}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "shape", shape)

    @property
    def dim(self) -> int:
        """Number of axes (2 or 3)."""
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of targets |Π_T|."""
        return int(np.prod(self.shape))

    def axes(self) -> list[np.ndarray]:
        """Coordinates along each axis [m]; a single point sits at the lower bound."""
        return [
            np.linspace(lo, hi, n) if n > 1 else np.array([lo])
            for lo, hi, n in zip(self.lower, self.upper, self.shape, strict=True)
        ]

    def points(self) -> np.ndarray:
        """All targets (size, dim) [m], x varying fastest."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([m.ravel(order="F") for m in mesh], axis=1)

    def with_shape(self, n: int) -> TargetGrid:
        """The same area sampled with n points per axis."""
        return TargetGrid(self.lower, self.upper, (int(n),) * self.dim)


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


# ---------------------------------------------------------------------- file loading
_TOP_KEYS = {
    "name",
    "description",
    "safe_zone",
    "robot",
    "initial",
    "obstacles",
    "target",
    "grid",
    "planner",
    "satellite",
}

_ROBOT_KEYS = {"urdf", "base", "ee_frame", "collision", "capsule_radius", "package_dirs"}
_MOUNT_KEYS = {
    "arm_urdf",
    "arm",
    "base",
    "ee_frame",
    "package_dirs",
    "mount_xyz",
    "mount_rpy",
    "mount_rpy_deg",
    "locked_joints",
    "collision",
    "capsule_radius",
    "srdf",
    "mount_tolerance",
}


class _Reader:
    """Typed access to a TOML table that names the file and key in every error."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, path=self.path, key=key)

    def table(self, parent: Mapping[str, Any], key: str, prefix: str = "") -> dict[str, Any]:
        full = prefix + key
        value = parent.get(key)
        if not isinstance(value, dict):
            raise self.fail(full, f"missing table [{full}]" if value is None else "must be a table")
        return value

    def check_keys(self, table: Mapping[str, Any], allowed: set[str], where: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise self.fail(
                self.key(where, unknown[0]),
                f"unknown key(s) {unknown}; allowed keys here: {sorted(allowed)}",
            )

    @staticmethod
    def key(where: str, key: str) -> str:
        return f"{where}.{key}" if where else key

    def number(self, table: Mapping[str, Any], key: str, where: str) -> float:
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(self.key(where, key), f"must be a number, got {value!r}")
        if not np.isfinite(value):
            raise self.fail(self.key(where, key), f"must be finite, got {value!r}")
        return float(value)

    def positive(self, table: Mapping[str, Any], key: str, where: str) -> float:
        value = self.number(table, key, where)
        if value <= 0.0:
            raise self.fail(self.key(where, key), f"must be positive, got {value!r}")
        return value

    def vector(self, table: Mapping[str, Any], key: str, length: int, where: str) -> np.ndarray:
        value = table[key]
        full = self.key(where, key)
        if not isinstance(value, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
        ):
            raise self.fail(full, f"must be a list of {length} numbers, got {value!r}")
        if len(value) != length:
            raise self.fail(full, f"must have {length} numbers, got {len(value)}: {value!r}")
        arr = np.array(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise self.fail(full, f"must be finite, got {value!r}")
        return arr

    def angle_vector(
        self,
        table: Mapping[str, Any],
        key: str,
        length: int,
        where: str,
        required: bool,
        *,
        orientation: bool = True,
    ) -> np.ndarray | None:
        """A vector under ``key`` [rad] or ``key_deg`` [deg], converted to radians.

        ``orientation``: the angles describe an orientation (roll, pitch, yaw), so a value
        beyond 2π in radians is taken for degrees written under the radian key and refused.
        """
        deg_key = f"{key}_deg"
        if key in table and deg_key in table:
            raise self.fail(self.key(where, key), f"give either '{key}' or '{deg_key}', not both")
        if key in table:
            values = self.vector(table, key, length, where)
            if orientation:
                self._not_degrees(values, key, deg_key, where)
            return values
        if deg_key in table:
            return np.deg2rad(self.vector(table, deg_key, length, where))
        if required:
            raise self.fail(self.key(where, key), f"missing '{key}' (radians) or '{deg_key}'")
        return None

    def _not_degrees(self, values: np.ndarray, key: str, deg_key: str, where: str) -> None:
        """Refuse radians beyond 2π under an orientation key: degrees under the wrong key."""
        if np.any(np.abs(values) > 2.0 * np.pi):
            raise self.fail(
                self.key(where, key),
                f"{values.tolist()} are radians beyond 2π: these look like degrees; write "
                f"them as {deg_key} = {values.tolist()}, or give radians",
            )

    def angle(self, table: Mapping[str, Any], key: str, where: str) -> float:
        deg_key = f"{key}_deg"
        if key in table and deg_key in table:
            raise self.fail(self.key(where, key), f"give either '{key}' or '{deg_key}', not both")
        if key in table:
            value = self.number(table, key, where)
            self._not_degrees(np.array([value]), key, deg_key, where)
            return value
        if deg_key in table:
            return float(np.deg2rad(self.number(table, deg_key, where)))
        return 0.0


def _resolve(reader: _Reader, key: str, relative: str) -> Path:
    """``relative`` (to the scenario file) as an absolute path; a symlink loop is refused."""
    path = reader.path.parent / relative
    try:
        return path.resolve()
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop (Python < 3.13)
        raise reader.fail(
            key,
            f"cannot resolve {path} ({exc}); a symbolic link points (in a loop) to itself: "
            "point it at the real file",
        ) from None


def _load_robot(
    reader: _Reader, doc: Mapping[str, Any], urdf_override: Path | None = None
) -> FreeFloatingRobot:
    tab = reader.table(doc, "robot")
    if "satellite" in doc or "arm_urdf" in tab or "arm" in tab:
        return _load_mounted(reader, doc, tab)
    reader.check_keys(tab, _ROBOT_KEYS, "robot")
    if "urdf" not in tab or not isinstance(tab["urdf"], str):
        raise reader.fail(
            "robot.urdf",
            "missing: the path of the URDF (relative to this file) whose root link is the "
            "satellite; or describe the satellite in [satellite] and give [robot] arm_urdf",
        )
    urdf = urdf_override or _resolve(reader, "robot.urdf", tab["urdf"])
    if not urdf.is_file():
        raise reader.fail("robot.urdf", f"URDF file not found: {urdf}")
    base = tab.get("base", "planar")
    ee_frame = tab.get("ee_frame", "end_effector")
    if not isinstance(base, str):
        raise reader.fail("robot.base", f'must be "planar" or "free_flyer", got {base!r}')
    if not isinstance(ee_frame, str):
        raise reader.fail("robot.ee_frame", f"must be a frame name (a string), got {ee_frame!r}")
    collision, radius = _collision_keys(reader, tab)
    dirs = _package_dirs(reader, tab)
    try:
        return FreeFloatingRobot(
            urdf,
            BaseType.parse(base),
            ee_frame=ee_frame,
            package_dirs=dirs,
            collision=collision or "segments",
            capsule_radius=radius,
        )
    except OvfPinError as exc:
        key = "robot.ee_frame" if "frame" in str(exc) else "robot"
        raise reader.fail(key, str(exc)) from None


def _collision_keys(reader: _Reader, tab: Mapping[str, Any]) -> tuple[str, float]:
    collision = tab.get("collision", None)
    if collision is not None and collision not in ("urdf", "capsules", "segments"):
        raise reader.fail(
            "robot.collision", f'must be "urdf", "capsules" or "segments", got {collision!r}'
        )
    radius = 0.0
    if "capsule_radius" in tab:
        radius = reader.number(tab, "capsule_radius", "robot")
        if radius < 0.0:
            raise reader.fail("robot.capsule_radius", f"must be >= 0 [m], got {radius}")
        if collision != "capsules":
            raise reader.fail("robot.capsule_radius", 'only used with collision = "capsules"')
    elif collision == "capsules":
        raise reader.fail(
            "robot.capsule_radius",
            'missing: collision = "capsules" needs the links\' radius [m] (or use "segments")',
        )
    return collision or "", radius


def _package_dirs(reader: _Reader, tab: Mapping[str, Any]) -> list[str]:
    dirs = tab.get("package_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        raise reader.fail("robot.package_dirs", f"must be a list of folder paths, got {dirs!r}")
    return [str(_resolve(reader, "robot.package_dirs", d)) for d in dirs]


def _load_satellite(reader: _Reader, doc: Mapping[str, Any], dim: int = 3) -> Satellite:
    if "satellite" not in doc:
        raise reader.fail(
            "satellite",
            "missing table [satellite] (mass [kg], size [m]): a mounted arm needs its satellite",
        )
    sat = reader.table(doc, "satellite")
    reader.check_keys(sat, {"mass", "size", "inertia", "appendages"}, "satellite")
    for key in ("mass", "size"):
        if key not in sat:
            raise reader.fail(f"satellite.{key}", "missing")
    mass = reader.positive(sat, "mass", "satellite")
    size = reader.vector(sat, "size", 3, "satellite")
    if np.any(size <= 0.0):
        raise reader.fail("satellite.size", f"side lengths must be positive, got {size.tolist()}")
    inertia = None
    if "inertia" in sat:
        inertia = reader.vector(sat, "inertia", 3, "satellite")
    appendages = _load_boxes(
        reader, sat.get("appendages", []), "satellite.appendages", dim, "appendage "
    )
    try:
        return Satellite(mass, tuple(size), None if inertia is None else tuple(inertia), appendages)
    except OvfPinError as exc:
        raise reader.fail("satellite", str(exc)) from None


def _load_mounted(
    reader: _Reader, doc: Mapping[str, Any], tab: Mapping[str, Any]
) -> FreeFloatingRobot:
    if "urdf" in tab:
        raise reader.fail(
            "robot.urdf",
            "with a [satellite] table the arm is mounted: give arm_urdf (or arm) instead of "
            "urdf (urdf means: the URDF's root link is the satellite)",
        )
    reader.check_keys(tab, _MOUNT_KEYS, "robot")
    base_name = tab.get("base", "free_flyer")
    satellite = _load_satellite(reader, doc, 2 if base_name == "planar" else 3)
    if ("arm_urdf" in tab) == ("arm" in tab):
        raise reader.fail(
            "robot.arm_urdf",
            "give exactly one of arm_urdf = 'path/arm.urdf' or arm = one of "
            + ", ".join(repr(k) for k in sorted(KNOWN_ARMS)),
        )
    if "arm" in tab:
        arm = tab["arm"]
        if not isinstance(arm, str) or arm.lower() not in KNOWN_ARMS:
            raise reader.fail(
                "robot.arm",
                f"unknown arm {arm!r}; known (example-robot-data): "
                + ", ".join(sorted(KNOWN_ARMS)),
            )
        arm_source: Any = arm
    else:
        if not isinstance(tab["arm_urdf"], str):
            raise reader.fail("robot.arm_urdf", "must be a path (a string)")
        arm_source = _resolve(reader, "robot.arm_urdf", tab["arm_urdf"])
        if not arm_source.is_file():
            raise reader.fail("robot.arm_urdf", f"URDF file not found: {arm_source}")
    base = tab.get("base", "free_flyer")
    if not isinstance(base, str):
        raise reader.fail("robot.base", f'must be "planar" or "free_flyer", got {base!r}')
    ee_frame = tab.get("ee_frame")
    if ee_frame is not None and not isinstance(ee_frame, str):
        raise reader.fail("robot.ee_frame", f"must be a frame name (a string), got {ee_frame!r}")
    mount_xyz = reader.vector(tab, "mount_xyz", 3, "robot") if "mount_xyz" in tab else np.zeros(3)
    rpy = reader.angle_vector(tab, "mount_rpy", 3, "robot", required=False)
    locked = tab.get("locked_joints")
    if locked is not None:
        if not isinstance(locked, dict):
            raise reader.fail(
                "robot.locked_joints", "must be a table, e.g. { finger_joint1 = 0.0 }"
            )
        for name, value in locked.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise reader.fail(
                    f"robot.locked_joints.{name}", f"must be a number [rad] or [m], got {value!r}"
                )
    collision, radius = _collision_keys(reader, tab)
    srdf = None
    if "srdf" in tab:
        if not isinstance(tab["srdf"], str):
            raise reader.fail("robot.srdf", "must be a path (a string)")
        srdf = _resolve(reader, "robot.srdf", tab["srdf"])
        if not srdf.is_file():
            raise reader.fail("robot.srdf", f"SRDF file not found: {srdf}")
    tolerance = None
    if "mount_tolerance" in tab:
        tolerance = reader.number(tab, "mount_tolerance", "robot")
        if tolerance < 0.0:
            raise reader.fail("robot.mount_tolerance", f"must be >= 0 [m], got {tolerance}")
    try:
        return mount_arm(
            arm_source,
            satellite,
            mount_xyz=mount_xyz,
            mount_rpy=np.zeros(3) if rpy is None else rpy,
            base=base,
            ee_frame=ee_frame,
            locked_joints=locked,
            package_dirs=_package_dirs(reader, tab),
            collision=collision or "urdf",
            capsule_radius=radius,
            srdf=srdf,
            mount_tolerance=tolerance,
        )
    except OvfPinError as exc:
        key = getattr(exc, "key", None) or "robot"
        raise reader.fail(key, str(exc)) from None


def _load_initial(reader: _Reader, doc: Mapping[str, Any], robot: FreeFloatingRobot) -> State:
    tab = reader.table(doc, "initial")
    w = "initial"
    planar = robot.base_type is BaseType.PLANAR
    allowed = {"joints", "joints_deg", "joint_rates"}
    allowed |= (
        {"base_pose", "base_pose_deg"}
        if planar
        else {"base_pose", "base_position", "base_rpy", "base_rpy_deg"}
    )
    reader.check_keys(tab, allowed, w)
    joints = reader.angle_vector(tab, "joints", robot.n_joints, w, required=True, orientation=False)
    if planar:
        if "base_pose_deg" in tab:
            raise reader.fail(
                f"{w}.base_pose_deg", "mixes metres and degrees; use base_pose [x, y, yaw_rad]"
            )
        pose = reader.vector(tab, "base_pose", 3, w) if "base_pose" in tab else np.zeros(3)
    elif "base_pose" in tab:
        if {"base_position", "base_rpy", "base_rpy_deg"} & set(tab):
            raise reader.fail(f"{w}.base_pose", "give base_pose or base_position + base_rpy")
        pose = reader.vector(tab, "base_pose", 7, w)
        if np.linalg.norm(pose[3:]) < 1e-12:
            raise reader.fail(f"{w}.base_pose", "quaternion (qx, qy, qz, qw) must not be zero")
    else:
        pos = reader.vector(tab, "base_position", 3, w) if "base_position" in tab else np.zeros(3)
        rpy = reader.angle_vector(tab, "base_rpy", 3, w, required=False)
        rot = pin.rpy.rpyToMatrix(*(rpy if rpy is not None else np.zeros(3)))
        quat = pin.Quaternion(rot).coeffs()  # x, y, z, w
        pose = np.concatenate([pos, quat])
    rates = reader.vector(tab, "joint_rates", robot.n_joints, w) if "joint_rates" in tab else None
    try:
        return robot.state(pose, joints, joint_rates=rates)
    except OvfPinError as exc:
        raise reader.fail(f"{w}.joints", str(exc)) from None


def _load_obstacles(
    reader: _Reader, doc: Mapping[str, Any], robot: FreeFloatingRobot
) -> tuple[Box, ...]:
    return _load_boxes(reader, doc.get("obstacles", []), "obstacles", robot.dim, "Γ")


def _load_boxes(reader: _Reader, raw: Any, where: str, dim: int, prefix: str) -> tuple[Box, ...]:
    """An array of box tables ``[[where]]``: planar (dim 2) or spatial (dim 3).

    Unnamed boxes are called ``prefix`` + their number (from 1).
    """
    if not isinstance(raw, list):
        raise reader.fail(where, f"must be an array of tables: [[{where}]]")
    boxes = []
    for i, tab in enumerate(raw):
        w = f"{where}[{i}]"
        if not isinstance(tab, dict):
            raise reader.fail(w, "must be a table")
        name = tab.get("name", f"{prefix}{i + 1}")
        if not isinstance(name, str):
            raise reader.fail(f"{w}.name", "must be a string")
        if dim == 2:
            reader.check_keys(tab, {"name", "center", "width", "height", "angle", "angle_deg"}, w)
            for key in ("center", "width", "height"):
                if key not in tab:
                    raise reader.fail(f"{w}.{key}", "missing")
            center = reader.vector(tab, "center", 2, w)
            width = reader.positive(tab, "width", w)
            height = reader.positive(tab, "height", w)
            boxes.append(Box.planar(center, width, height, reader.angle(tab, "angle", w), name))
        else:
            reader.check_keys(tab, {"name", "center", "size", "rpy", "rpy_deg"}, w)
            for key in ("center", "size"):
                if key not in tab:
                    raise reader.fail(f"{w}.{key}", "missing")
            center = reader.vector(tab, "center", 3, w)
            size = reader.vector(tab, "size", 3, w)
            if np.any(size <= 0.0):
                raise reader.fail(f"{w}.size", f"side lengths must be positive, got {size}")
            rpy = reader.angle_vector(tab, "rpy", 3, w, required=False)
            rot = pin.rpy.rpyToMatrix(*(rpy if rpy is not None else np.zeros(3)))
            boxes.append(Box.spatial(center, size, rot, name))
    return tuple(boxes)


def _load_grid(reader: _Reader, doc: Mapping[str, Any], dim: int) -> TargetGrid | None:
    if "grid" not in doc:
        return None
    tab = reader.table(doc, "grid")
    axes = ["x", "y", "z"][:dim]
    counts = {"n"} | {f"n{a}" for a in axes}
    reader.check_keys(tab, set(axes) | counts, "grid")
    lower, upper = [], []
    for a in axes:
        if a not in tab:
            raise reader.fail(f"grid.{a}", f"missing [min, max] range of {a} [m]")
        lo, hi = reader.vector(tab, a, 2, "grid")
        if hi <= lo:
            raise reader.fail(f"grid.{a}", f"max must exceed min, got [{lo}, {hi}]")
        lower.append(lo)
        upper.append(hi)
    shape = []
    for a in axes:
        key = f"n{a}" if f"n{a}" in tab else "n"
        if key not in tab:
            raise reader.fail("grid.n", "missing the number of points per axis (n or nx, ny)")
        value = tab[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise reader.fail(f"grid.{key}", f"must be a positive integer, got {value!r}")
        shape.append(value)
    return TargetGrid(np.array(lower), np.array(upper), tuple(shape))


def _load_planner_options(reader: _Reader, doc: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The ``[planner.<name>]`` tables (their names and options are checked by make_planner)."""
    if "planner" not in doc:
        return {}
    tab = reader.table(doc, "planner")
    out: dict[str, dict[str, Any]] = {}
    for name, opts in tab.items():
        if not isinstance(opts, dict):
            raise reader.fail(f"planner.{name}", "must be a table of option overrides")
        out[name] = dict(opts)
    return out


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (TOML).

    Args:
        path: A file path, or the name of a bundled scenario ("case1", "case2", "case3").

    Raises:
        ScenarioError: Naming the file and the key: unknown keys, wrong vector lengths,
            non-positive sizes, a missing URDF or frame, an initial state in collision or
            outside joint limits. (Planner options of ``[planner.*]`` are checked, in the same
            way, by :func:`~ovf_pin.planners.registry.make_planner`.)
    """
    file = resolve_scenario_path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc}", path=file) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"not UTF-8 text ({exc}); save the file as UTF-8", path=file) from None
    return _scenario_from_text(text, file)


def _scenario_from_text(text: str, file: Path, urdf_override: Path | None = None) -> Scenario:
    """Parse and validate scenario TOML ``text``; ``file`` names it in messages."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", path=file) from None
    except RecursionError:  # tomllib recurses per nested array or inline table
        raise ScenarioError(
            "not valid TOML for a scenario: arrays or tables nest too deeply", path=file
        ) from None
    reader = _Reader(file)
    reader.check_keys(doc, _TOP_KEYS, "")
    robot = _load_robot(reader, doc, urdf_override)
    initial = _load_initial(reader, doc, robot)
    obstacles = _load_obstacles(reader, doc, robot)
    safe_zone = 0.0
    if "safe_zone" in doc:
        safe_zone = reader.number(doc, "safe_zone", "")
        if safe_zone < 0.0:
            raise reader.fail("safe_zone", f"must be >= 0 [m], got {safe_zone}")
    target = None
    pose: dict[str, Any] = {}
    if "target" in doc:
        tab = reader.table(doc, "target")
        reader.check_keys(tab, _TARGET_KEYS[robot.dim], "target")
        if "default" in tab:
            target = reader.vector(tab, "default", robot.dim, "target")
        pose = _load_pose(reader, tab, robot.dim)
    grid = _load_grid(reader, doc, robot.dim)
    options = _load_planner_options(reader, doc)
    name = doc.get("name", file.stem)
    description = doc.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise reader.fail("name", "name and description must be strings")
    return Scenario(
        robot=robot,
        initial=initial,
        obstacles=obstacles,
        safe_zone=safe_zone,
        name=name,
        description=description,
        default_target=target,
        grid=grid,
        planner_options=options,
        path=file,
        **pose,
    )


#: Keys of ``[target]``: the point, the orientation (as the robot's dimension allows), the
#: tolerances.
_TARGET_KEYS = {
    2: {"default", "orientation", "orientation_deg", "position_tolerance",
        "orientation_tolerance", "orientation_tolerance_deg"},
    3: {"default", "orientation_rpy", "orientation_rpy_deg", "orientation_quat",
        "position_tolerance", "orientation_tolerance", "orientation_tolerance_deg"},
}  # fmt: skip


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


def _load_pose(reader: Any, tab: Mapping[str, Any], dim: int) -> dict[str, Any]:
    """The ``[target]`` orientation and tolerances, as :class:`Scenario` fields (SI, rad)."""
    from ovf_pin.orientation import rotation_from_quaternion

    given = [k for k in ("orientation", "orientation_deg", "orientation_rpy",
                         "orientation_rpy_deg", "orientation_quat") if k in tab]  # fmt: skip
    if len(given) > 1:
        raise reader.fail("target", f"give one of {given}, not several")
    out: dict[str, Any] = {}
    key = given[0] if given else None
    if key in ("orientation", "orientation_deg"):
        angle = reader.number(tab, key, "target")
        out["target_orientation"] = (math.radians(angle) if key.endswith("_deg") else angle,)
    elif key in ("orientation_rpy", "orientation_rpy_deg"):
        rpy = reader.vector(tab, key, 3, "target")
        if key.endswith("_deg"):
            rpy = np.radians(rpy)
        elif np.abs(rpy).max() > 2.0 * math.pi:
            raise reader.fail("target.orientation_rpy", "angles above 2π [rad]: did you mean "
                              "orientation_rpy_deg?")  # fmt: skip
        out["target_orientation"] = tuple(float(a) for a in rpy)
    elif key == "orientation_quat":
        quat = reader.vector(tab, key, 4, "target")
        try:
            rot = rotation_from_quaternion(quat)
        except OvfPinError as exc:
            raise reader.fail("target.orientation_quat", str(exc)) from None
        out["target_orientation"] = tuple(float(a) for a in pin.rpy.matrixToRpy(rot))
    try:
        if "position_tolerance" in tab:
            value = reader.number(tab, "position_tolerance", "target")
            out["position_tolerance"] = _tolerance("position_tolerance", value)
        for key in ("orientation_tolerance", "orientation_tolerance_deg"):
            if key in tab:
                value = reader.number(tab, key, "target")
                out["orientation_tolerance"] = _tolerance(
                    key, math.radians(value) if key.endswith("_deg") else value
                )
        if "target_orientation" in out:
            out["target_orientation"] = _orientation(dim, out["target_orientation"])
    except ScenarioError as exc:
        if exc.path is not None:  # the reader's own error, with its file and key
            raise
        raise reader.fail("target", str(exc)) from None
    return out


def urdf_mesh_files(robot: FreeFloatingRobot) -> list[MeshReference]:
    """The mesh files (collision and visual) of a robot's URDF, resolved as its loader does.

    Folders searched: the robot's ``package_dirs``, then the URDF's folder and its parents.
    A mounted robot's URDF is its arm's; a robot not loaded from a file has none.
    """
    path = Path(robot.urdf_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return []
    dirs = [*robot.package_dirs, *(str(d) for d in path.resolve().parents[:4])]
    return mesh_references(text, dirs)


def scenario_bundle(scenario: Scenario) -> dict[str, str]:
    """The scenario file, its URDF and the URDF's mesh files, to rebuild it on another machine.

    The meshes travel as base64 text (``"meshes"``: a JSON object, mesh ``filename`` as
    written -> file content), so a URDF with relative or ``package://`` mesh paths loads the
    same in a worker's folder. A scenario whose arm is mounted on a ``[satellite]`` carries
    its file's absolute path instead of a URDF text: its arm URDF and meshes must exist at the
    same paths on the workers (the same machine or a shared file system), or come from
    example-robot-data there.

    Raises:
        ScenarioError: If the scenario was not loaded from a file, or a mesh cannot be read.
    """
    if scenario.path is None:
        raise ScenarioError(
            "only scenarios loaded from a file can be shipped to workers; save it as TOML"
        )
    bundle = {
        "name": scenario.path.name,
        "scenario_text": scenario.path.read_text(encoding="utf-8"),
    }
    if scenario.robot.satellite is not None:
        bundle["scenario_path"] = str(scenario.path.resolve())
        bundle["description"] = json.dumps(scenario.robot.description, sort_keys=True)
        return bundle
    bundle["urdf_name"] = scenario.robot.urdf_path.name
    bundle["urdf_text"] = scenario.robot.urdf_path.read_text(encoding="utf-8")
    meshes = {}
    for ref in urdf_mesh_files(scenario.robot):
        if ref.path is None:  # not loaded here either (segments mode needs no mesh)
            continue
        try:
            meshes[ref.filename] = base64.b64encode(ref.path.read_bytes()).decode("ascii")
        except OSError as exc:
            raise ScenarioError(
                f"cannot read {ref.describe()}: {exc}", path=scenario.path
            ) from None
    bundle["meshes"] = json.dumps(meshes, sort_keys=True)
    return bundle


def scenario_from_bundle(bundle: Mapping[str, str], workdir: str | Path) -> Scenario:
    """Rebuild a scenario from :func:`scenario_bundle` output in ``workdir``.

    URDF-root scenarios travel as text: the URDF and its meshes are written to ``workdir``
    (the URDF's mesh paths rewritten to those copies); mounted ones are parsed from their
    text as if they stood at their original path.
    """
    if "scenario_path" in bundle:
        return _scenario_from_text(bundle["scenario_text"], Path(bundle["scenario_path"]))
    workdir = Path(workdir)
    text = bundle["urdf_text"]
    for i, (filename, data) in enumerate(sorted(json.loads(bundle.get("meshes", "{}")).items())):
        copy = workdir / "meshes" / str(i) / (Path(filename.split("://")[-1]).name or "mesh")
        copy.parent.mkdir(parents=True, exist_ok=True)
        copy.write_bytes(base64.b64decode(data))
        for quote in ('"', "'"):
            text = text.replace(f"filename={quote}{filename}{quote}", f'filename="{copy}"')
    urdf = workdir / bundle["urdf_name"]
    urdf.write_text(text, encoding="utf-8")
    return _scenario_from_text(bundle["scenario_text"], Path(bundle["name"]), urdf)


def bundled_scenario_path(name: str) -> Path:
    """Path of a bundled scenario file (one of :data:`BUNDLED_SCENARIOS`)."""
    if name not in BUNDLED_SCENARIOS:
        raise ScenarioError(
            f"no bundled scenario named {name!r}; bundled: {', '.join(BUNDLED_SCENARIOS)}"
        )
    # A source checkout (or editable install) has scenarios/ beside the package; an installed
    # wheel carries them as ovf_pin._data.scenarios.
    checkout = Path(__file__).resolve().parent.parent / "scenarios" / f"{name}.toml"
    if checkout.is_file():
        return checkout
    return Path(str(resources.files("ovf_pin._data.scenarios").joinpath(f"{name}.toml")))


def resolve_scenario_path(path: str | Path) -> Path:
    """Turn a path or a bundled scenario name into an existing file path."""
    p = Path(path)
    if p.is_file():
        return p.resolve()
    if str(path) in BUNDLED_SCENARIOS:
        return bundled_scenario_path(str(path))
    raise ScenarioError(
        f"scenario file not found: {p} (bundled scenarios: {', '.join(BUNDLED_SCENARIOS)})"
    )
