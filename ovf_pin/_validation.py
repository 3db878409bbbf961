"""Input checks shared by the public functions: shapes, finiteness, positivity."""

from __future__ import annotations

from typing import Any

import numpy as np

from ovf_pin.errors import ConfigurationError, OvfPinError


def as_vector(
    value: Any,
    size: int | tuple[int, ...] | None,
    name: str,
    *,
    error: type[OvfPinError] = ConfigurationError,
) -> np.ndarray:
    """Return ``value`` as a finite float vector of an allowed length.

    Args:
        value: Anything ``numpy.asarray`` accepts.
        size: The required length, a tuple of allowed lengths, or ``None`` for any length.
        name: What the vector is, for the error message.
        error: The exception class to raise.

    Returns:
        A new 1-D float64 array.

    Raises:
        error: If the value is not numeric (complex numbers and strings are not), has the wrong
            shape or is not finite.
    """
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value, dtype=object)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a vector of numbers, got {_short(value)}") from exc
    if raw.dtype.kind in "cUSO" and not _all_real(raw):
        raise error(f"{name} must be a vector of real numbers, got {_short(value)}")
    if raw.dtype.kind == "b" or (
        raw.dtype.kind == "O" and any(isinstance(x, (bool, np.bool_)) for x in raw.reshape(-1))
    ):
        raise error(f"{name} must be a vector of numbers, not true/false, got {_short(value)}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise error(f"{name} must be a vector of numbers, got {_short(value)}") from exc
    if size is None:
        if arr.ndim != 1 or arr.shape[0] < 1:
            raise error(f"{name} must be a non-empty vector, got shape {arr.shape}")
    else:
        sizes = (size,) if isinstance(size, int) else tuple(size)
        if arr.ndim != 1 or arr.shape[0] not in sizes:
            want = " or ".join(str(s) for s in sizes)
            raise error(f"{name} must be a vector of length {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _all_real(raw: np.ndarray) -> bool:
    """Whether every element is a real number (bool, int, float, numpy real; not str/complex)."""
    if raw.dtype.kind in "cUS":
        return False
    real = (int, float, np.integer, np.floating)
    return all(isinstance(x, real) for x in raw.reshape(-1).tolist())


def _short(value: Any) -> str:
    """A short display of a value; numpy numbers as plain ones (-1.0, not np.float64(-1.0))."""
    if isinstance(value, (np.generic, np.ndarray)):
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def as_nonnegative(
    value: Any, name: str, *, error: type[OvfPinError] = ConfigurationError
) -> float:
    """Return ``value`` as a finite float >= 0, or raise ``error`` saying so."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a non-negative number, got {_short(value)}") from exc
    if not np.isfinite(x) or x < 0.0:
        raise error(f"{name} must be a non-negative number, got {_short(value)}")
    return x


def as_number(
    value: Any, name: str, *, zero: bool = False, error: type[OvfPinError] = ConfigurationError
) -> float:
    """Return ``value`` as a finite float > 0 (``zero``: >= 0), or raise ``error`` naming it.

    true/false are refused: they are not quantities.
    """
    kind = "a number >= 0" if zero else "a positive number"
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be {kind}, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(x) or x < 0.0 or (x == 0.0 and not zero):
        raise error(f"{name} must be {kind}, got {value!r}")
    return x
