"""Compiled (numba) pieces of the RRT edge propagation and certification.

The RKMK4 sub-step of :meth:`ovf_pin.model.FreeFloatingRobot.propagate` needs, besides the
mass matrices from Pinocchio's CRBA, a handful of small dense operations: the zero-momentum
maps G = -M_bb^-1 M_bm at the middle and end of the sub-step, the stages k1..k4 and three
right Jacobians Jr(Ω) of the base's exponential map, solved against base velocities. Done
with numpy and Pinocchio calls one by one, their Python overhead was most of the cost of a
sub-step; here they are one compiled call. The arithmetic is the same; Jr(Ω) is summed from
its series Σ_k (-ad_Ω)^k / (k+1)! (an entire function: it converges for every Ω, and is
summed until the terms fall below 1e-18 of the first), instead of Pinocchio's closed form,
which agrees with it to round-off (~1e-16, tested).

Base velocity layout is Pinocchio's: (v_x, v_y, ω_z) for a planar base, (v, ω) for a free
flyer, both in the base frame.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["certified", "dexpinv", "right_jacobian", "rkmk_step"]

_MAX_TERMS = 60


def _bernoulli_over_factorial(count: int) -> np.ndarray:
    """B_k / k! for k < count (B_1 = -1/2): the series of x / (e^x - 1)."""
    from fractions import Fraction
    from math import comb, factorial

    b = [Fraction(1)]
    for m in range(1, count):
        b.append(-sum(comb(m + 1, k) * b[k] for k in range(m)) / (m + 1))
    return np.array([float(b[k] / factorial(k)) for k in range(count)])


#: Coefficients of Jr(Ω)^-1 = Σ_k B_k / k! (-ad_Ω)^k, convergent for |ad_Ω| < 2π.
_BERNOULLI = _bernoulli_over_factorial(_MAX_TERMS)


@numba.njit(cache=True)
def _ad(omega: np.ndarray) -> np.ndarray:
    """ad_Ω (nb, nb) of a base twist: se(2) for nb = 3, se(3) for nb = 6."""
    nb = omega.shape[0]
    out = np.zeros((nb, nb))
    if nb == 3:
        vx, vy, w = omega[0], omega[1], omega[2]
        out[0, 1] = -w
        out[1, 0] = w
        out[0, 2] = vy
        out[1, 2] = -vx
        return out
    for blk in range(2):
        o = 3 * blk
        out[o + 0, o + 1] = -omega[5]
        out[o + 0, o + 2] = omega[4]
        out[o + 1, o + 0] = omega[5]
        out[o + 1, o + 2] = -omega[3]
        out[o + 2, o + 0] = -omega[4]
        out[o + 2, o + 1] = omega[3]
    out[0, 4] = -omega[2]
    out[0, 5] = omega[1]
    out[1, 3] = omega[2]
    out[1, 5] = -omega[0]
    out[2, 3] = -omega[1]
    out[2, 4] = omega[0]
    return out


@numba.njit(cache=True)
def _matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    rows, cols = a.shape
    out = np.zeros(rows)
    for i in range(rows):
        s = 0.0
        for j in range(cols):
            s += a[i, j] * x[j]
        out[i] = s
    return out


@numba.njit(cache=True)
def _lu_solve(a_in: np.ndarray, b_in: np.ndarray) -> np.ndarray:
    """x (r, c) with a x = b: Gaussian elimination with partial pivoting on copies."""
    a = a_in.copy()
    x = b_in.copy()
    r = a.shape[0]
    c = x.shape[1]
    for k in range(r):
        p = k
        for i in range(k + 1, r):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if a[p, k] == 0.0:
            raise ZeroDivisionError("singular matrix in the RRT kernel")
        if p != k:
            for j in range(r):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            for j in range(c):
                x[k, j], x[p, j] = x[p, j], x[k, j]
        for i in range(k + 1, r):
            f = a[i, k] / a[k, k]
            if f != 0.0:
                for j in range(k + 1, r):
                    a[i, j] -= f * a[k, j]
                for j in range(c):
                    x[i, j] -= f * x[k, j]
    for k in range(r - 1, -1, -1):
        for j in range(c):
            s = x[k, j]
            for i in range(k + 1, r):
                s -= a[k, i] * x[i, j]
            x[k, j] = s / a[k, k]
    return x


@numba.njit(cache=True)
def right_jacobian(omega: np.ndarray) -> np.ndarray:
    """Jr(Ω) (nb, nb) = Σ_k (-ad_Ω)^k / (k+1)!: d(q ⊕ Ω)/dΩ of the base joint."""
    nb = omega.shape[0]
    minus_ad = -_ad(omega)
    out = np.eye(nb)
    term = np.eye(nb)
    for k in range(1, _MAX_TERMS):
        term = (minus_ad @ term) / (k + 1)
        out += term
        if np.max(np.abs(term)) < 1e-18:
            break
    return out


@numba.njit(cache=True)
def dexpinv(omega: np.ndarray, vel: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """Jr(Ω)^-1 vel (nb,): the Bernoulli series for small Ω, else a solve against Jr(Ω)."""
    minus_ad = -_ad(omega)
    size = 0.0
    for i in range(minus_ad.shape[0]):
        row = 0.0
        for j in range(minus_ad.shape[1]):
            row += abs(minus_ad[i, j])
        size = max(size, row)
    scale = 0.0
    for i in range(vel.shape[0]):
        scale = max(scale, abs(vel[i]))
    if size > 1.0 or scale == 0.0:
        return _lu_solve(right_jacobian(omega), vel.reshape(-1, 1))[:, 0]
    out = vel.copy()
    term = vel.copy()
    for k in range(1, coeffs.shape[0]):
        term = _matvec(minus_ad, term)
        out += coeffs[k] * term
        if size**k < 1e-18:  # |(-ad)^k v| <= size^k |v|; B_k / k! < 1 for k >= 1
            break
    return out


@numba.njit(cache=True)
def rkmk_step(
    g_a: np.ndarray,
    mass_mid: np.ndarray,
    mass_end: np.ndarray,
    delta: np.ndarray,
    coeffs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The manifold increment of one zero-momentum RKMK4 sub-step, and G at its end.

    Args:
        g_a: G (nb, n) at the start joints.
        mass_mid: Mass matrix (nv, nv) at the middle joints θ_a + Δθ / 2.
        mass_end: Mass matrix (nv, nv) at the end joints.
        delta: Δθ (n,) [rad].
        coeffs: :data:`_BERNOULLI`.

    Returns:
        (increment (nv,) for ``pin.integrate``: base part the RKMK4 average, joint part Δθ;
        G (nb, n) at the end).
    """
    nb = g_a.shape[0]
    n = delta.shape[0]
    g_m = -_lu_solve(mass_mid[:nb, :nb], mass_mid[:nb, nb:])
    g_b = -_lu_solve(mass_end[:nb, :nb], mass_end[:nb, nb:])
    k1 = _matvec(g_a, delta)
    xi_m = _matvec(g_m, delta)
    k2 = dexpinv(0.5 * k1, xi_m, coeffs)
    k3 = dexpinv(0.5 * k2, xi_m, coeffs)
    k4 = dexpinv(k3, _matvec(g_b, delta), coeffs)
    step = np.empty(nb + n)
    for i in range(nb):
        step[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0
    step[nb:] = delta
    return step, g_b


@numba.njit(cache=True)
def certified(pts_a: np.ndarray, pts_b: np.ndarray, clear_sum: float, margin: float) -> bool:
    """Whether margin * (largest displacement of the link end points) < clear_sum."""
    best = 0.0
    for k in range(pts_a.shape[0]):
        s = 0.0
        for j in range(pts_a.shape[1]):
            d = pts_b[k, j] - pts_a[k, j]
            s += d * d
        if s > best:
            best = s
    return margin * np.sqrt(best) < clear_sum


@numba.njit(cache=True)
def nearest_row(points: np.ndarray, lo: int, hi: int, x: np.ndarray, best_d2: float) -> int:
    """First row of points[lo:hi] strictly nearer to x than ``best_d2`` (squared), else -1."""
    best = -1
    n = x.shape[0]
    for i in range(lo, hi):
        s = 0.0
        for j in range(n):
            d = points[i, j] - x[j]
            s += d * d
        if s < best_d2:
            best_d2 = s
            best = i
    return best
