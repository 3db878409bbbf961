"""Whether two boxes (planar rectangles or spatial boxes) overlap: separating-axis test.

Two convex polytopes are disjoint exactly when some axis separates their projections. For
oriented boxes the candidate axes are the face normals of both (2 + 2 in the plane, 3 + 3 in
space) and, in space, the 9 cross products of their edge directions.
"""

from __future__ import annotations

import itertools

import numpy as np

from ovf_pin.obstacles import Box

__all__ = ["boxes_overlap"]


def _radius(box: Box, axis: np.ndarray) -> float:
    """Half length of the projection of ``box`` on ``axis``."""
    return float(np.sum(box.half_size * np.abs(box.rotation.T @ axis)))


def boxes_overlap(a: Box, b: Box) -> bool:
    """Whether the closed boxes ``a`` and ``b`` (same dimension) share a point.

    Raises:
        ValueError: If one is planar and the other spatial.
    """
    if a.dim != b.dim:
        raise ValueError(f"cannot compare a {a.dim}D box with a {b.dim}D box")
    axes = [a.rotation[:, k] for k in range(a.dim)] + [b.rotation[:, k] for k in range(b.dim)]
    if a.dim == 3:
        for i, j in itertools.product(range(3), range(3)):
            c = np.cross(a.rotation[:, i], b.rotation[:, j])
            norm = float(np.linalg.norm(c))
            if norm > 1e-9:  # parallel edges: the face normals already cover it
                axes.append(c / norm)
    gap = b.center - a.center
    return all(abs(float(gap @ axis)) <= _radius(a, axis) + _radius(b, axis) for axis in axes)
