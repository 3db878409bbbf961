"""What the OMPL planners share: their run options, the lazy import, seeding, joint bounds.

OMPL (``pip install "ovf-pin[ompl]"``) is an optional dependency: nothing here imports it at
module load, so ovf_pin works without it, and building an OMPL planner without it raises
:class:`~ovf_pin.errors.PlanningInputError` with the install command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ovf_pin.errors import MissingDependencyError, PlanningInputError

__all__ = ["OMPLRunOptions", "import_ompl", "joint_sampling_bounds", "seed_ompl", "state_values"]

#: The install command in every "OMPL is missing" message.
INSTALL = 'pip install "ovf-pin[ompl]"'


@dataclass(frozen=True)
class OMPLRunOptions:
    """The options of every OMPL run: its time, seed, checking step and accepted error.

    Attributes:
        time_limit: OMPL's solve time [s].
        seed: Seed of OMPL's RNG (:func:`seed_ompl`).
        resolution: Largest joint-space length of a checked motion sub-step [rad] (OMPL's
            motion checks and the zero-momentum propagation of the base).
        tolerance: End-effector error accepted at the target [m] (OVF's ε).
    """

    time_limit: float = 5.0
    seed: int = 0
    resolution: float = 0.025
    tolerance: float = 0.002


def import_ompl() -> tuple[ModuleType, ModuleType, ModuleType, ModuleType]:
    """OMPL's ``base``, ``geometric``, ``control`` and ``util`` modules.

    Raises:
        MissingDependencyError: OMPL's Python bindings are not installed.
    """
    try:
        from ompl import base, control, geometric, util
    except ImportError as exc:
        raise MissingDependencyError(
            f"the OMPL planners need OMPL's Python bindings: {INSTALL} ({exc})"
        ) from None
    return base, geometric, control, util


def seed_ompl(util: ModuleType, seed: int) -> None:
    """Seed OMPL's process-wide RNG and keep its log to errors.

    OMPL draws the seed of every RNG it creates (planners, samplers) from one generator; with
    that generator seeded before the planner is built, a search that stops at its first
    solution repeats. OMPL ignores seed 0, so ``seed + 1`` is used. OMPL reports an error
    when the seed is set after its first RNG was created; that reseeds all the same, so the
    log is kept quiet.
    """
    util.setLogLevel(util.LOG_NONE)
    util.RNG.setSeed(int(seed) + 1)


def joint_sampling_bounds(robot: Any, joints0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint-space bounds (n,), (n,) [rad]: the URDF limits, ±π about ``joints0`` if unbounded.

    Raises:
        PlanningInputError: A joint with exactly one infinite limit.
    """
    lo, hi = robot.lower_limits, robot.upper_limits
    half = np.isfinite(lo) != np.isfinite(hi)
    if np.any(half):
        names = [robot.joint_names[k] for k in np.flatnonzero(half)]
        raise PlanningInputError(
            f"OMPL samples the joint space within the joint limits; joint(s) {names} have one "
            "infinite limit: give both or neither"
        )
    free = ~np.isfinite(lo)
    return np.where(free, joints0 - math.pi, lo), np.where(free, joints0 + math.pi, hi)


def state_values(state: Any, size: int) -> np.ndarray:
    """The ``size`` values of a ``RealVectorStateSpace`` state (or control) as an array."""
    return np.fromiter((state[i] for i in range(size)), float, size)
