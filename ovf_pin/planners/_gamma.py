"""The γ sets OVF tries, as lazy sequences: eq. (29)'s order and the geometric order.

With m obstacles there are 2^m γ sets; OVF tries them in order until one succeeds, so it
usually needs a handful. Both orders are generated on demand: set k of eq. (29) is computed
from k, and the geometric order (``gamma_order="geometric"``, beyond the paper) is produced by
a best-first enumeration of subset sums, so neither ever holds 2^m sets (m = 30 obstacles is
10^9 sets). Which targets are solved does not depend on the order, a target still counts as
solved if any set solves it, but trying the likely sets first saves the attempts of the
failing ones.
"""

from __future__ import annotations

import heapq
import math
import sys
from collections.abc import Iterator, Sequence
from typing import Any, overload

__all__ = ["GammaSequence", "geometric_gamma_order", "paper_gamma_order"]

#: Relative error bound of a left-to-right float sum of m non-negative terms is (m - 1) u
#: (u = 2^-53); with fsum's rounding this margin is more than enough for m below 10^6.
_SUM_SLACK = 4.0 * sys.float_info.epsilon


def _paper_set(k: int, m: int) -> tuple[int, ...]:
    """Set z = k + 1 of eq. (29): bit i - 1 of k is 1 for γ_i = +1, 0 for γ_i = -1."""
    return tuple(1 if k >> i & 1 else -1 for i in range(m))


class GammaSequence(Sequence[tuple[int, ...]]):
    """A read-only sequence of γ sets (tuples of ±1, one per obstacle) computed on demand.

    Indexing and iteration produce the sets in order. An order that has a formula for set k
    (eq. 29) computes it on each access; otherwise the sets already produced are kept, so
    memory grows with the sets actually looked at, not with 2^m. ``len()`` is the number of
    sets (2^m, or ``limit`` if smaller); for m >= 63, where 2^m exceeds what ``len()`` can
    return, it is capped at ``sys.maxsize`` (no run could try that many).

    Args:
        m: Number of obstacles.
        produce: A function returning a fresh iterator over the sets in order.
        limit: Keep only the first ``limit`` sets (``None``: all 2^m).
        at: A function of the index giving the set directly (then nothing is kept).
    """

    def __init__(self, m: int, produce: Any, limit: int | None = None, at: Any = None):
        self.m = int(m)
        self._at = at
        total = 1 << self.m
        self._len = min(total if limit is None else min(total, int(limit)), sys.maxsize)
        self._produce = produce
        self._iter: Iterator[tuple[int, ...]] | None = None
        self._done: list[tuple[int, ...]] = []

    def __len__(self) -> int:
        return self._len

    def _fill(self, k: int) -> None:
        """Produce the sets up to index k (inclusive)."""
        if self._iter is None:
            self._iter = iter(self._produce())
        while len(self._done) <= k:
            self._done.append(next(self._iter))

    @overload
    def __getitem__(self, index: int) -> tuple[int, ...]: ...

    @overload
    def __getitem__(self, index: slice) -> list[tuple[int, ...]]: ...

    def __getitem__(self, index: int | slice) -> Any:
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(self._len))]
        k = int(index)
        if k < 0:
            k += self._len
        if not 0 <= k < self._len:
            raise IndexError(f"γ set index {index} out of range for {self._len} sets")
        if self._at is not None:
            return self._at(k)
        self._fill(k)
        return self._done[k]

    def __iter__(self) -> Iterator[tuple[int, ...]]:
        if self._at is not None:
            yield from (self._at(k) for k in range(self._len))
            return
        k = 0
        while k < self._len:
            yield self[k]
            k += 1

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or isinstance(other, (str, bytes)):
            return NotImplemented
        if len(self) != len(other):
            return False
        return all(a == tuple(b) for a, b in zip(self, other, strict=True))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        shown = ", ".join(str(s) for s in self._done[:4])
        return f"GammaSequence(m={self.m}, {self._len} sets; first produced: [{shown}])"


def paper_gamma_order(m: int, limit: int | None = None) -> GammaSequence:
    """The 2^m γ sets in the order of Algorithm 1 (eq. 29), computed on demand.

    Set z (1-based) is γ_i = (-1)^floor((z + 2^(i-1) - 1) / 2^(i-1)): binary counting of
    z - 1 with -1 for a 0 bit, obstacle 1 the lowest bit; z = 1 is (-1, ..., -1).

    Args:
        m: Number of obstacles.
        limit: Keep only the first ``limit`` sets (``None``: all 2^m).
    """

    def produce() -> Iterator[tuple[int, ...]]:
        return (_paper_set(k, m) for k in range(1 << m))

    return GammaSequence(m, produce, limit, at=lambda k: _paper_set(k, m))


def _line_offsets(
    start: Sequence[float], target: Sequence[float], centers: Sequence[Sequence[float]]
) -> list[float]:
    """Signed distances s_i [m] of the centres from the line start -> target (left > 0)."""
    dx, dy = target[0] - start[0], target[1] - start[1]
    norm = math.hypot(dx, dy) or 1.0
    return [(dx * (c[1] - start[1]) - dy * (c[0] - start[0])) / norm for c in centers]


def geometric_gamma_order(
    sets: Sequence[tuple[int, ...]] | None,
    start: Sequence[float],
    target: Sequence[float],
    centers: Sequence[Sequence[float]],
    limit: int | None = None,
) -> GammaSequence:
    """The 2^m γ sets, the likely ones first: the side of each obstacle the straight line favours.

    For obstacle i with centre C_i, s_i is the signed distance of C_i from the line
    P_ee(0) -> P_T (positive to its left, d x (C_i - P_ee(0)) > 0 about z). The line passes
    to the right of an obstacle on its left, which the arm's closest point does by turning
    counter-clockwise around it: γ_i = +1 (ζ̂ = η̂ turned +90°, eq. 27); and γ_i = -1 for an
    obstacle on the right. That set comes first; the others follow by their cost, the summed
    |s_i| of the obstacles they flip (flipping an obstacle the line passes close to is cheap),
    summed in obstacle order; ties in the order of eq. (29). Planar (x, y) positions; in 3D
    only x, y are read.

    The order is that of sorting all 2^m sets by (cost, z), produced lazily: a best-first
    enumeration of the subsets of flipped obstacles with |s_i| > 0 by their sum (each popped
    subset spawns "add the next obstacle" and "replace the last by the next", obstacles by
    increasing |s_i|, so no subset is reached twice and sums never decrease), released once
    no subset still to come can cost as little (float summation slack included); the
    obstacles with s_i = 0 cost nothing to flip and are merged in by z. Producing the first
    K sets takes about K log K work and memory, whatever m.

    Args:
        sets: The γ sets in the order of eq. (29) (e.g. :func:`paper_gamma_order`); only
            their count is checked, it must be 2^m. ``None`` skips the check.
        start: P_ee(0) (dim,) [m], world frame.
        target: P_T (dim,) [m], world frame.
        centers: Obstacle centres (m, dim) [m], world frame.
        limit: Keep only the first ``limit`` sets (``None``: all 2^m).

    Raises:
        ValueError: If ``sets`` does not hold 2^m sets.
    """
    m = len(centers)
    if sets is not None and len(sets) != min(1 << m, sys.maxsize):
        raise ValueError(f"expected the 2^{m} γ sets of eq. (29), got {len(sets)}")
    offsets = _line_offsets(start, target, centers)
    favoured = [1 if s > 0.0 else -1 for s in offsets]
    weights = [abs(s) for s in offsets]
    free = [i for i in range(m) if weights[i] == 0.0]  # flipping them costs exactly 0
    costly = sorted((i for i in range(m) if weights[i] != 0.0), key=lambda i: (weights[i], i))
    base_bits = sum(1 << i for i in range(m) if favoured[i] == 1)

    def cost(flipped: Sequence[int]) -> float:
        """The cost as the eager sort computed it: |s_i| summed in obstacle order."""
        return sum(weights[i] for i in sorted(flipped))

    def with_free(flip_bits: int) -> Iterator[int]:
        """k = z - 1 of every set with these costly flips, the free obstacles set all ways."""
        fixed = base_bits ^ flip_bits
        for i in free:
            fixed &= ~(1 << i)
        for t in range(1 << len(free)):
            k = fixed
            for j, i in enumerate(free):
                if t >> j & 1:
                    k |= 1 << i
            yield k

    def produce() -> Iterator[tuple[int, ...]]:
        r = len(costly)
        # Subsets of positions in `costly`, as (sum lower bound, counter, positions).
        frontier: list[tuple[float, int, tuple[int, ...]]] = [(0.0, 0, ())]
        ready: list[tuple[float, int, int]] = []  # (cost, k of the first set, flip bits)
        counter = 1
        while frontier or ready:
            # Release the cheapest ready subsets once nothing still to come can tie them.
            while frontier and (
                not ready or frontier[0][0] * (1.0 - m * _SUM_SLACK) <= ready[0][0]
            ):
                _, _, positions = heapq.heappop(frontier)
                flipped = [costly[p] for p in positions]
                bits = sum(1 << i for i in flipped)
                first = next(with_free(bits))
                heapq.heappush(ready, (cost(flipped), first, bits))
                last = positions[-1] if positions else -1
                if last + 1 < r:
                    grow = (*positions, last + 1)
                    heapq.heappush(frontier, (_exact_sum(weights, costly, grow), counter, grow))
                    counter += 1
                    if positions:
                        swap = (*positions[:-1], last + 1)
                        heapq.heappush(frontier, (_exact_sum(weights, costly, swap), counter, swap))
                        counter += 1
            c = ready[0][0]
            tied = []
            while ready and ready[0][0] == c:
                tied.append(heapq.heappop(ready)[2])
            for k in heapq.merge(*(with_free(bits) for bits in tied)):
                yield _paper_set(k, m)

    return GammaSequence(m, produce, limit)


def _exact_sum(weights: Sequence[float], costly: Sequence[int], positions: Sequence[int]) -> float:
    """The correctly rounded sum of the weights at these positions (monotone in the subset)."""
    return math.fsum(weights[costly[p]] for p in positions)
