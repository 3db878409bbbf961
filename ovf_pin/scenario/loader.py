"""The scenario file loader: a TOML file's tables, checked key by key, into a Scenario."""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import OvfPinError, ScenarioError
from ovf_pin.known_arms import KNOWN_ARMS
from ovf_pin.model import BaseType, FreeFloatingRobot, State
from ovf_pin.mounting import mount_arm
from ovf_pin.obstacles import Box
from ovf_pin.satellite import Satellite
from ovf_pin.scenario.files import resolve_scenario_path
from ovf_pin.scenario.grid import TargetGrid
from ovf_pin.scenario.problem import Scenario, _orientation, _tolerance
from ovf_pin.scenario.reader import _Reader, _resolve

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["load_scenario"]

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
