"""The order in which OVF tries the 2^m γ sets when ``gamma_order="geometric"``.

Beyond the paper (issue 13, item 5): which targets are solved does not depend on the order, a
target still counts as solved if any set solves it, but trying the likely sets first saves
the attempts of the failing ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["geometric_gamma_order"]


def geometric_gamma_order(
    sets: Sequence[tuple[int, ...]],
    start: Sequence[float],
    target: Sequence[float],
    centers: Sequence[Sequence[float]],
) -> list[tuple[int, ...]]:
    """The 2^m γ sets, the likely ones first: the side of each obstacle the straight line favours.

    For obstacle i with centre C_i, s_i is the signed distance of C_i from the line
    P_ee(0) -> P_T (positive to its left, d x (C_i - P_ee(0)) > 0 about z). The line passes
    to the right of an obstacle on its left, which the arm's closest point does by turning
    counter-clockwise around it: γ_i = +1 (ζ̂ = η̂ turned +90°, eq. 27); and γ_i = -1 for an
    obstacle on the right. That set comes first; the others follow by the summed |s_i| of the
    obstacles they flip (flipping an obstacle the line passes close to is cheap), ties in the
    order of eq. (29). Planar (x, y) positions; in 3D only x, y are read.

    Args:
        sets: The 2^m γ sets in the order of eq. (29).
        start: P_ee(0) (dim,) [m], world frame.
        target: P_T (dim,) [m], world frame.
        centers: Obstacle centres (m, dim) [m], world frame.
    """
    dx, dy = target[0] - start[0], target[1] - start[1]
    norm = math.hypot(dx, dy) or 1.0
    offsets = [(dx * (c[1] - start[1]) - dy * (c[0] - start[0])) / norm for c in centers]
    favoured = [1 if s > 0.0 else -1 for s in offsets]

    def cost(item: tuple[int, tuple[int, ...]]) -> tuple[float, int]:
        z, gammas = item
        flipped = sum(abs(s) for s, g, f in zip(offsets, gammas, favoured, strict=True) if g != f)
        return flipped, z

    return [g for _, g in sorted(enumerate(sets), key=cost)]
