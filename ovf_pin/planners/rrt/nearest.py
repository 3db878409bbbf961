"""Nearest vertex in the joint space: a KD-tree rebuilt now and then plus a brute-force buffer."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ovf_pin.planners import _rrt_kernel

#: Vertices added before the joint-space KD-tree is rebuilt (they are searched by brute force
#: until then): a rebuild costs O(N log N), the brute force O(buffer) per sample; at 100 000
#: case-1 vertices 4096 spends about as much on each, ~1 s in all, against ~3 s with 1000.
_REBUILD_EVERY = 4096


class _NearestIndex:
    """Nearest neighbour in the joint space: a KD-tree rebuilt now and then plus a buffer.

    Vertices [0, indexed) are in the KD-tree, [indexed, count) in a buffer searched by brute
    force. Samples are queried against the KD-tree in blocks (:meth:`prefetch`): one
    ``cKDTree.query`` for many samples instead of one call per sample, the answer unchanged.
    """

    def __init__(self, points: np.ndarray, rebuild_every: int | None = None):
        self._points = points  # (capacity, n), rows [0, count) valid
        self._count = 0
        self._indexed = 0
        self._kd: cKDTree | None = None
        self._rebuild_every = _REBUILD_EVERY if rebuild_every is None else int(rebuild_every)
        self._block: np.ndarray | None = None  # samples (B, n) prefetched against the KD-tree
        self._block_d2: list[float] = []
        self._block_i: list[int] = []
        self._block_kd: cKDTree | None = None

    def add(self, count: int) -> None:
        self._count = count
        if count - self._indexed >= self._rebuild_every:
            # Unbalanced, uncompacted: built about twice as fast; the nearest vertex and its
            # distance are the same (exact search either way).
            self._kd = cKDTree(self._points[:count], balanced_tree=False, compact_nodes=False)
            self._indexed = count

    def prefetch(self, block: np.ndarray) -> None:
        """Remember the samples (B, n) that :meth:`nearest_in_block` will be asked about."""
        self._block = block
        self._block_kd = None

    def block_answers(self, j: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """The KD-tree's nearest vertex and squared distance (B,) for rows >= j of the block.

        For :func:`~ovf_pin.planners._rrt_kernel.grow_block`: the numbers
        :meth:`nearest_in_block` starts from (re-queried when the KD-tree was rebuilt), and
        whether there is a KD-tree yet.
        """
        if self._kd is None:
            return np.zeros(len(self._block), np.int64), np.zeros(len(self._block)), False
        if self._requery(j):
            self._answers = (
                np.array(self._block_i, dtype=np.int64),
                np.array(self._block_d2, dtype=float),
            )
        return (*self._answers, True)

    def _requery(self, j: int) -> bool:
        """Query rows >= j of the block again if the KD-tree was rebuilt; whether it was."""
        if self._block_kd is self._kd:
            return False
        d, i = self._kd.query(self._block[j:])
        self._block_d2 = [0.0] * j + [float(x) ** 2 for x in d]
        self._block_i = [0] * j + i.tolist()
        self._block_kd = self._kd
        return True

    def nearest_in_block(self, j: int) -> int:
        """Nearest vertex to row ``j`` of the prefetched block (same answer as a single query)."""
        best_i, best_d = -1, math.inf
        if self._kd is not None:
            self._requery(j)
            best_i, best_d = self._block_i[j], self._block_d2[j]
        lo, hi = self._indexed, self._count
        if hi > lo:
            k = _rrt_kernel.nearest_row(self._points, lo, hi, self._block[j], best_d)
            if k >= 0:
                best_i = k
        return best_i
