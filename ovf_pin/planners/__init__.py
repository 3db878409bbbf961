"""The planners: OVF, APF, RRT, auto and OMPL's control planners, their options and results.

The registry (:mod:`ovf_pin.planners.registry`) keeps maps and the CLI planner-agnostic. The
planner classes and result types below are imported from their modules when first used, so
importing this package (for ``available_planners()``) does not import numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ovf_pin._lazy import lazy_attributes
from ovf_pin.planners.registry import (
    REGISTRY,
    available_planners,
    check_scenario_options,
    get_planner,
    make_planner,
    validate_options,
)

if TYPE_CHECKING:
    from ovf_pin.planners.apf import APFOptions, APFPlanner
    from ovf_pin.planners.auto import AutoOptions, AutoPlanner
    from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
    from ovf_pin.planners.ompl_control import OMPLControlOptions, OMPLControlPlanner
    from ovf_pin.planners.ovf import OVFOptions, OVFPlanner
    from ovf_pin.planners.rrt import RRTOptions, RRTPlanner, RRTTree

#: Module -> the public names it defines, imported on first access.
_LAZY = {
    "ovf_pin.planners.apf": ("APFOptions", "APFPlanner"),
    "ovf_pin.planners.auto": ("AutoOptions", "AutoPlanner"),
    "ovf_pin.planners.base": ("Attempt", "Planner", "PlannerOptions", "PlanResult", "Status"),
    "ovf_pin.planners.ompl_control": ("OMPLControlOptions", "OMPLControlPlanner"),
    "ovf_pin.planners.ovf": ("OVFOptions", "OVFPlanner"),
    "ovf_pin.planners.rrt": ("RRTOptions", "RRTPlanner", "RRTTree"),
}


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals(), submodules=False)

__all__ = [
    "REGISTRY",
    "APFOptions",
    "APFPlanner",
    "Attempt",
    "AutoOptions",
    "AutoPlanner",
    "OMPLControlOptions",
    "OMPLControlPlanner",
    "OVFOptions",
    "OVFPlanner",
    "PlanResult",
    "Planner",
    "PlannerOptions",
    "RRTOptions",
    "RRTPlanner",
    "RRTTree",
    "Status",
    "available_planners",
    "check_scenario_options",
    "get_planner",
    "make_planner",
    "validate_options",
]
