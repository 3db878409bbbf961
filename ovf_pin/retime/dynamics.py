"""The free-floating dynamics seen by the joints at zero momentum and zero base wrench."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ovf_pin.errors import TrajectoryError

if TYPE_CHECKING:
    from ovf_pin.model import FreeFloatingRobot

__all__ = ["ReducedDynamics"]


class ReducedDynamics:
    """The free-floating dynamics seen by the joints at zero momentum and zero base wrench.

    With M = [[M_bb, M_bm], [M_mb, M_mm]] (``pin.crba``, base-frame base velocity) and
    c(q, v) = ``pin.nonLinearEffects`` (gravity is zero):

        G = -M_bb^-1 M_bm                       (eq. 15, v_b = G θ̇)
        H* = M_mm - M_mb M_bb^-1 M_bm            (n, n) [kg m^2]
        τ = H* θ̈ + c_m - M_mb M_bb^-1 c_b       at v = [G θ̇; θ̇]  [N m]

    It owns a ``pin.Data`` of its own, so it does not disturb the robot's.

    Args:
        robot: The robot (its ``model`` is read, never written).
    """

    def __init__(self, robot: FreeFloatingRobot):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.nb = robot.nb
        self.nbq = robot.nbq
        self.n = robot.n_joints
        self._q = pin.neutral(self.model)

    def _config(self, theta: np.ndarray) -> np.ndarray:
        q = self._q
        q[self.nbq :] = theta
        return q

    def _mass_and_solve(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M (nv, nv) at θ (Pinocchio's Python crba fills the whole matrix), M_bb^-1 M_bm."""
        M = pin.crba(self.model, self.data, self._config(theta))
        nb = self.nb
        return M, _solve(M[:nb, :nb], M[:nb, nb:])

    def reaction(self, theta: np.ndarray) -> np.ndarray:
        """G (nb, n) with v_b = G θ̇ (base-frame base velocity), eq. (15)."""
        return -self._mass_and_solve(np.asarray(theta, dtype=float))[1]

    def mass(self, theta: np.ndarray) -> np.ndarray:
        """H*(θ) (n, n) [kg m^2 or kg]: the joint-space inertia at zero base wrench."""
        M, bb_bm = self._mass_and_solve(np.asarray(theta, dtype=float))
        nb = self.nb
        return M[nb:, nb:] - M[nb:, :nb] @ bb_bm

    def inverse(self, theta: np.ndarray, rates: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Joint torques τ (n,) [N m] for joint accelerations ``acc`` at zero momentum.

        Args:
            theta: Joint positions (n,) [rad].
            rates: Joint rates θ̇ (n,) [rad/s]; the base moves at v_b = G θ̇.
            acc: Joint accelerations θ̈ (n,) [rad/s^2].
        """
        theta = np.asarray(theta, dtype=float)
        rates = np.asarray(rates, dtype=float)
        acc = np.asarray(acc, dtype=float)
        M, bb_bm = self._mass_and_solve(theta)
        nb = self.nb
        v = np.concatenate([-bb_bm @ rates, rates])
        c = pin.nonLinearEffects(self.model, self.data, self._config(theta), v)
        a_b = -bb_bm @ acc - _solve(M[:nb, :nb], c[:nb])
        return M[nb:, :nb] @ a_b + M[nb:, nb:] @ acc + c[nb:]

    def path_coefficients(
        self, theta: np.ndarray, d1: np.ndarray, d2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """a = H* θ', b = H* θ'' + c*(θ, θ') (n,): τ = a s̈ + b ṡ² along a path θ(s)."""
        M, bb_bm = self._mass_and_solve(theta)
        nb = self.nb
        h = M[nb:, nb:] - M[nb:, :nb] @ bb_bm
        v = np.concatenate([-bb_bm @ d1, d1])
        c = pin.nonLinearEffects(self.model, self.data, self._config(theta), v)
        c_star = c[nb:] - M[nb:, :nb] @ _solve(M[:nb, :nb], c[:nb])
        return h @ d1, h @ d2 + c_star


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b for a small dense matrix (LAPACK dgesv, little overhead)."""
    _, _, x, info = _dgesv(a, b)
    if info != 0:
        raise TrajectoryError(f"singular base inertia in the reduced dynamics (LAPACK {info})")
    return x
