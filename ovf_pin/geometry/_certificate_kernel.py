"""The motion certificate of :class:`~ovf_pin.geometry.CollisionChecker`, compiled (numba).

One implementation of the witness and of the bounds, for the checker's methods
(:meth:`~ovf_pin.geometry.CollisionChecker.clearance_and_witness`,
:meth:`~ovf_pin.geometry.CollisionChecker.certifies` and the bounds they use) and for the RRT's
compiled edges (:mod:`ovf_pin.planners._rrt_kernel`), which read the same raw data of a
distance pass from C++ (``RrtCalls.witness`` in ``ovf_pin/_native/batch.cpp``). The formulas
and why they bound every point of every body: :mod:`ovf_pin.geometry.certificate`.

Raw data of a configuration (what :func:`fill_witness` reads), float64, flat:

* the ``min_distance`` of every collision pair, in ``collisionPairs`` order (n_pairs) [m];
* the homogeneous placement oMi (4, 4), row-major, of each block's joint (n_blocks x 16);
* the origins of the arm joints P_1..P_n, then the end effector P_ee, 3 each [m], world
  frame (the planar arm uses their first two coordinates).

The witness W (``WitnessLayout.shape``: (rows, dim)) holds, per block, its bounding-sphere
centre (world) and its rotation (dim rows; in the plane R R_0^T restricted to it), then the
body-pair distances (dim per row, ``inf`` after the last), then P_1..P_n, P_ee.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = [
    "WitnessLayout",
    "body_motion_bounds",
    "certifies",
    "fill_witness",
    "pair_motion_bounds",
    "raw_size",
    "relative_bounds",
    "witness_shape",
]

_SQRT2 = math.sqrt(2.0)


class WitnessLayout(NamedTuple):
    """Where a witness keeps what, and the constants of its bounds (one per checker).

    Bodies are numbered links first (``n_links`` of them: the arm's links in ``SEGMENTS`` and
    ``CAPSULES`` modes, none in ``URDF`` mode), then the bounding spheres; ``n_bodies`` is the
    static world. Blocks (a centre and a rotation in W) are the spheres, then the links when
    capsules have a radius.

    Attributes:
        sizes: int64 (9,): dim (2 or 3), n (arm joints), n_links, n_spheres, n_blocks,
            n_pairs, n_bp (body pairs), dist_row and points_row (first rows of the
            distances and of the points in W).
        link_radius: Capsule radius r [m] of the link blocks (0 without them).
        block_centers: Centre (n_blocks, 3) [m] of each block in its joint's frame.
        block_rot0_t: R_0^T (n_blocks, 3, dim) restricted to the plane's rows (planar only).
        sphere_radii: rho (n_spheres,) [m].
        bp_order: Pair indices (n_pairs,) sorted by body pair.
        bp_starts: First entry (n_bp,) of each body pair in ``bp_order``.
        bp_a: Frame body (n_bp,) of each body pair.
        bp_b: Other body (n_bp,), ``n_bodies`` for the world.
        rs_pair: Body pairs (k,) of two spheres, with ``rs_frame`` and ``rs_block`` their
            blocks and ``rs_radius`` (k,) [m] the second sphere's radius.
        rs_frame: See ``rs_pair``.
        rs_block: See ``rs_pair``.
        rs_radius: See ``rs_pair``.
        rl_pair: Body pairs (k,) of a sphere and a link, ``rl_frame`` the sphere's block and
            ``rl_link`` the link.
        rl_frame: See ``rl_pair``.
        rl_link: See ``rl_pair``.
    """

    sizes: np.ndarray
    link_radius: float
    block_centers: np.ndarray
    block_rot0_t: np.ndarray
    sphere_radii: np.ndarray
    bp_order: np.ndarray
    bp_starts: np.ndarray
    bp_a: np.ndarray
    bp_b: np.ndarray
    rs_pair: np.ndarray
    rs_frame: np.ndarray
    rs_block: np.ndarray
    rs_radius: np.ndarray
    rl_pair: np.ndarray
    rl_frame: np.ndarray
    rl_link: np.ndarray


@numba.njit(cache=True)
def raw_size(layout: WitnessLayout) -> int:
    """The length of a configuration's raw data (see the module docstring)."""
    s = layout.sizes
    return s[5] + 16 * s[4] + 3 * (s[1] + 1)


@numba.njit(cache=True)
def witness_shape(layout: WitnessLayout) -> tuple[int, int]:
    """The witness's shape (rows, dim): blocks, pair distances, then the n + 1 points."""
    s = layout.sizes
    return s[8] + s[1] + 1, s[0]


@numba.njit(cache=True)
def _minimum(a: float, b: float) -> float:
    """np.minimum of two floats (NaN if either is)."""
    if a != a or a <= b:
        return a
    return b


@numba.njit(cache=True)
def fill_witness(w: np.ndarray, raw: np.ndarray, layout: WitnessLayout) -> float:
    """Write the witness of a configuration into ``w`` from its raw data; the clearance [m].

    Args:
        w: The witness (rows, dim), overwritten.
        raw: The raw data of the configuration (see the module docstring).
        layout: The checker's :class:`WitnessLayout`.

    Returns:
        The smallest distance over every pair [m] (``inf`` without pairs).
    """
    s = layout.sizes
    dim, n, n_blocks, n_pairs, n_bp = s[0], s[1], s[4], s[5], s[6]
    dist_row, points_row = s[7], s[8]
    for b in range(n_blocks):
        m = raw[n_pairs + 16 * b : n_pairs + 16 * (b + 1)]  # row-major 4 x 4
        c = layout.block_centers[b]
        row = b * (dim + 1)
        for i in range(dim):
            w[row, i] = m[4 * i + 3] + (m[4 * i] * c[0] + m[4 * i + 1] * c[1] + m[4 * i + 2] * c[2])
        if dim == 3:
            for i in range(3):
                for j in range(3):
                    w[row + 1 + i, j] = m[4 * i + j]
        else:
            r0 = layout.block_rot0_t[b]
            for i in range(2):
                for j in range(2):
                    w[row + 1 + i, j] = (
                        m[4 * i] * r0[0, j] + m[4 * i + 1] * r0[1, j] + m[4 * i + 2] * r0[2, j]
                    )
    clearance = np.inf
    for k in range((points_row - dist_row) * dim):
        best = np.inf
        if k < n_bp:
            lo = layout.bp_starts[k]
            hi = layout.bp_starts[k + 1] if k + 1 < n_bp else n_pairs
            best = raw[layout.bp_order[lo]]
            for e in range(lo + 1, hi):
                best = _minimum(best, raw[layout.bp_order[e]])
            clearance = best if k == 0 else _minimum(clearance, best)
        w[dist_row + k // dim, k % dim] = best
    first = n_pairs + 16 * n_blocks
    for k in range(n + 1):
        for i in range(dim):
            w[points_row + k, i] = raw[first + 3 * k + i]
    return clearance


@numba.njit(cache=True)
def _distance(x: np.ndarray, y: np.ndarray) -> float:
    """|y - x| of two 1D arrays, summed in index order."""
    s = 0.0
    for i in range(x.shape[0]):
        d = y[i] - x[i]
        s += d * d
    return math.sqrt(s)


@numba.njit(cache=True)
def _rotation_change(ra: np.ndarray, rb: np.ndarray) -> float:
    """||rb - ra||_2 = ||rb - ra||_F / sqrt(2) for two rotations (dim, dim)."""
    s = 0.0
    for i in range(ra.shape[0]):
        for j in range(ra.shape[1]):
            d = rb[i, j] - ra[i, j]
            s += d * d
    return math.sqrt(s) / _SQRT2


@numba.njit(cache=True)
def _center(w: np.ndarray, b: int) -> np.ndarray:
    """The centre (dim,) [m] of block b in a witness."""
    return w[b * (w.shape[1] + 1)]


@numba.njit(cache=True)
def _rotation(w: np.ndarray, b: int) -> np.ndarray:
    """The rotation (dim, dim) of block b in a witness."""
    dim = w.shape[1]
    return w[b * (dim + 1) + 1 : (b + 1) * (dim + 1)]


@numba.njit(cache=True)
def body_motion_bounds(w_a: np.ndarray, w_b: np.ndarray, layout: WitnessLayout) -> np.ndarray:
    """Per body, a bound [m] on the displacement of any of its points a -> b; 0 for the world.

    A sphere body: |Δc| + rho ||ΔR||_2. A link: the larger displacement of its end points,
    plus r ||ΔR||_2 for a capsule.

    Returns:
        (n_bodies + 1,) [m], the last entry the world's 0.
    """
    s = layout.sizes
    n, n_links, n_spheres, n_blocks, points_row = s[1], s[2], s[3], s[4], s[8]
    out = np.zeros(n_links + n_spheres + 1)
    rot = np.empty(n_blocks)
    for b in range(n_blocks):
        rot[b] = _rotation_change(_rotation(w_a, b), _rotation(w_b, b))
    if n_links:
        moved = np.empty(n + 1)
        for k in range(n + 1):
            moved[k] = _distance(w_a[points_row + k], w_b[points_row + k])
        for k in range(n):
            out[k] = max(moved[k], moved[k + 1])
            if n_blocks > n_spheres:
                out[k] += layout.link_radius * rot[n_spheres + k]
    for b in range(n_spheres):
        dc = _distance(_center(w_a, b), _center(w_b, b))
        out[n_links + b] = dc + layout.sphere_radii[b] * rot[b]
    return out


@numba.njit(cache=True)
def _in_frame(rot: np.ndarray, origin: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = rot^T (x - origin): the point x in the frame (rot, origin)."""
    dim = x.shape[0]
    for i in range(dim):
        acc = 0.0
        for k in range(dim):
            acc += rot[k, i] * (x[k] - origin[k])
        out[i] = acc


@numba.njit(cache=True)
def _relative_rotation(rot_f: np.ndarray, rot_g: np.ndarray, out: np.ndarray) -> None:
    """out = rot_f^T rot_g (dim, dim)."""
    dim = rot_f.shape[0]
    for i in range(dim):
        for j in range(dim):
            acc = 0.0
            for k in range(dim):
                acc += rot_f[k, i] * rot_g[k, j]
            out[i, j] = acc


@numba.njit(cache=True)
def relative_bounds(w_a: np.ndarray, w_b: np.ndarray, layout: WitnessLayout) -> np.ndarray:
    """Per body pair, the motion [m] of the second body's points in the first one's frame.

    Two spheres: |Δ(R_f^T (c_g - c_f))| + rho_g ||Δ(R_f^T R_g)||_2. A sphere and a link: the
    larger motion of the link's end points in the sphere's frame, plus r ||Δ(R_f^T R_l)||_2
    for a capsule. ``inf`` for the pairs with the world.

    Returns:
        (n_bp,) [m].
    """
    s = layout.sizes
    n_spheres, n_blocks, n_bp, points_row = s[3], s[4], s[6], s[8]
    out = np.full(n_bp, np.inf)
    dim = s[0]
    pa, pb = np.empty(dim), np.empty(dim)  # a point in the frame at a and at b
    ra, rb = np.empty((dim, dim)), np.empty((dim, dim))  # a rotation in the frame
    for e in range(layout.rs_pair.shape[0]):
        f, g = layout.rs_frame[e], layout.rs_block[e]
        _in_frame(_rotation(w_a, f), _center(w_a, f), _center(w_a, g), pa)
        _in_frame(_rotation(w_b, f), _center(w_b, f), _center(w_b, g), pb)
        _relative_rotation(_rotation(w_a, f), _rotation(w_a, g), ra)
        _relative_rotation(_rotation(w_b, f), _rotation(w_b, g), rb)
        out[layout.rs_pair[e]] = _distance(pa, pb) + layout.rs_radius[e] * _rotation_change(ra, rb)
    for e in range(layout.rl_pair.shape[0]):
        f, k = layout.rl_frame[e], layout.rl_link[e]
        rel = 0.0
        for end in (k, k + 1):
            _in_frame(_rotation(w_a, f), _center(w_a, f), w_a[points_row + end], pa)
            _in_frame(_rotation(w_b, f), _center(w_b, f), w_b[points_row + end], pb)
            rel = max(rel, _distance(pa, pb))
        if n_blocks > n_spheres:
            g = n_spheres + k
            _relative_rotation(_rotation(w_a, f), _rotation(w_a, g), ra)
            _relative_rotation(_rotation(w_b, f), _rotation(w_b, g), rb)
            rel += layout.link_radius * _rotation_change(ra, rb)
        out[layout.rl_pair[e]] = rel
    return out


@numba.njit(cache=True)
def pair_motion_bounds(w_a: np.ndarray, w_b: np.ndarray, layout: WitnessLayout) -> np.ndarray:
    """Per body pair, a bound [m] on the change of its distance a -> b (n_bp,).

    The smaller of the sum of both bodies' bounds (:func:`body_motion_bounds`) and the motion
    of the second body seen from the first (:func:`relative_bounds`).
    """
    bodies = body_motion_bounds(w_a, w_b, layout)
    rel = relative_bounds(w_a, w_b, layout)
    out = np.empty(rel.shape[0])
    for p in range(out.shape[0]):
        out[p] = _minimum(bodies[layout.bp_a[p]] + bodies[layout.bp_b[p]], rel[p])
    return out


@numba.njit(cache=True)
def certifies(
    w_a: np.ndarray, w_b: np.ndarray, margin: float, layout: WitnessLayout
) -> bool:  # pragma: no cover - compiled
    """Whether margin * bound_p < d_p(a) + d_p(b) for every body pair p (see the checker)."""
    s = layout.sizes
    dim, n_bp, dist_row = s[0], s[6], s[7]
    if n_bp == 0:
        return True
    bounds = pair_motion_bounds(w_a, w_b, layout)
    for p in range(n_bp):
        row, col = dist_row + p // dim, p % dim
        if not margin * bounds[p] < w_a[row, col] + w_b[row, col]:
            return False
    return True
