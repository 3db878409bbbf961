"""Compiled stages of the RKMK4 step of the free-floating dynamics, and the step itself.

:func:`rk4_step` is the step of :meth:`FreeFloatingRobot.rk4_step
<ovf_pin.model.FreeFloatingRobot.rk4_step>`: Runge-Kutta-Munthe-Kaas on the configuration
manifold, the Pinocchio calls (``aba``, ``integrate``, ``dIntegrate``) from Python and the
vector algebra between them in compiled stages. The lock-step engine of the field planners
(``ovf_pin.planners._lockstep_passes``) runs the same stages for many systems at once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit

from ovf_pin._lapack import gesv_vector
from ovf_pin.model._numeric import _ARG1

__all__ = ["rk4_step", "rk_work", "stage_first", "stage_last", "stage_next"]

#: The slot list of a one-system step (:func:`rk4_step`).
_ONE_SLOT = np.zeros(1, dtype=np.int64)


@njit(cache=True, inline="always")
def _rk4_first(v: np.ndarray, a1: np.ndarray, hh: float, o2: np.ndarray, v2: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Stage 2 inputs: Ω_2 = (h/2) v and v_2 = v + (h/2) a_1 (written into o2, v2)."""
    for i in range(v.shape[0]):
        o2[i] = hh * v[i]
        v2[i] = v[i] + hh * a1[i]


@njit(cache=True)
def rk_work(nb: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Scratch (float64, int32) of the RKMK stages' solves (:func:`_dexpinv`)."""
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


@njit(cache=True)  # not inlined: the stages catch its LinAlgError (an inlined raise escapes)
def _tangent_stage(
    jr: np.ndarray, nb: int, vs: np.ndarray, k: np.ndarray, lu: np.ndarray, iw: np.ndarray
) -> None:  # pragma: no cover - compiled
    """:func:`_dexpinv` as a call whose singular solve the stages catch."""
    _dexpinv(jr, nb, vs, k, lu, iw)


@njit(cache=True, inline="always")
def _diverged(s: int, bad: np.ndarray, step: np.ndarray, rates: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Slot s failed (a singular RKMK solve): no tangent step, NaN rates (``diverged``)."""
    bad[s] = True
    step[s] = 0.0
    rates[s] = math.nan


@njit(cache=True)
def stage_first(
    act: np.ndarray, v: np.ndarray, a1: np.ndarray, hh: float, o: np.ndarray, vs: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Ω_2 = (h/2) v and v_2 = v + (h/2) a_1 per slot of act (rows of (slots, nv) arrays)."""
    for s in act:
        _rk4_first(v[s], a1[s], hh, o[s], vs[s])


@njit(cache=True)
def stage_next(
    act: np.ndarray,
    jr: np.ndarray,
    nb: int,
    vs: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    h: float,
    k: np.ndarray,
    o: np.ndarray,
    bad: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """k_s = Jr(Ω_s)^-1 v_s, then Ω = h k_s and v_s <- v + h a_s, per slot of act.

    jr: (slots, nv, nv) ``pin.dIntegrate(.., ARG1)`` at Ω_s; vs, v, a, k, o: (slots, nv),
    vs overwritten once k is known. A singular solve marks the slot bad and gives it NaN
    rates; a slot already bad is left as it is.
    """
    lu, iw = rk_work(nb)
    for s in act:
        if bad[s]:
            continue
        solved = True
        try:
            _tangent_stage(jr[s], nb, vs[s], k[s], lu, iw)
        except Exception:
            solved = False
        if not solved:
            _diverged(s, bad, o, vs)
            continue
        for i in range(v.shape[1]):
            o[s, i] = h * k[s, i]
            vs[s, i] = v[s, i] + h * a[s, i]


@njit(cache=True)
def stage_last(
    act: np.ndarray,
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
    bad: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The RK4 weights per slot of act into dq (the tangent step) and v_next (slots, nv).

    In the order of ``FreeFloatingRobot.rk4_step``; k4 = Jr(Ω_4)^-1 v_4. A bad slot, or
    one whose solve is singular, gets dq = 0 and NaN rates.
    """
    lu, iw = rk_work(nb)
    k4 = np.empty(v.shape[1])
    w = h / 6.0
    for s in act:
        if not bad[s]:
            try:
                _tangent_stage(jr[s], nb, v4[s], k4, lu, iw)
            except Exception:
                bad[s] = True
        if bad[s]:
            _diverged(s, bad, dq, v_next)
            continue
        for i in range(v.shape[1]):
            dq[s, i] = w * ((v[s, i] + 2.0 * (k2[s, i] + k3[s, i])) + k4[i])
            v_next[s, i] = v[s, i] + w * ((a1[s, i] + 2.0 * (a2[s, i] + a3[s, i])) + a4[s, i])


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
    nv = v.shape[0]
    v = v.reshape(1, nv)  # the stages' one slot
    a = np.empty((4, 1, nv))  # a_1 .. a_4
    o, vs, k2, k3, dq, v_next = (np.empty((1, nv)) for _ in range(6))
    jr, bad = np.empty((1, nv, nv)), np.zeros(1, dtype=np.bool_)
    a[0, 0] = aba(model, data, q, v[0], tau)
    stage_first(_ONE_SLOT, v, a[0], hh, o, vs)
    for s in (1, 2, 3):  # stage s + 1 at Ω_{s+1}, v_{s+1} (in o, vs)
        a[s, 0] = aba(model, data, integ(model, q, o[0]), vs[0], tau)
        jr[0] = dint(model, q, o[0], _ARG1)
        if s == 3:
            stage_last(_ONE_SLOT, jr, nb, vs, v, k2, k3, *a, dt, dq, v_next, bad)
        else:
            stage_next(
                _ONE_SLOT, jr, nb, vs, v, a[s], hh if s == 1 else dt, (k2, k3)[s - 1], o, bad
            )
        if bad[0]:
            raise np.linalg.LinAlgError("singular RKMK solve: the stage rotation blew up")
    return integ(model, q, dq[0]), v_next[0]
