"""Compiled zero-momentum RKMK4 step of the base: its stages, Jr(Ω)^-1 by series, G by LU.

At zero momentum the base follows v_b = G(θ) θ̇ with G = -M_bb^-1 M_bm (Rybus 2022, eq. 15).
One RKMK4 step of it needs, besides the mass matrices from Pinocchio's CRBA, a handful of
small dense operations: G at the middle and end of the step, the stages k1..k4 and three right
Jacobians Jr(Ω) of the base's exponential map, solved against base twists. Done with numpy
and Pinocchio calls one by one, their Python overhead was most of the cost of a step; here
they are one compiled call (:func:`rkmk_step` on a straight joint segment,
:func:`rkmk_increment` on any path), for :mod:`ovf_pin.model.propagation` and the RRT's
compiled edges (:mod:`ovf_pin.planners._rrt_kernel`). Jr(Ω) is summed from its series
Σ_k (-ad_Ω)^k / (k+1)! (an entire function: it converges for every Ω, and is summed until the
terms fall below 1e-18 of the first), instead of Pinocchio's closed form, which agrees with it
to round-off (~1e-16, tested).

Base velocity layout is Pinocchio's: (v_x, v_y, ω_z) for a planar base, (v, ω) for a free
flyer, both in the base frame.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["dexpinv", "right_jacobian", "rkmk_increment", "rkmk_step"]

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
def _minus_ad(omega: np.ndarray, out: np.ndarray) -> None:
    """out (nb, nb) = -ad_Ω of a base twist: se(2) for nb = 3, se(3) for nb = 6."""
    out[:] = 0.0
    if omega.shape[0] == 3:
        vx, vy, w = omega[0], omega[1], omega[2]
        out[0, 1] = w
        out[1, 0] = -w
        out[0, 2] = -vy
        out[1, 2] = vx
        return
    for blk in range(2):
        o = 3 * blk
        out[o + 0, o + 1] = omega[5]
        out[o + 0, o + 2] = -omega[4]
        out[o + 1, o + 0] = -omega[5]
        out[o + 1, o + 2] = omega[3]
        out[o + 2, o + 0] = omega[4]
        out[o + 2, o + 1] = -omega[3]
    out[0, 4] = omega[2]
    out[0, 5] = -omega[1]
    out[1, 3] = -omega[2]
    out[1, 5] = omega[0]
    out[2, 3] = omega[1]
    out[2, 4] = -omega[0]


@numba.njit(cache=True)
def _matvec_into(a: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    rows, cols = a.shape
    for i in range(rows):
        s = 0.0
        for j in range(cols):
            s += a[i, j] * x[j]
        out[i] = s


@numba.njit(cache=True)
def _lu_solve_into(a: np.ndarray, x: np.ndarray) -> None:
    """Overwrite x (r, c) with a^-1 x and a (r, r) with its LU factors (partial pivoting)."""
    r = a.shape[0]
    c = x.shape[1]
    for k in range(r):
        p = k
        for i in range(k + 1, r):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if a[p, k] == 0.0:
            raise ZeroDivisionError("singular matrix in the zero-momentum RKMK step")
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


@numba.njit(cache=True)
def right_jacobian(omega: np.ndarray) -> np.ndarray:
    """Jr(Ω) (nb, nb) = Σ_k (-ad_Ω)^k / (k+1)!: d(q ⊕ Ω)/dΩ of the base joint."""
    nb = omega.shape[0]
    minus_ad = np.empty((nb, nb))
    _minus_ad(omega, minus_ad)
    out = np.eye(nb)
    term = np.eye(nb)
    for k in range(1, _MAX_TERMS):
        term = (minus_ad @ term) / (k + 1)
        out += term
        if np.max(np.abs(term)) < 1e-18:
            break
    return out


@numba.njit(cache=True)
def _dexpinv_into(
    omega: np.ndarray,
    vel: np.ndarray,
    coeffs: np.ndarray,
    minus_ad: np.ndarray,
    term: np.ndarray,
    tmp: np.ndarray,
    out: np.ndarray,
) -> None:
    """out = Jr(Ω)^-1 vel: the Bernoulli series for small Ω, else a solve against Jr(Ω)."""
    nb = omega.shape[0]
    _minus_ad(omega, minus_ad)
    size = 0.0  # infinity norm of ad_Ω
    for i in range(nb):
        row = 0.0
        for j in range(nb):
            row += abs(minus_ad[i, j])
        size = max(size, row)
    if size > 1.0:
        jr = right_jacobian(omega)
        x = vel.copy().reshape(-1, 1)
        _lu_solve_into(jr, x)
        out[:] = x[:, 0]
        return
    out[:] = vel
    term[:] = vel
    bound = 1.0
    for k in range(1, coeffs.shape[0]):
        _matvec_into(minus_ad, term, tmp)
        term[:] = tmp
        if coeffs[k] != 0.0:
            for i in range(nb):
                out[i] += coeffs[k] * term[i]
        bound *= size
        if bound < 1e-18:  # |(-ad)^k v| <= size^k |v| and |B_k / k!| < 1 for k >= 1
            break


@numba.njit(cache=True)
def dexpinv(omega: np.ndarray, vel: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """Jr(Ω)^-1 vel (nb,) [base twist]: the RKMK correction of a base-frame velocity."""
    nb = omega.shape[0]
    out = np.empty(nb)
    _dexpinv_into(omega, vel, coeffs, np.empty((nb, nb)), np.empty(nb), np.empty(nb), out)
    return out


@numba.njit(cache=True)
def rkmk_increment(
    k1: np.ndarray, xi_m: np.ndarray, xi_b: np.ndarray, h: float, coeffs: np.ndarray
) -> np.ndarray:
    """The base increment (nb,) of one zero-momentum RKMK4 step of length h in s.

    With ξ(s) = G(θ(s)) θ'(s) the base twist per unit of the path parameter s, the stages are
    k1 = ξ(s_a), k2 = Jr(h k1 / 2)^-1 ξ(s_m), k3 = Jr(h k2 / 2)^-1 ξ(s_m),
    k4 = Jr(h k3)^-1 ξ(s_b), and the increment h (k1 + 2 k2 + 2 k3 + k4) / 6 (the base part of
    the tangent step for ``pin.integrate``).

    Args:
        k1: ξ (nb,) at the start of the step.
        xi_m: ξ (nb,) at its middle.
        xi_b: ξ (nb,) at its end.
        h: Length of the step in s (1 for a straight segment with θ' = Δθ).
        coeffs: :data:`_BERNOULLI`.
    """
    nb = k1.shape[0]
    minus_ad = np.empty((nb, nb))
    term = np.empty(nb)
    tmp = np.empty(nb)
    omega = np.empty(nb)
    k2 = np.empty(nb)
    k3 = np.empty(nb)
    k4 = np.empty(nb)
    hh = 0.5 * h
    for i in range(nb):
        omega[i] = hh * k1[i]
    _dexpinv_into(omega, xi_m, coeffs, minus_ad, term, tmp, k2)
    for i in range(nb):
        omega[i] = hh * k2[i]
    _dexpinv_into(omega, xi_m, coeffs, minus_ad, term, tmp, k3)
    for i in range(nb):
        omega[i] = h * k3[i]
    _dexpinv_into(omega, xi_b, coeffs, minus_ad, term, tmp, k4)
    out = np.empty(nb)
    for i in range(nb):
        out[i] = h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0
    return out


@numba.njit(cache=True)
def rkmk_step(
    g_a: np.ndarray,
    mass_mid: np.ndarray,
    mass_end: np.ndarray,
    delta: np.ndarray,
    coeffs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The manifold increment of one zero-momentum RKMK4 step on a straight segment, G at its end.

    Args:
        g_a: G (nb, n) at the start joints.
        mass_mid: Mass matrix (nv, nv) at the middle joints θ_a + Δθ / 2 (overwritten).
        mass_end: Mass matrix (nv, nv) at the end joints (overwritten).
        delta: Δθ (n,) [rad].
        coeffs: :data:`_BERNOULLI`.

    Returns:
        (increment (nv,) for ``pin.integrate``: base part the RKMK4 average, joint part Δθ;
        G (nb, n) at the end).

    Raises:
        ZeroDivisionError: A singular base inertia or RKMK Jacobian.
    """
    nb = g_a.shape[0]
    n = delta.shape[0]
    g_m = -mass_mid[:nb, nb:]
    _lu_solve_into(mass_mid[:nb, :nb], g_m)
    g_b = -mass_end[:nb, nb:]
    _lu_solve_into(mass_end[:nb, :nb], g_b)
    k1 = np.empty(nb)
    xi_m = np.empty(nb)
    xi_b = np.empty(nb)
    _matvec_into(g_a, delta, k1)
    _matvec_into(g_m, delta, xi_m)
    _matvec_into(g_b, delta, xi_b)
    step = np.empty(nb + n)
    step[:nb] = rkmk_increment(k1, xi_m, xi_b, 1.0, coeffs)
    step[nb:] = delta
    return step, g_b
