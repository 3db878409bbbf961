"""Geometric joint paths θ(s) of a plan: Hermite curves, polylines, their rest-to-rest pieces."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import toppra
from scipy.interpolate import CubicHermiteSpline

if TYPE_CHECKING:
    from ovf_pin.retime.limits import RetimeOptions
    from ovf_pin.trajectory import Trajectory

__all__ = ["PathKind", "joint_path_kind"]

PathKind = Literal["hermite", "polyline"]


class _Path(toppra.interpolator.AbstractGeometricPath):
    """A joint path θ(s) (toppra's geometric-path interface), s in [0, s_end]."""

    def __init__(self, dof: int, s_end: float):
        self._dof = dof
        self._s_end = float(s_end)

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self._s_end])


class _LinePath(_Path):
    """θ(s) = θ_a + s (θ_b - θ_a), s in [0, 1]."""

    def __init__(self, theta_a: np.ndarray, theta_b: np.ndarray):
        super().__init__(len(theta_a), 1.0)
        self.a = np.array(theta_a, dtype=float)
        self.delta = np.array(theta_b, dtype=float) - self.a

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:
        s_arr = np.asarray(s, dtype=float)
        if order == 0:
            out = self.a + np.multiply.outer(s_arr, self.delta)
        elif order == 1:
            out = np.broadcast_to(self.delta, (*s_arr.shape, self._dof)).copy()
        else:
            out = np.zeros((*s_arr.shape, self._dof))
        return out


class _HermitePath(_Path):
    """Piecewise-cubic Hermite θ(s) through (s_k, θ_k) with tangents θ'_k."""

    def __init__(self, s: np.ndarray, theta: np.ndarray, tangent: np.ndarray):
        super().__init__(theta.shape[1], s[-1] - s[0])
        self.knots = s - s[0]
        self._spline = CubicHermiteSpline(self.knots, theta, tangent, axis=0)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:
        f = (self._spline, self._d1, self._d2)[order]
        return np.asarray(f(np.clip(np.asarray(s, dtype=float), 0.0, self._s_end)))


def joint_path_kind(trajectory: Trajectory) -> PathKind:
    """``"polyline"`` if the rates are the chords' slopes (RRT's convention), else ``"hermite"``.

    An RRT path trajectory stores, at each vertex, the constant rate of its outgoing straight
    edge and zero at the end; an integrated plan (OVF, APF) stores the rates of its ODE.
    """
    th, t, rates = trajectory.joints, trajectory.t, trajectory.joint_rates
    if len(t) < 2:
        return "polyline"
    slopes = np.diff(th, axis=0) / np.diff(t)[:, None]
    scale = max(1.0, float(np.abs(slopes).max()))
    chords = np.allclose(rates[:-1], slopes, rtol=0.0, atol=1e-9 * scale)
    return "polyline" if chords and np.allclose(rates[-1], 0.0) else "hermite"


def _polyline_vertices(joints: np.ndarray, tol: float) -> np.ndarray:
    """Vertices of the polyline with repeated points and straight-through vertices removed."""
    keep = [joints[0]]
    for p in joints[1:]:
        if np.linalg.norm(p - keep[-1]) > 1e-12:
            keep.append(p)
    out = [keep[0]]
    for k in range(1, len(keep) - 1):
        d0 = keep[k] - out[-1]
        d1 = keep[k + 1] - keep[k]
        cos = float(d0 @ d1) / (np.linalg.norm(d0) * np.linalg.norm(d1))
        if math.acos(min(1.0, max(-1.0, cos))) > tol:
            out.append(keep[k])
    if len(keep) > 1:
        out.append(keep[-1])
    return np.array(out)


def _paths_and_grids(
    trajectory: Trajectory, kind: str, o: RetimeOptions, speed_scale: float = 1.0
) -> list[tuple[_Path, np.ndarray]]:
    """The rest-to-rest pieces of the geometric path and their TOPP-RA grid points."""
    th = trajectory.joints
    if kind == "polyline":
        verts = _polyline_vertices(th, o.corner_tolerance)
        out = []
        for a, b in itertools.pairwise(verts):
            length = float(np.linalg.norm(b - a))
            k = max(o.min_segment_points, math.ceil(length / o.max_grid_step))
            out.append((_LinePath(a, b), np.linspace(0.0, 1.0, k + 1)))
        return out
    t, rates = trajectory.t, trajectory.joint_rates
    if len(t) < 2 or np.all(np.abs(np.diff(th, axis=0)) < 1e-14):
        return []
    speed = np.linalg.norm(rates, axis=1)
    slow = speed <= o.stall_fraction * speed.max()
    slow[0] = slow[-1] = True
    # Stops at the first and last state of every run of slow states: a run is one piece.
    edges = np.flatnonzero(np.diff(slow.astype(np.int8)) != 0)
    stops = np.unique(np.concatenate([[0, len(t) - 1], edges, edges + 1]))
    out = []
    for a, b in itertools.pairwise(stops):
        seg = slice(a, b + 1)
        if np.all(np.abs(th[b] - th[a : b + 1]) < 1e-14):
            continue  # no motion between two stops
        # Parameter s = alpha (t - t_a): the same curve, with its largest |θ'| equal to
        # ``speed_scale`` so that TOPP-RA's path velocity stays near 1 (its solver has
        # absolute tolerances and fails when x = ds/dt^2 spans many decades).
        alpha = max(float(speed[seg].max()), 1e-300) / speed_scale
        path = _HermitePath(alpha * (t[seg] - t[a]), th[seg], rates[seg] / alpha)
        knots = path.knots
        m = max(o.subdivisions, math.ceil(o.min_segment_points / (b - a)))
        fractions = np.arange(m) / m  # (m,) grid points per planned step
        grid = (knots[:-1, None] + np.diff(knots)[:, None] * fractions[None, :]).reshape(-1)
        out.append((path, np.append(grid, knots[-1])))
    return out
