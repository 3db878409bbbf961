"""The time law s(t) of a retiming, along one or more path pieces each from rest to rest."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.retime.paths import _Path

__all__ = ["TimeLaw"]


@dataclass(frozen=True)
class _Piece:
    """One rest-to-rest piece of the time law: a path and TOPP-RA's grid solution."""

    path: _Path
    s: np.ndarray  # (K+1,) grid points
    sd: np.ndarray  # (K+1,) path velocities
    sdd: np.ndarray  # (K,) path accelerations, constant over each interval
    t: np.ndarray  # (K+1,) absolute times [s]

    def at(self, i: Any, t: Any) -> tuple[Any, Any, Any]:
        """s, ṡ and s̈ at times t [s] inside the intervals i (s̈ is constant over each)."""
        tau = t - self.t[i]
        u = self.sdd[i]
        return self.s[i] + self.sd[i] * tau + 0.5 * u * tau * tau, self.sd[i] + u * tau, u

    def scaled(self, k: float, t0: float) -> _Piece:
        """The law slowed down uniformly by k >= 1, starting at t0."""
        return _Piece(
            self.path, self.s, self.sd / k, self.sdd / k / k, t0 + (self.t - self.t[0]) * k
        )


@dataclass(frozen=True)
class TimeLaw:
    """A time law s(t) along one or more path pieces, each from rest to rest.

    Call :meth:`sample` for the joint reference θ(t), θ̇(t), θ̈(t) at any time.
    """

    pieces: tuple[_Piece, ...]

    @property
    def duration(self) -> float:
        """Time of motion [s]."""
        return float(self.pieces[-1].t[-1]) if self.pieces else 0.0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions (n,) [rad], rates [rad/s] and accelerations [rad/s^2] at time t [s].

        Before 0 and after the end the arm is at rest at the first or last position.
        """
        pieces = self.pieces
        t = float(t)
        for piece in pieces:
            if t <= piece.t[-1]:
                break
        if t <= piece.t[0] or t >= piece.t[-1]:  # at rest at an end of the motion
            s_end = piece.s[0] if t <= piece.t[0] else piece.s[-1]
            zero = np.zeros(piece.path.dof)
            return piece.path(s_end, 0), zero, zero
        i = int(np.clip(np.searchsorted(piece.t, t, side="right") - 1, 0, len(piece.sdd) - 1))
        return _sample_in(piece, i, t)

    def sample_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at many times (K,) at once: θ, θ̇, θ̈ as (K, n) arrays."""
        times = np.asarray(times, dtype=float)
        n = self.pieces[0].path.dof
        th = np.empty((len(times), n))
        rate = np.zeros((len(times), n))
        acc = np.zeros((len(times), n))
        th[:] = self.pieces[0].path(self.pieces[0].s[0], 0)
        for piece in self.pieces:
            inside = (times > piece.t[0]) & (times < piece.t[-1])
            after = times >= piece.t[-1]
            th[after] = piece.path(piece.s[-1], 0)
            if not inside.any():
                continue
            t_in = times[inside]
            i = np.clip(np.searchsorted(piece.t, t_in, side="right") - 1, 0, len(piece.sdd) - 1)
            s_in, sd, u = piece.at(i, t_in)
            d1 = piece.path(s_in, 1)
            th[inside] = piece.path(s_in, 0)
            rate[inside] = d1 * sd[:, None]
            acc[inside] = piece.path(s_in, 2) * (sd * sd)[:, None] + d1 * u[:, None]
        return th, rate, acc


def _sample_in(piece: _Piece, i: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, θ̇, θ̈ at time t inside interval i of one piece."""
    s, sd, u = piece.at(i, t)
    p = piece.path
    d1 = p(s, 1)
    return p(s, 0), d1 * sd, p(s, 2) * sd * sd + d1 * u
