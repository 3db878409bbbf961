"""ovf_pin: collision-free trajectory planning for manipulators on free-floating satellites.

The obstacle vector field (OVF) method of T. Rybus (2022), with the artificial potential field
(APF) and rapidly exploring random tree (RRT) planners it is compared against, on a Pinocchio
multibody model and Coal distance queries.

The names below are imported from their modules on first use (``ovf_pin.load_scenario``,
``from ovf_pin import Trajectory``), so ``import ovf_pin`` and the command line's ``--help``
load neither Pinocchio nor numba until something needs them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ovf_pin import _jit_cache

_jit_cache.ensure_fresh()  # numba's cache entries must come from these sources (_jit_cache)

from ovf_pin._lazy import lazy_attributes  # noqa: E402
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

#: Module -> the public names it defines, imported on first access.
_LAZY = {
    "ovf_pin.geometry": ("CollisionChecker", "Proximity"),
    "ovf_pin.model": (
        "BaseType",
        "FreeFloatingRobot",
        "Kinematics",
        "LinkPoint",
        "Momentum",
        "State",
    ),
    "ovf_pin.obstacles": ("Box",),
    "ovf_pin.planners.base": ("PlanResult", "Status"),
    "ovf_pin.planners.registry": ("available_planners", "make_planner"),
    "ovf_pin.scenario": ("Scenario", "TargetGrid", "load_scenario"),
    "ovf_pin.trajectory": ("Trajectory",),
}


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals(), submodules=True)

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
