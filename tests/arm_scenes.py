"""Scenes for every serial arm of example-robot-data, written as a user writes them.

Each scene is a scenario file (TOML) in a folder of the caller's: the arm's URDF by path (not
by a name ovf_pin knows), its end-effector frame and locked gripper joints as read from the
URDF, mounted on the +z face of a satellite whose mass suits the arm, one box near the path,
and a target that the arm reaches by a short joint motion. The initial joints and the target
come from a seeded search (:func:`arm_scene`), so the scenes do not depend on tuned numbers.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ArmCase:
    """An arm of example-robot-data as a user names it.

    Attributes:
        urdf: Path under the package's ``robots`` folder.
        ee_frame: End-effector frame (a link of the URDF).
        locked: Joints off the chain to ``ee_frame`` (grippers) with their values [rad] or [m].
        mass: Satellite mass [kg].
        side: Satellite cube side [m].
        collision: The scenario's ``collision`` key (``"segments"`` for a URDF without
            collision geometry).
    """

    urdf: str
    ee_frame: str
    locked: dict[str, float]
    mass: float
    side: float
    collision: str = "urdf"


#: Every arm of example-robot-data with a serial chain to an end-effector frame (the double
#: pendulum's URDF gives its joints the range [0, 0]: it cannot move, so it is not one).
ARM_CASES: dict[str, ArmCase] = {
    "ur3": ArmCase("ur_description/urdf/ur3_robot.urdf", "tool0", {}, 60.0, 0.6),
    "ur5": ArmCase("ur_description/urdf/ur5_robot.urdf", "tool0", {}, 150.0, 0.8),
    "ur10": ArmCase("ur_description/urdf/ur10_robot.urdf", "tool0", {}, 500.0, 1.2),
    "z1": ArmCase("z1_description/urdf/z1.urdf", "gripperStator", {"jointGripper": 0.0}, 50.0, 0.6),
    "so100": ArmCase("so_arm_description/urdf/so100.urdf", "gripper", {"gripper": 0.0}, 8.0, 0.3),
    "so101": ArmCase(
        "so_arm_description/urdf/so101.urdf", "gripper_frame_link", {"gripper": 0.0}, 8.0, 0.3
    ),
    "kinova": ArmCase(
        "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", {}, 100.0, 0.8
    ),
    "xarm7": ArmCase("xarm_description/urdf/xarm7.urdf", "link_eef", {}, 200.0, 0.8),
    "asr_twodof": ArmCase(
        "asr_twodof_description/urdf/TwoDofs.urdf", "Tip", {}, 20.0, 0.4, "segments"
    ),
    "finger_edu": ArmCase(
        "finger_edu_description/robots/finger_edu.urdf", "finger_tip_link", {}, 10.0, 0.3
    ),
    "panda": ArmCase(
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        150.0,
        0.8,
    ),
}


def share_dir() -> Path:
    """``share/`` of example-robot-data (``package://example-robot-data/...`` resolves there)."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        p = Path(str(f))
        if p.name == "package.xml" and p.parent.name == "example-robot-data":
            return Path(str(dist.locate_file(p))).resolve().parent.parent
    raise FileNotFoundError("example-robot-data has no share/example-robot-data/package.xml")


def scenario_text(
    case: ArmCase,
    joints: np.ndarray,
    target: np.ndarray,
    boxes: list[tuple[np.ndarray, np.ndarray]],
    *,
    name: str | None = None,
    mass: float | None = None,
    side: float | None = None,
    mount_xyz: tuple[float, float, float] | None = None,
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> str:
    """The scenario file of an arm scene (TOML), with absolute paths.

    The satellite's mass [kg] and side [m] are the case's unless given; the mount is the
    centre of its +z face unless ``mount_xyz`` [m] (satellite frame) is given.
    """
    share = share_dir()
    urdf = share / "example-robot-data" / "robots" / case.urdf
    mass = case.mass if mass is None else mass
    side = case.side if side is None else side
    mount = (0.0, 0.0, side / 2) if mount_xyz is None else mount_xyz
    locks = ", ".join(f"{k} = {v!r}" for k, v in case.locked.items())
    lines = [
        f'name = "{name or Path(case.urdf).stem + "_scene"}"',
        "safe_zone = 0.02",
        "[satellite]",
        f"mass = {float(mass)!r}",
        f"size = [{float(side)!r}, {float(side)!r}, {float(side)!r}]",
        "[robot]",
        f'arm_urdf = "{urdf.as_posix()}"',
        f'package_dirs = ["{share.as_posix()}"]',
        f"mount_xyz = {[float(x) for x in mount]!r}",
        f"mount_rpy_deg = {[float(x) for x in mount_rpy_deg]!r}",
        f'collision = "{case.collision}"',
        'base = "free_flyer"',
        f'ee_frame = "{case.ee_frame}"',
        f"locked_joints = {{ {locks} }}",
        "[initial]",
        "base_position = [0.0, 0.0, 0.0]",
        "base_rpy = [0.0, 0.0, 0.0]",
        f"joints = {[float(x) for x in joints]!r}",
    ]
    for k, (center, size) in enumerate(boxes):
        lines += [
            "[[obstacles]]",
            f'name = "box{k}"',
            f"center = {[float(x) for x in center]!r}",
            f"size = {[float(x) for x in size]!r}",
        ]
    lines += ["[target]", f"default = {[float(x) for x in target]!r}"]
    return "\n".join(lines) + "\n"


def joint_draws(
    robot: Any,
    rng: np.random.Generator,
    normal: np.ndarray,
    face: float,
    tries: int,
    step_norm: Callable[[], float],
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Seeded start and goal joints of a scene: (θ0, θ1, P_ee(θ0), P_ee(θ1)), at most ``tries``.

    θ0 is drawn within the middle 70 % of each joint's range (unbounded joints: [-π, π]),
    θ1 = θ0 + a step of norm ``step_norm()`` [rad] in a random direction; both within the
    limits, free of collisions (the satellite at the origin) and with the end effector more
    than 5 cm beyond the mount face (``normal`` · P_ee > ``face`` + 0.05 m).
    """
    from ovf_pin.geometry import CollisionChecker

    checker = CollisionChecker(robot, [], 0.0)
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    base = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]

    def ee_if_valid(theta: np.ndarray) -> np.ndarray | None:
        if not np.all((theta > lo) & (theta < hi)):
            return None
        q = robot.configuration(base, theta)
        ee = robot.ee_position(q)
        if float(ee @ normal) <= face + 0.05 or checker.colliding_objects(q):
            return None
        return ee

    for _ in range(tries):
        theta0 = lo + (hi - lo) * (0.15 + 0.7 * rng.random(robot.n_joints))
        ee0 = ee_if_valid(theta0)
        if ee0 is None:
            continue
        step = rng.normal(size=robot.n_joints)
        theta1 = theta0 + step_norm() * step / np.linalg.norm(step)
        ee1 = ee_if_valid(theta1)
        if ee1 is not None:
            yield theta0, theta1, ee0, ee1


def arm_scene(name: str, folder: Path, seed: int = 0) -> Path:
    """Write the scene of arm ``name`` into ``folder``; returns the scenario file.

    The initial joints are the first seeded draw, within the middle 70 % of each joint's
    range, that is free of collisions and puts the end effector 5 cm or more above the mount
    face; the target is the end effector after a joint step of norm 0.4 rad from there, and a
    0.05 m cube sits 0.12 m beside the middle of the straight line to the target.
    """
    from ovf_pin import FreeFloatingRobot, load_scenario
    from ovf_pin.errors import ScenarioError
    from ovf_pin.mounting import Satellite

    case = ARM_CASES[name]
    share = share_dir()
    robot = FreeFloatingRobot.mounted(
        str(share / "example-robot-data" / "robots" / case.urdf),
        satellite=Satellite(case.mass, (case.side,) * 3),
        mount_xyz=(0.0, 0.0, case.side / 2),
        base="free_flyer",
        ee_frame=case.ee_frame,
        locked_joints=case.locked,
        package_dirs=[str(share)],
        collision=case.collision,
    )
    rng = np.random.default_rng(seed)
    path = folder / f"{name}.toml"
    draws = joint_draws(robot, rng, np.array([0.0, 0.0, 1.0]), case.side / 2, 2000, lambda: 0.4)
    for theta0, _, ee0, target in draws:
        side = np.cross(target - ee0, [0.0, 0.0, 1.0])
        side = side / (np.linalg.norm(side) or 1.0)
        box = (0.5 * (ee0 + target) + 0.12 * side, np.full(3, 0.05))
        path.write_text(scenario_text(case, theta0, target, [box]), encoding="utf-8")
        try:
            load_scenario(path)  # the box may touch the arm at the start: draw again
        except ScenarioError:
            continue
        return path
    raise RuntimeError(f"no scene found for {name}")  # pragma: no cover - seeded
