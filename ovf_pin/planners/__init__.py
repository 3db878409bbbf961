"""The planners: OVF, APF, RRT, auto and OMPL's control planners, their options and results.

The registry (:mod:`ovf_pin.planners.registry`) keeps maps and the CLI planner-agnostic. The
planner classes and result types below are imported from their modules when first used, so
importing this package (for ``available_planners()``) does not import numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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

#: Public name -> the module that defines it, imported on first access.
_LAZY = {
    "APFOptions": "ovf_pin.planners.apf",
    "APFPlanner": "ovf_pin.planners.apf",
    "AutoOptions": "ovf_pin.planners.auto",
    "AutoPlanner": "ovf_pin.planners.auto",
    "Attempt": "ovf_pin.planners.base",
    "Planner": "ovf_pin.planners.base",
    "PlannerOptions": "ovf_pin.planners.base",
    "PlanResult": "ovf_pin.planners.base",
    "Status": "ovf_pin.planners.base",
    "OMPLControlOptions": "ovf_pin.planners.ompl_control",
    "OMPLControlPlanner": "ovf_pin.planners.ompl_control",
    "OVFOptions": "ovf_pin.planners.ovf",
    "OVFPlanner": "ovf_pin.planners.ovf",
    "RRTOptions": "ovf_pin.planners.rrt",
    "RRTPlanner": "ovf_pin.planners.rrt",
    "RRTTree": "ovf_pin.planners.rrt",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
