"""The checker's motion certificate in plain NumPy: the reference of the compiled one.

A transcription, with whole-array NumPy operations, of what
:mod:`ovf_pin.geometry._certificate_kernel` computes: the witness of a configuration from a
distance pass, the per-body and per-pair motion bounds and the per-pair test. It reads the
checker's :class:`~ovf_pin.geometry._certificate_kernel.WitnessLayout` and nothing else, so a
test can check that the compiled loops give the same numbers (to rounding: the matrix products
here go through BLAS, which sums in its own order).
"""

from __future__ import annotations

import math

import numpy as np

_SQRT2 = math.sqrt(2.0)


def _sizes(checker):
    layout = checker._layout
    dim, n, n_links, n_spheres, n_blocks, n_pairs, n_bp, dist_row, points_row = (
        int(x) for x in layout.sizes
    )
    return layout, dim, n, n_links, n_spheres, n_blocks, n_pairs, n_bp, dist_row, points_row


def witness(checker, data, results) -> tuple[float, np.ndarray]:
    """(clearance [m], W) of the configuration a distance pass placed in ``data``."""
    layout, dim, _, _, _, n_blocks, n_pairs, n_bp, dist_row, points_row = _sizes(checker)
    blocks_j, points_j, ee_joint, ee_local = checker.witness_joints
    w = np.empty(checker.witness_shape)
    h = np.array([data.oMi[j].homogeneous for j in blocks_j]).reshape(n_blocks, 4, 4)
    rot = h[:, :3, :3]
    blocks = w[:dist_row].reshape(n_blocks, dim + 1, dim)
    centers = h[:, :3, 3] + (rot @ layout.block_centers[:, :, None])[:, :, 0]
    blocks[:, 0] = centers[:, :dim]
    blocks[:, 1:] = rot if dim == 3 else rot[:, :2] @ layout.block_rot0_t
    flat = w[dist_row:points_row].reshape(-1)
    flat[n_bp:] = math.inf
    d = np.array([r.min_distance for r in results])
    assert d.shape == (n_pairs,)
    clearance = math.inf
    if n_bp:
        flat[:n_bp] = np.minimum.reduceat(d[layout.bp_order], layout.bp_starts)
        clearance = float(flat[:n_bp].min())
    points = [data.oMi[j].translation[:dim] for j in points_j]
    points.append(data.oMi[ee_joint].act(ee_local)[:dim])
    w[points_row:] = points
    return clearance, w


def body_motion_bounds(checker, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
    """Per body, |Δc| + rho ||ΔR||_2 (spheres) or the end points' motion (+ r ||ΔR||_2)."""
    layout, dim, n, n_links, n_spheres, n_blocks, _, _, dist_row, points_row = _sizes(checker)
    d = w_b[points_row:] - w_a[points_row:]
    dp = np.sqrt(np.einsum("ij,ij->i", d, d))
    out = np.empty(n_links + n_spheres)
    blocks_a = w_a[:dist_row].reshape(n_blocks, dim + 1, dim)
    blocks_b = w_b[:dist_row].reshape(n_blocks, dim + 1, dim)
    dc = np.linalg.norm(blocks_b[:, 0] - blocks_a[:, 0], axis=1)
    rot = np.linalg.norm(blocks_b[:, 1:] - blocks_a[:, 1:], axis=(1, 2)) / _SQRT2
    if n_links:
        out[:n] = np.maximum(dp[:-1], dp[1:])
        if n_blocks > n_spheres:
            out[:n] += layout.link_radius * rot[n_spheres:]
    out[n_links:] = dc[:n_spheres] + layout.sphere_radii * rot[:n_spheres]
    return out


def relative_bounds(checker, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
    """Per body pair, the motion of the second body's points in the first's frame (inf: world)."""
    layout, dim, _, _, n_spheres, n_blocks, _, n_bp, dist_row, points_row = _sizes(checker)
    out = np.full(n_bp, math.inf)
    blocks_a = w_a[:dist_row].reshape(n_blocks, dim + 1, dim)
    blocks_b = w_b[:dist_row].reshape(n_blocks, dim + 1, dim)
    if len(layout.rs_pair):
        f, g = layout.rs_frame, layout.rs_block
        turned = []
        for blocks in (blocks_a, blocks_b):
            c, rot = blocks[:, 0], blocks[:, 1:]
            rot_t = rot[f].transpose(0, 2, 1)
            c_rel = (rot_t @ (c[g] - c[f])[:, :, None])[:, :, 0]  # R_f^T (c_g - c_f)
            turned.append((c_rel, rot_t @ rot[g]))
        moved = np.linalg.norm(turned[1][0] - turned[0][0], axis=1)
        spin = np.linalg.norm(turned[1][1] - turned[0][1], axis=(1, 2)) / _SQRT2
        out[layout.rs_pair] = moved + layout.rs_radius * spin
    if len(layout.rl_pair):
        f, k = layout.rl_frame, layout.rl_link
        ends = []
        for w, blocks in ((w_a, blocks_a), (w_b, blocks_b)):
            pts = w[points_row:]
            c, rot = blocks[:, 0], blocks[:, 1:]
            rot_t = rot[f].transpose(0, 2, 1)
            ends.append(
                (
                    (rot_t @ (pts[k] - c[f])[:, :, None])[:, :, 0],
                    (rot_t @ (pts[k + 1] - c[f])[:, :, None])[:, :, 0],
                )
            )
        rel = np.maximum(
            np.linalg.norm(ends[1][0] - ends[0][0], axis=1),
            np.linalg.norm(ends[1][1] - ends[0][1], axis=1),
        )
        if n_blocks > n_spheres:
            g = n_spheres + k
            ra = blocks_a[f, 1:].transpose(0, 2, 1) @ blocks_a[g, 1:]
            rb = blocks_b[f, 1:].transpose(0, 2, 1) @ blocks_b[g, 1:]
            rel = rel + layout.link_radius * np.linalg.norm(rb - ra, axis=(1, 2)) / _SQRT2
        out[layout.rl_pair] = rel
    return out


def pair_motion_bounds(checker, w_a: np.ndarray, w_b: np.ndarray) -> np.ndarray:
    """Per body pair, min(sum of both bodies' bounds, the relative motion)."""
    layout = checker._layout
    bounds = np.append(body_motion_bounds(checker, w_a, w_b), 0.0)  # last: the world
    out = bounds[layout.bp_a] + bounds[layout.bp_b]
    return np.minimum(out, relative_bounds(checker, w_a, w_b))


def certifies(checker, w_a: np.ndarray, w_b: np.ndarray, margin: float) -> bool:
    """margin * bound_p < d_p(a) + d_p(b) for every body pair p."""
    need = margin * pair_motion_bounds(checker, w_a, w_b)
    return bool(np.all(need < checker.pair_distances(w_a) + checker.pair_distances(w_b)))
