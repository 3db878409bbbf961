"""ovf_pin: collision-free trajectory planning for manipulators on free-floating satellites.

The obstacle vector field (OVF) method of T. Rybus (2022), with the artificial potential field
(APF) and rapidly exploring random tree (RRT) planners it is compared against, on a Pinocchio
multibody model and Coal distance queries.
"""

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
from ovf_pin.geometry import CollisionChecker, Proximity  # noqa: E402
from ovf_pin.model import BaseType, FreeFloatingRobot, Kinematics, LinkPoint, Momentum, State  # noqa: E402
from ovf_pin.obstacles import Box  # noqa: E402
from ovf_pin.planners import PlanResult, Status, available_planners, make_planner  # noqa: E402
from ovf_pin.scenario import Scenario, TargetGrid, load_scenario  # noqa: E402
from ovf_pin.trajectory import Trajectory  # noqa: E402

__version__ = "0.2.0"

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
