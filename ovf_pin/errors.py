"""The exception tree of ovf_pin.

Every error the library raises on purpose derives from :class:`OvfPinError`, so a caller can
catch all of them at once. Messages say what was wrong and how to fix the input.

"No path found" is not an error: planners return a result with a failure status.
"""

from __future__ import annotations


class OvfPinError(Exception):
    """Base class of all ovf_pin errors."""


class ModelError(OvfPinError):
    """The robot model cannot be built or used (malformed URDF, unknown frame, bad joint).

    Attributes:
        key: The scenario-file key of the input at fault (e.g. ``"robot.locked_joints"``),
            when the error is about one; the scenario loader reports it.
    """

    def __init__(self, message: str, *, key: str | None = None):
        super().__init__(message)
        self.key = key


class ConfigurationError(OvfPinError):
    """A state, configuration or vector has the wrong shape, is not finite or is out of range."""


class GeometryError(OvfPinError):
    """An obstacle or geometric query is ill-defined (non-positive size, bad rotation, NaN)."""


class ScenarioError(OvfPinError):
    """A scenario file is invalid. The message names the file and the offending key."""

    def __init__(self, message: str, *, path: object = None, key: str | None = None):
        where = []
        if path is not None:
            where.append(str(path))
        if key is not None:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.path = path
        self.key = key


class PlanningInputError(OvfPinError):
    """A planner was called with invalid input (target of wrong length, NaN, bad options)."""


class UnknownPlannerError(OvfPinError, KeyError):
    """No planner is registered under the requested name."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class TrajectoryError(OvfPinError):
    """A trajectory file is malformed or belongs to another robot."""


class MissingDependencyError(OvfPinError, ImportError):
    """An optional dependency is not installed; the message says which extra to install."""
