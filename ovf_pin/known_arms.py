"""The robot arms shipped by ``example-robot-data``, found by name (``arm = "ur5"``).

Their share folder is located through the installed distribution's files, never a fixed path.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ovf_pin.errors import MissingDependencyError, ModelError

__all__ = ["KNOWN_ARMS", "ArmSpec", "example_robot_data_dir", "find_arm"]


@dataclass(frozen=True)
class ArmSpec:
    """A robot arm shipped by ``example-robot-data``.

    Attributes:
        urdf: URDF path inside the package's ``robots`` folder.
        srdf: SRDF path there (disabled self-collision pairs), or ``None``.
        ee_frame: The default end-effector frame.
        locked_joints: Joints off the chain to the end effector, with the values they are
            locked at [rad] or [m] by default (e.g. gripper fingers).
    """

    urdf: str
    srdf: str | None
    ee_frame: str
    locked_joints: Mapping[str, float] = field(default_factory=dict)


#: Arms found by name (``arm = "ur5"`` in a scenario file).
KNOWN_ARMS: dict[str, ArmSpec] = {
    "ur5": ArmSpec("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", "tool0"),
    "panda": ArmSpec(
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        "panda_hand_tcp",
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    ),
    "kinova": ArmSpec(
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",
        "j2s6s200_end_effector",
    ),
    "xarm7": ArmSpec(
        "xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", "link_eef"
    ),
}


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed ``example-robot-data`` package.

    Raises:
        MissingDependencyError: If the package is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise MissingDependencyError(
            "the robots shipped by example-robot-data ("
            + ", ".join(sorted(KNOWN_ARMS))
            + ') need that package: pip install "ovf-pin[all]" (or example-robot-data)'
        ) from None
    for f in dist.files or []:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            if i > 0 and parts[i - 1] == "example-robot-data":
                return Path(str(dist.locate_file(Path(*parts[: i + 1])))).resolve()
    raise MissingDependencyError(
        "example-robot-data is installed but its robots folder was not found in its files"
    )


def find_arm(name: str) -> tuple[Path, Path | None, ArmSpec, Path]:
    """Locate a known arm: (URDF path, SRDF path or None, spec, package dir for meshes).

    Raises:
        ModelError: Unknown name (the message lists the known ones).
        MissingDependencyError: example-robot-data is not installed.
    """
    key = str(name).lower()
    if key not in KNOWN_ARMS:
        raise ModelError(
            f"no known arm named {name!r}; known arms (from example-robot-data): "
            + ", ".join(sorted(KNOWN_ARMS))
            + ". Give arm_urdf = 'path/arm.urdf' for another one"
        )
    spec = KNOWN_ARMS[key]
    robots = example_robot_data_dir()
    urdf = robots / spec.urdf
    srdf = robots / spec.srdf if spec.srdf else None
    if not urdf.is_file():
        raise MissingDependencyError(
            f"example-robot-data has no {spec.urdf} (looked in {robots}); upgrade it"
        )
    # package://example-robot-data/robots/... resolves against the share folder.
    return urdf, (srdf if srdf is not None and srdf.is_file() else None), spec, robots.parent.parent
