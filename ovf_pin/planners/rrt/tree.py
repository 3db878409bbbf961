"""The grown RRT tree: its vertex arrays, the path to a vertex, its NPZ file."""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovf_pin.errors import PlanningInputError, TrajectoryError

__all__ = ["RRTTree"]


@dataclass
class RRTTree:
    """A tree of states grown from the initial state.

    Attributes:
        joints: Joint positions (N, n) of the vertices [rad].
        q: Full configurations (N, nq), base pose propagated along the tree path.
        parent: Parent index (N,), -1 for the root.
        ee: End-effector positions (N, dim) [m], world frame.
        cost: Joint-space path length from the root (N,) [rad].
        samples: Samples drawn to grow it.
        rejected: Samples whose edge was rejected (collision or not certified).
        build_time_s: Wall time of the growth [s], less the time spent compiling kernels.
        seed: The seed it was grown with.
        fingerprint: Hash of the robot, initial state and enlarged obstacles it was grown
            for; :meth:`RRTPlanner.use_tree` refuses a tree of another problem.
    """

    joints: np.ndarray
    q: np.ndarray
    parent: np.ndarray
    ee: np.ndarray
    cost: np.ndarray
    samples: int = 0
    rejected: int = 0
    build_time_s: float = 0.0
    seed: int = 0
    fingerprint: str = ""

    def __len__(self) -> int:
        return int(self.parent.shape[0])

    def path(self, index: int) -> np.ndarray:
        """Vertex indices from the root to ``index``."""
        if not 0 <= index < len(self):
            raise PlanningInputError(f"vertex {index} not in 0..{len(self) - 1}")
        out = [index]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return np.array(out[::-1])

    def nearest_ee(self, target: np.ndarray) -> tuple[int, float]:
        """The vertex whose end effector is nearest ``target``, and that distance [m]."""
        diff = self.ee - target
        d2 = np.einsum("ij,ij->i", diff, diff)
        i = int(np.argmin(d2))
        return i, float(math.sqrt(d2[i]))

    def save(self, path: str | Path) -> Path:
        """Write the tree to an NPZ file."""
        path = Path(path)
        with path.open("wb") as fh:  # a file object: np.savez would append ".npz" to a name
            np.savez(
                fh,
                joints=self.joints,
                q=self.q,
                parent=self.parent,
                ee=self.ee,
                cost=self.cost,
                stats=np.array([self.samples, self.rejected, self.seed]),
                build_time_s=self.build_time_s,
                fingerprint=self.fingerprint,
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> RRTTree:
        """Read a tree written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                samples, rejected, seed = (int(x) for x in data["stats"])
                return cls(
                    data["joints"],
                    data["q"],
                    data["parent"],
                    data["ee"],
                    data["cost"],
                    samples,
                    rejected,
                    float(data["build_time_s"]),
                    seed,
                    str(data["fingerprint"]) if "fingerprint" in data else "",
                )
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise TrajectoryError(f"{path}: not an RRT tree file ({exc})") from None
