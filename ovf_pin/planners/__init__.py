"""Planners by name: a registry so that maps and the CLI stay planner-agnostic.

Adding a planner is one module with a :class:`~ovf_pin.planners.base.Planner` subclass and one
line in :data:`REGISTRY`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ovf_pin.errors import UnknownPlannerError
from ovf_pin.planners.apf import APFOptions, APFPlanner
from ovf_pin.planners.auto import AutoOptions, AutoPlanner
from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
from ovf_pin.planners.ompl_control import OMPLControlOptions, OMPLControlPlanner
from ovf_pin.planners.ovf import OVFOptions, OVFPlanner
from ovf_pin.planners.rrt import RRTOptions, RRTPlanner, RRTTree

#: Planner classes by registry name.
REGISTRY: dict[str, type[Planner]] = {
    OVFPlanner.name: OVFPlanner,
    APFPlanner.name: APFPlanner,
    RRTPlanner.name: RRTPlanner,
    AutoPlanner.name: AutoPlanner,
    OMPLControlPlanner.name: OMPLControlPlanner,  # needs the [ompl] extra when built
}


def available_planners() -> list[str]:
    """Names of the registered planners."""
    return sorted(REGISTRY)


def get_planner(name: str) -> type[Planner]:
    """The planner class registered as ``name``."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise UnknownPlannerError(
            f"no planner named {name!r}; available: {', '.join(available_planners())}"
        ) from None


def make_planner(name: str, scenario: Any, **overrides: Any) -> Planner:
    """Build the planner ``name`` for a scenario, with option overrides."""
    return get_planner(name)(scenario, **overrides)


def validate_options(name: str, options: Mapping[str, Any]) -> None:
    """Raise if ``options`` are not valid overrides for planner ``name``."""
    get_planner(name).Options.from_mapping(options)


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
    "get_planner",
    "make_planner",
    "validate_options",
]
