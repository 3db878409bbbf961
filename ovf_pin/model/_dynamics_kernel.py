"""Compiled stages of the RKMK4 step of the free-floating dynamics, and the step itself.

:func:`rk4_step` is the step of :meth:`FreeFloatingRobot.rk4_step
<ovf_pin.model.FreeFloatingRobot.rk4_step>`: Runge-Kutta-Munthe-Kaas on the configuration
manifold, the Pinocchio calls (``aba``, ``integrate``, ``dIntegrate``) from Python and the
vector algebra between them in compiled stages. The lock-step engine of the field planners
(``ovf_pin.planners._lockstep_passes``) runs the same stages for many systems at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit

from ovf_pin._lapack import gesv_vector
from ovf_pin.model._numeric import _ARG1

__all__ = ["rk4_step", "rk_work"]


@njit(cache=True, inline="always")
def _rk4_first(v: np.ndarray, a1: np.ndarray, hh: float, o2: np.ndarray, v2: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Stage 2 inputs: Ω_2 = (h/2) v and v_2 = v + (h/2) a_1 (written into o2, v2)."""
    for i in range(v.shape[0]):
        o2[i] = hh * v[i]
        v2[i] = v[i] + hh * a1[i]


@njit(cache=True)
def rk_work(nb: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Scratch (float64, int32) of the RKMK stages' solves (:func:`_rk4_next`)."""
    return np.empty(nb * nb), np.empty(nb + 5, dtype=np.int32)


@njit(cache=True, inline="always")
def _dexpinv(
    jr: np.ndarray, nb: int, vs: np.ndarray, k: np.ndarray, lu: np.ndarray, iw: np.ndarray
) -> None:  # pragma: no cover - compiled
    """k (nv,) = vs with its base block replaced by Jr(Ω)^-1 vs_b (k must not be vs).

    Jr is the base block of ``pin.dIntegrate(.., ARG1)`` (jr, nv x nv); LAPACK dgesv as in
    ``ovf_pin.model._solve`` (:func:`~ovf_pin._lapack.gesv_vector`). lu, iw: scratch
    of :func:`rk_work`.
    """
    for i in range(nb, vs.shape[0]):
        k[i] = vs[i]
    gesv_vector(jr, vs, nb, lu, k, iw)


@njit(cache=True)  # not inlined: the lock-step stages catch its LinAlgError
def _rk4_next(
    jr: np.ndarray,
    nb: int,
    vs: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    h: float,
    k: np.ndarray,
    o: np.ndarray,
    vn: np.ndarray,
    lu: np.ndarray,
    iw: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """k_s, Ω_{s+1} = h k_s and v_{s+1} = v + h a_s of one RKMK stage, into k, o and vn.

    vn may be vs (it is written after k is known); k and o must be other arrays.
    """
    _dexpinv(jr, nb, vs, k, lu, iw)
    for i in range(v.shape[0]):
        o[i] = h * k[i]
        vn[i] = v[i] + h * a[i]


@njit(cache=True)  # not inlined: the lock-step stages catch its LinAlgError
def _rk4_last(
    jr: np.ndarray,
    nb: int,
    v4: np.ndarray,
    v: np.ndarray,
    k2: np.ndarray,
    k3: np.ndarray,
    a1: np.ndarray,
    a2: np.ndarray,
    a3: np.ndarray,
    a4: np.ndarray,
    h: float,
    dq: np.ndarray,
    v_next: np.ndarray,
    k4: np.ndarray,
    lu: np.ndarray,
    iw: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The RK4 weights, element by element, into dq (the tangent step) and v_next.

    In the order of ``FreeFloatingRobot.rk4_step``. k4: (nv,) scratch.
    """
    _dexpinv(jr, nb, v4, k4, lu, iw)
    w = h / 6.0
    for i in range(v.shape[0]):
        dq[i] = w * ((v[i] + 2.0 * (k2[i] + k3[i])) + k4[i])
        v_next[i] = v[i] + w * ((a1[i] + 2.0 * (a2[i] + a3[i])) + a4[i])


def rk4_step(
    robot: Any, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One RKMK4 step of the dynamics: :meth:`FreeFloatingRobot.rk4_step` without its checks.

    The Pinocchio calls (4 ``aba``, 4 ``integrate``, 3 ``dIntegrate``) from Python, the
    vector algebra between them in three compiled stages.

    Args:
        robot: The :class:`~ovf_pin.model.FreeFloatingRobot`.
        q: Configuration (nq,).
        v: Velocity (nv,).
        u: Joint torques (n,) [N m], held over the step.
        dt: Step [s].

    Returns:
        (q_next (nq,), v_next (nv,)).

    Raises:
        numpy.linalg.LinAlgError: A stage that is not finite, or a singular RKMK solve (the
            stage rotation blew up).
    """
    model, data, nb = robot.model, robot._data, robot.nb
    tau = np.concatenate((robot._zero_base, u))
    integ, aba, dint = pin.integrate, pin.aba, pin.dIntegrate
    hh = 0.5 * dt
    e = np.empty
    nv = v.shape[0]
    o2, v2, k2, o3, v3, k3, o4, v4, dq, v_next, k4 = (e(nv) for _ in range(11))
    lu, iw = e(nb * nb), e(nb + 5, dtype=np.int32)  # the solves' scratch (rk_work)
    a1 = aba(model, data, q, v, tau)
    _rk4_first(v, a1, hh, o2, v2)
    a2 = aba(model, data, integ(model, q, o2), v2, tau)
    _rk4_next(dint(model, q, o2, _ARG1), nb, v2, v, a2, hh, k2, o3, v3, lu, iw)
    a3 = aba(model, data, integ(model, q, o3), v3, tau)
    _rk4_next(dint(model, q, o3, _ARG1), nb, v3, v, a3, dt, k3, o4, v4, lu, iw)
    a4 = aba(model, data, integ(model, q, o4), v4, tau)
    _rk4_last(dint(model, q, o4, _ARG1), nb, v4, v, k2, k3, a1, a2, a3, a4, dt, dq, v_next, k4,
              lu, iw)  # fmt: skip
    return integ(model, q, dq), v_next
