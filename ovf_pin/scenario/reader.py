"""Typed access to a scenario file's TOML tables, naming the file and key in every error."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin.errors import ScenarioError


class _Reader:
    """Typed access to a TOML table that names the file and key in every error."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, path=self.path, key=key)

    def table(self, parent: Mapping[str, Any], key: str, prefix: str = "") -> dict[str, Any]:
        full = prefix + key
        value = parent.get(key)
        if not isinstance(value, dict):
            raise self.fail(full, f"missing table [{full}]" if value is None else "must be a table")
        return value

    def check_keys(self, table: Mapping[str, Any], allowed: set[str], where: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise self.fail(
                self.key(where, unknown[0]),
                f"unknown key(s) {unknown}; allowed keys here: {sorted(allowed)}",
            )

    @staticmethod
    def key(where: str, key: str) -> str:
        return f"{where}.{key}" if where else key

    def number(self, table: Mapping[str, Any], key: str, where: str) -> float:
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(self.key(where, key), f"must be a number, got {value!r}")
        if not np.isfinite(value):
            raise self.fail(self.key(where, key), f"must be finite, got {value!r}")
        return float(value)

    def positive(self, table: Mapping[str, Any], key: str, where: str) -> float:
        value = self.number(table, key, where)
        if value <= 0.0:
            raise self.fail(self.key(where, key), f"must be positive, got {value!r}")
        return value

    def vector(self, table: Mapping[str, Any], key: str, length: int, where: str) -> np.ndarray:
        value = table[key]
        full = self.key(where, key)
        if not isinstance(value, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
        ):
            raise self.fail(full, f"must be a list of {length} numbers, got {value!r}")
        if len(value) != length:
            raise self.fail(full, f"must have {length} numbers, got {len(value)}: {value!r}")
        arr = np.array(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise self.fail(full, f"must be finite, got {value!r}")
        return arr

    def angle_vector(
        self,
        table: Mapping[str, Any],
        key: str,
        length: int,
        where: str,
        required: bool,
        *,
        orientation: bool = True,
    ) -> np.ndarray | None:
        """A vector under ``key`` [rad] or ``key_deg`` [deg], converted to radians.

        ``orientation``: the angles describe an orientation (roll, pitch, yaw), so a value
        beyond 2π in radians is taken for degrees written under the radian key and refused.
        """
        deg_key = f"{key}_deg"
        if key in table and deg_key in table:
            raise self.fail(self.key(where, key), f"give either '{key}' or '{deg_key}', not both")
        if key in table:
            values = self.vector(table, key, length, where)
            if orientation:
                self._not_degrees(values, key, deg_key, where)
            return values
        if deg_key in table:
            return np.deg2rad(self.vector(table, deg_key, length, where))
        if required:
            raise self.fail(self.key(where, key), f"missing '{key}' (radians) or '{deg_key}'")
        return None

    def _not_degrees(self, values: np.ndarray, key: str, deg_key: str, where: str) -> None:
        """Refuse radians beyond 2π under an orientation key: degrees under the wrong key."""
        if np.any(np.abs(values) > 2.0 * np.pi):
            raise self.fail(
                self.key(where, key),
                f"{values.tolist()} are radians beyond 2π: these look like degrees; write "
                f"them as {deg_key} = {values.tolist()}, or give radians",
            )

    def angle(self, table: Mapping[str, Any], key: str, where: str) -> float:
        deg_key = f"{key}_deg"
        if key in table and deg_key in table:
            raise self.fail(self.key(where, key), f"give either '{key}' or '{deg_key}', not both")
        if key in table:
            value = self.number(table, key, where)
            self._not_degrees(np.array([value]), key, deg_key, where)
            return value
        if deg_key in table:
            return float(np.deg2rad(self.number(table, deg_key, where)))
        return 0.0


def _resolve(reader: _Reader, key: str, relative: str) -> Path:
    """``relative`` (to the scenario file) as an absolute path; a symlink loop is refused."""
    path = reader.path.parent / relative
    try:
        return path.resolve()
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop (Python < 3.13)
        raise reader.fail(
            key,
            f"cannot resolve {path} ({exc}); a symbolic link points (in a loop) to itself: "
            "point it at the real file",
        ) from None
