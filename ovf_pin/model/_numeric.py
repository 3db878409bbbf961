"""Fast paths of the model's hot loops: vectors taken as given, small LAPACK solves."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ovf_pin._validation import as_vector
from ovf_pin.errors import ConfigurationError

_ARG1 = pin.ArgumentPosition.ARG1


def _vec(x: object, size: int, name: str, finite: bool = True) -> np.ndarray:
    """``x`` as a float vector of length ``size`` (finite unless ``finite`` is False).

    Cheap for float arrays of the right shape, which are returned as given. ``finite=False``
    is for the integrator's hot loop: NaN there makes a diverged status, not a C++ error.
    """
    if (
        type(x) is np.ndarray
        and x.shape == (size,)
        and x.dtype == np.float64
        and (not finite or np.isfinite(x).all())
    ):
        return x
    return as_vector(x, size, name)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b for a small dense matrix (LAPACK dgesv: a fraction of numpy's overhead).

    Raises:
        ConfigurationError: If ``a`` is singular.
    """
    _, _, x, info = _dgesv(a, b)
    if info != 0:
        raise ConfigurationError(f"singular matrix in a small solve (LAPACK info {info})")
    return x
