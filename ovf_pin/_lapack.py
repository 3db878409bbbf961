"""LAPACK's ``dgesv`` and ``dsyevd`` for compiled code, into caller-given scratch.

numba's ``np.linalg.solve`` and ``np.linalg.eigvalsh`` call scipy's LAPACK
(``scipy.linalg.cython_lapack``) after checking their inputs for NaN and copying them into new
Fortran-ordered arrays; ``eigvalsh`` also asks LAPACK for its workspace size and allocates it.
For the 2 x 2 to 6 x 6 systems of the planners that overhead costs about three times the
routine itself. The functions here call the same two routines, found the same way, with the
same arguments (jobz ``N``, uplo ``L`` and the queried workspace for ``dsyevd``), after the
same checks, but into scratch arrays the caller keeps: their results are numba's bit for bit
(``tests/test_kernel.py``) and they raise the same ``LinAlgError`` for the same inputs.

The routines are reached through symbols registered with LLVM when this module is imported
(``ovf_pin_dgesv``, ``ovf_pin_dsyevd``), so the compiled callers stay cacheable on disk.
"""

from __future__ import annotations

import llvmlite.binding as ll
import numpy as np
from numba import njit, types
from numba.core.extending import get_cython_function_address

__all__ = ["gesv", "gesv_vector", "syevd_min", "syevd_work"]

for _name in ("dgesv", "dsyevd"):
    ll.add_symbol(
        f"ovf_pin_{_name}", get_cython_function_address("scipy.linalg.cython_lapack", _name)
    )

_P = types.voidptr
# dgesv(n, nrhs, a, lda, ipiv, b, ldb, info); dsyevd(jobz, uplo, n, a, lda, w, work, lwork,
# iwork, liwork, info): Fortran, every argument by address (32-bit integers).
_dgesv = types.ExternalFunction("ovf_pin_dgesv", types.void(*([_P] * 8)))
_dsyevd = types.ExternalFunction("ovf_pin_dsyevd", types.void(*([_P] * 11)))

_N, _U = ord("N"), ord("L")


@njit(cache=True, inline="always")
def _check_finite(a: np.ndarray, rows: int, cols: int) -> None:  # pragma: no cover - compiled
    for r in range(rows):
        for c in range(cols):
            if not np.isfinite(a[r, c]):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")


@njit(cache=True, inline="always")
def _gesv(
    a: np.ndarray, n: int, k: int, lu: np.ndarray, x: np.ndarray, iw: np.ndarray
) -> None:  # pragma: no cover - compiled
    """dgesv on a[:n, :n] with the right-hand sides already in x (column-major)."""
    _check_finite(a, n, n)
    for i in range(n * k):
        if not np.isfinite(x[i]):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    for c in range(n):
        for r in range(n):
            lu[c * n + r] = a[r, c]
    iw[0] = n  # n, lda, ldb
    iw[1] = k  # nrhs
    iw[2] = 0  # info
    _dgesv(iw[0:].ctypes, iw[1:].ctypes, lu.ctypes, iw[0:].ctypes, iw[5:].ctypes, x.ctypes,
           iw[0:].ctypes, iw[2:].ctypes)  # fmt: skip
    if iw[2] > 0:
        raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
    if iw[2] < 0:
        raise ValueError("dgesv: an argument had an illegal value")


@njit(cache=True, inline="always")
def gesv(
    a: np.ndarray, b: np.ndarray, n: int, k: int, lu: np.ndarray, x: np.ndarray, iw: np.ndarray
) -> None:  # pragma: no cover - compiled
    """x = a[:n, :n]^-1 b[:n, :k], as numba's ``np.linalg.solve`` computes it.

    Args:
        a: (>= n, >= n) the matrix, any strides; not modified.
        b: (>= n, >= k) the right-hand sides, any strides; not modified.
        n: Order of the system.
        k: Number of right-hand sides.
        lu: (>= n * n,) float64 scratch (LAPACK's LU factors).
        x: (>= n * k,) float64: the solution, column-major (x[c * n + r] is row r of
            solution c).
        iw: (>= n + 5,) int32 scratch (sizes, info, pivots).

    Raises:
        numpy.linalg.LinAlgError: a or b holds a NaN or inf, or a is singular (the messages of
            numba's ``solve``).
    """
    for c in range(k):
        for r in range(n):
            x[c * n + r] = b[r, c]
    _gesv(a, n, k, lu, x, iw)


@njit(cache=True, inline="always")
def gesv_vector(
    a: np.ndarray, b: np.ndarray, n: int, lu: np.ndarray, x: np.ndarray, iw: np.ndarray
) -> None:  # pragma: no cover - compiled
    """x[:n] = a[:n, :n]^-1 b[:n] for a vector b: :func:`gesv` with one right-hand side."""
    for r in range(n):
        x[r] = b[r]
    _gesv(a, n, 1, lu, x, iw)


@njit(cache=True)
def syevd_work(n: int) -> tuple[int, int]:  # pragma: no cover - compiled
    """(lwork, liwork): the workspace ``dsyevd`` asks for (jobz N, uplo L) at order n."""
    iw = np.empty(4, dtype=np.int32)
    chars = np.array([_N, _U], dtype=np.uint8)
    work = np.empty(1)
    a = np.zeros(1)
    w = np.zeros(max(n, 1))
    iw[0] = n
    iw[1] = -1  # lwork and liwork: -1, a query
    iw[2] = 0
    _dsyevd(chars[0:].ctypes, chars[1:].ctypes, iw[0:].ctypes, a.ctypes, iw[0:].ctypes, w.ctypes,
            work.ctypes, iw[1:].ctypes, iw[3:].ctypes, iw[1:].ctypes, iw[2:].ctypes)  # fmt: skip
    return int(work[0]), int(iw[3])


@njit(cache=True)
def syevd_min(
    h: np.ndarray, n: int, work: np.ndarray, iwork: np.ndarray, lwork: int, liwork: int
) -> float:  # pragma: no cover - compiled
    """The smallest eigenvalue of the symmetric h[:n, :n] (its lower triangle is read).

    numba's ``np.linalg.eigvalsh(h)[0]`` bit for bit. numba asks LAPACK for the workspace
    size on every call; a caller that asked once (:func:`syevd_work`) passes the answer as
    lwork, liwork, and 0, 0 makes the query here. With too little scratch it calls numba.

    Args:
        h: (>= n, >= n) symmetric; not modified.
        n: Order (>= 1).
        work: float64 scratch, at least n * n + n + lwork.
        iwork: int32 scratch, at least 4 + liwork.
        lwork: The float workspace of :func:`syevd_work` (n), or 0 (query here).
        liwork: The int workspace of :func:`syevd_work` (n), or 0 (query here).

    Raises:
        numpy.linalg.LinAlgError: h holds a NaN or inf, or LAPACK did not converge.
    """
    _check_finite(h, n, n)
    room, iroom = work.shape[0] - n * n - n, iwork.shape[0] - 4
    if room < 1 or iroom < 1:
        return np.linalg.eigvalsh(np.ascontiguousarray(h[:n, :n]))[0]
    chars = np.array([_N, _U], dtype=np.uint8)
    for c in range(n):
        for r in range(n):
            work[c * n + r] = h[r, c]
    a = work[: n * n]
    w = work[n * n : n * n + n]
    ws = work[n * n + n :]
    iw = iwork[4:]
    iwork[0] = n
    iwork[2] = 0
    if lwork <= 0 or liwork <= 0:  # the workspace query, as numba makes it
        iwork[1] = -1
        _dsyevd(chars[0:].ctypes, chars[1:].ctypes, iwork[0:].ctypes, a.ctypes,
                iwork[0:].ctypes, w.ctypes, ws.ctypes, iwork[1:].ctypes, iw.ctypes,
                iwork[1:].ctypes, iwork[2:].ctypes)  # fmt: skip
        lwork, liwork = int(ws[0]), int(iw[0])
    if lwork > room or liwork > iroom:
        return np.linalg.eigvalsh(np.ascontiguousarray(h[:n, :n]))[0]
    iwork[1] = lwork
    iwork[3] = liwork
    _dsyevd(chars[0:].ctypes, chars[1:].ctypes, iwork[0:].ctypes, a.ctypes, iwork[0:].ctypes,
            w.ctypes, ws.ctypes, iwork[1:].ctypes, iw.ctypes, iwork[3:].ctypes,
            iwork[2:].ctypes)  # fmt: skip
    if iwork[2] > 0:
        raise np.linalg.LinAlgError("Internal algorithm failed to converge.")
    if iwork[2] < 0:
        raise ValueError("dsyevd: an argument had an illegal value")
    return w[0]
