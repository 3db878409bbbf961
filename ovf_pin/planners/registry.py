"""Planners by name: the registry that maps, the CLI and the scenario files look planners up in.

A planner's module is imported when the planner is first looked up, not when the registry is:
the names (``available_planners()``, the CLI's ``--method`` choices) cost no numba import.
Adding a planner is one module with a :class:`~ovf_pin.planners.base.Planner` subclass and one
line in :data:`REGISTRY`.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Iterator, Mapping, MutableMapping
from typing import TYPE_CHECKING, Any

from ovf_pin.errors import OvfPinError, PlanningInputError, ScenarioError, UnknownPlannerError

if TYPE_CHECKING:
    from ovf_pin.planners.base import Planner

__all__ = [
    "ATTITUDE_OPTIONS",
    "REGISTRY",
    "attitude_overrides",
    "available_planners",
    "check_scenario_options",
    "get_planner",
    "make_planner",
    "validate_options",
]


class _Registry(MutableMapping[str, "type[Planner]"]):
    """Planner classes by registry name; a ``"module:class"`` entry is imported when looked up."""

    def __init__(self, entries: Mapping[str, str | type[Planner]]):
        self._entries: dict[str, str | type[Planner]] = dict(entries)

    def __getitem__(self, name: str) -> type[Planner]:
        entry = self._entries[name]
        if isinstance(entry, str):
            module, _, attr = entry.partition(":")
            entry = getattr(importlib.import_module(module), attr)
            self._entries[name] = entry
        return entry

    def __setitem__(self, name: str, planner: type[Planner]) -> None:
        self._entries[name] = planner

    def __delitem__(self, name: str) -> None:
        del self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)


#: Planner classes by registry name. A built-in entry is ``"module:class"``, imported on first
#: lookup; a class may be registered as it is (``REGISTRY["mine"] = MyPlanner``).
REGISTRY: MutableMapping[str, type[Planner]] = _Registry(
    {
        "ovf": "ovf_pin.planners.ovf:OVFPlanner",
        "apf": "ovf_pin.planners.apf:APFPlanner",
        "rrt": "ovf_pin.planners.rrt:RRTPlanner",
        "auto": "ovf_pin.planners.auto:AutoPlanner",
        "shooting": "ovf_pin.planners.shooting:ShootingPlanner",
        "rrt_ovf": "ovf_pin.planners.rrt_ovf:OVFSteeredRRTPlanner",
        # needs the [ompl] extra when built
        "ompl_control": "ovf_pin.planners.ompl_control:OMPLControlPlanner",
    }
)


#: The options of the satellite attitude modes (:mod:`~ovf_pin.planners._attitude`).
ATTITUDE_OPTIONS = (
    "attitude",
    "attitude_limit_deg",
    "final_attitude_rpy_deg",
    "attitude_tolerance_deg",
    "attitude_gain",
    "attitude_rate",
    "attitude_damping",
)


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


def validate_options(name: str, options: Mapping[str, Any]) -> None:
    """Raise if ``options`` are not valid overrides for planner ``name``."""
    attitude_overrides(name, options)  # a clear message for an attitude mode it lacks
    get_planner(name).Options.from_mapping(options)


def attitude_overrides(name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` for planner ``name``, checked for attitude modes it cannot honour.

    A planner without an ``attitude`` option (RRT, OMPL: the satellite turns as the path
    makes it) takes ``attitude = "free"``, which is dropped here.

    Raises:
        PlanningInputError: Another attitude mode, or another attitude option, for such a
            planner; the message names the planners that honour the mode.
    """
    planner = get_planner(name)
    given = [key for key in ATTITUDE_OPTIONS if key in options]
    if not given or "attitude" in _fields(planner):
        return dict(options)
    mode = options.get("attitude", "free")
    if given == ["attitude"] and mode == "free":
        return {k: v for k, v in options.items() if k != "attitude"}
    if mode == "free":
        raise PlanningInputError(
            f"planner {name!r} has no attitude options (it leaves the satellite free); "
            f"drop {', '.join(k for k in given if k != 'attitude')}"
        )
    honour = [other for other in available_planners() if mode in _modes(other)]
    where = f"plan it with {', '.join(honour)}" if honour else "no registered planner does"
    raise PlanningInputError(
        f"planner {name!r} does not control the satellite's attitude (it turns as the path "
        f"makes it: attitude 'free' only); attitude = {mode!r}: {where}"
    )


def _modes(name: str) -> tuple[str, ...]:
    """The attitude modes planner ``name`` honours; none if its module does not import.

    A planner with an ``attitude`` option that leaves :attr:`Planner.attitude_modes` at the
    base class's ``("free",)`` honours the modes its options accept.
    """
    try:
        planner = get_planner(name)
    except (OvfPinError, ImportError):  # a planner whose module needs a missing extra
        return ()
    declared = tuple(planner.attitude_modes)
    if declared != ("free",) or "attitude" not in _fields(planner):
        return declared
    accepted = []
    # planners._attitude.ATTITUDE_MODES, spelled out: the registry loads without numba
    for mode in ("free", "minimize", "hold", "target"):
        try:
            planner.Options.from_mapping({"attitude": mode})
        except OvfPinError:
            continue
        accepted.append(mode)
    return tuple(accepted)


def _fields(planner: type[Planner]) -> set[str]:
    """The option names of a planner."""
    return {f.name for f in dataclasses.fields(planner.Options)}


def check_scenario_options(scenario: Any) -> None:
    """Check a scenario's ``[planner.*]`` tables: known planner names and valid options.

    Raises:
        ScenarioError: Naming the scenario's file and the key ``planner.<name>``: an unknown
            planner (the message lists the available ones) or an option it does not have or of
            the wrong type.
    """
    for name, options in getattr(scenario, "planner_options", {}).items():
        try:
            validate_options(name, options)
        except OvfPinError as exc:
            raise ScenarioError(str(exc), path=scenario.path, key=f"planner.{name}") from None


def make_planner(name: str, scenario: Any, **overrides: Any) -> Planner:
    """Build the planner ``name`` for a scenario, with option overrides.

    The scenario's ``[planner.*]`` tables are checked before the planner is built
    (:func:`check_scenario_options`), so an error in the file names the file and the key,
    whichever planner is made.
    """
    planner = get_planner(name)
    check_scenario_options(scenario)
    return planner(scenario, **attitude_overrides(name, overrides))
