"""Lazy matplotlib import with a clear message when the ``viz`` extra is missing."""

from __future__ import annotations

from typing import Any

from ovf_pin.errors import MissingDependencyError


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    try:
        import matplotlib
    except ImportError:
        raise MissingDependencyError(
            'figures need matplotlib: pip install "ovf-pin[viz]"'
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
