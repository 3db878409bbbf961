"""The direct LAPACK calls of ``ovf_pin.planners._lapack`` against numba's ``np.linalg``.

The planners' maps are chaotic at the last bit, so the calls that replaced numba's
``np.linalg.solve`` and ``np.linalg.eigvalsh`` must give their numbers exactly, and raise
the same errors for the same inputs.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from ovf_pin.planners._lapack import gesv, gesv_vector, syevd_min, syevd_work


@njit(cache=True)
def _numba_solve(a, b):  # pragma: no cover - compiled
    return np.linalg.solve(np.ascontiguousarray(a), np.ascontiguousarray(b))


@njit(cache=True)
def _numba_solve_vector(a, b):  # pragma: no cover - compiled
    return np.linalg.solve(np.ascontiguousarray(a), b.copy())


@njit(cache=True)
def _numba_min_eig(h):  # pragma: no cover - compiled
    return np.linalg.eigvalsh(h)[0]


@pytest.mark.parametrize("n", [1, 2, 3, 6])
@pytest.mark.parametrize("k", [1, 2, 4])
def test_gesv_is_numba_solve_bit_for_bit(n: int, k: int) -> None:
    rng = np.random.default_rng(10 * n + k)
    lu, x, iw = np.empty(n * n), np.empty(n * k), np.empty(n + 5, dtype=np.int32)
    for _ in range(200):
        big = rng.normal(size=(8, 12))  # the blocks are strided views, as M[:nb, nb:] is
        a, b = big[:n, :n], big[:n, n : n + k]
        gesv(big, b, n, k, lu, x, iw)
        np.testing.assert_array_equal(x.reshape(k, n).T, _numba_solve(a, b))
        v = big[:n, 11]
        gesv_vector(big, v, n, lu, x, iw)
        np.testing.assert_array_equal(x[:n], _numba_solve_vector(a, v))


def test_gesv_errors_are_numba_s() -> None:
    lu, x, iw = np.empty(9), np.empty(9), np.empty(8, dtype=np.int32)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        gesv(np.ones((3, 3)), np.ones((3, 1)), 3, 1, lu, x, iw)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        _numba_solve(np.ones((3, 3)), np.ones((3, 1)))
    for a, b in (
        (np.eye(3), np.array([1.0, np.nan, 0.0])),
        (np.diag([1.0, np.inf, 1.0]), np.ones(3)),
    ):
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            gesv_vector(a, b, 3, lu, x, iw)
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            _numba_solve_vector(a, b)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_syevd_min_is_numba_eigvalsh_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(n)
    lwork, liwork = syevd_work(n)
    assert lwork >= 1 and liwork >= 1
    work, iwork = np.empty(n * n + n + lwork), np.empty(4 + liwork, dtype=np.int32)
    small = np.empty(n * n + n + 1), np.empty(5, dtype=np.int32)  # too little for n > 1
    for _ in range(300):
        a = rng.normal(size=(n, n))
        h = a + a.T
        want = _numba_min_eig(h)
        assert syevd_min(h, n, work, iwork, lwork, liwork) == want  # sizes asked once
        assert syevd_min(h, n, work, iwork, 0, 0) == want  # asked here
        assert syevd_min(h, n, *small, 0, 0) == want
        assert syevd_min(h, n, *small, lwork, liwork) == want
        assert want == np.linalg.eigvalsh(h)[0] or np.isclose(want, np.linalg.eigvalsh(h)[0])
    bad = np.eye(n)
    bad[0, 0] = np.nan
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        syevd_min(bad, n, work, iwork, lwork, liwork)
