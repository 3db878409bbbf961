"""ovf_pin: collision-free trajectory planning for manipulators on free-floating satellites.

The obstacle vector field (OVF) method of T. Rybus (2022), with the artificial potential field
(APF) and rapidly exploring random tree (RRT) planners it is compared against, on a Pinocchio
multibody model and Coal distance queries.

The names below are imported from their modules on first use (``ovf_pin.load_scenario``,
``from ovf_pin import Trajectory``), so ``import ovf_pin`` and the command line's ``--help``
load neither Pinocchio nor numba until something needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ovf_pin import _jit_cache

_jit_cache.ensure_fresh()  # numba's cache entries must come from these sources (_jit_cache)

from ovf_pin.errors import (  # noqa: E402
    ConfigurationError,
    GeometryError,
    MissingDependencyError,
    ModelError,
    OvfPinError,
    PlanningInputError,
    ScenarioError,
    TrajectoryError,
    UnknownPlannerError,
)

if TYPE_CHECKING:
    from ovf_pin.geometry import CollisionChecker, Proximity
    from ovf_pin.model import BaseType, FreeFloatingRobot, Kinematics, LinkPoint, Momentum, State
    from ovf_pin.obstacles import Box
    from ovf_pin.planners import PlanResult, Status, available_planners, make_planner
    from ovf_pin.scenario import Scenario, TargetGrid, load_scenario
    from ovf_pin.trajectory import Trajectory

__version__ = "0.2.0"

#: Public name -> the module that defines it, imported on first access.
_LAZY = {
    "CollisionChecker": "ovf_pin.geometry",
    "Proximity": "ovf_pin.geometry",
    "BaseType": "ovf_pin.model",
    "FreeFloatingRobot": "ovf_pin.model",
    "Kinematics": "ovf_pin.model",
    "LinkPoint": "ovf_pin.model",
    "Momentum": "ovf_pin.model",
    "State": "ovf_pin.model",
    "Box": "ovf_pin.obstacles",
    "PlanResult": "ovf_pin.planners.base",
    "Status": "ovf_pin.planners.base",
    "available_planners": "ovf_pin.planners.registry",
    "make_planner": "ovf_pin.planners.registry",
    "Scenario": "ovf_pin.scenario",
    "TargetGrid": "ovf_pin.scenario",
    "load_scenario": "ovf_pin.scenario",
    "Trajectory": "ovf_pin.trajectory",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if not name.startswith("__"):  # a submodule as an attribute after ``import ovf_pin``
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "BaseType",
    "Box",
    "CollisionChecker",
    "ConfigurationError",
    "FreeFloatingRobot",
    "GeometryError",
    "Kinematics",
    "LinkPoint",
    "MissingDependencyError",
    "ModelError",
    "Momentum",
    "OvfPinError",
    "PlanResult",
    "PlanningInputError",
    "Proximity",
    "Scenario",
    "ScenarioError",
    "State",
    "Status",
    "TargetGrid",
    "Trajectory",
    "TrajectoryError",
    "UnknownPlannerError",
    "__version__",
    "available_planners",
    "load_scenario",
    "make_planner",
]
