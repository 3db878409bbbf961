"""Upper bounds on option values that size arrays, checked before anything is allocated.

A typo such as ``--set k_step=1e30`` or ``--vertices 10000000000`` would otherwise end in a
MemoryError (or a machine that swaps) deep inside a planner.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ovf_pin.errors import PlanningInputError

__all__ = ["OPTION_LIMITS", "check_option_sizes"]

#: Largest allowed value of options that size arrays: (limit, what one unit costs).
OPTION_LIMITS: dict[str, tuple[int, str]] = {
    "k_step": (1_000_000, "one stored state per step"),
    "vertices": (10_000_000, "about 300 bytes per vertex"),
    "max_samples": (1_000_000_000, "one sample per iteration"),
}


def check_option_sizes(options: Mapping[str, Any]) -> None:
    """Raise :class:`PlanningInputError` if an array-sizing option exceeds its limit."""
    for name, (limit, cost) in OPTION_LIMITS.items():
        value = options.get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > limit:
            raise PlanningInputError(
                f"option {name} = {value:g} exceeds the limit of {limit:,} ({cost}); "
                "use a smaller value"
            )
