"""Kinematics of the robot: points, Jacobians and the zero-momentum base map G (eqs. 4-16)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_vector
from ovf_pin.errors import ConfigurationError
from ovf_pin.model._numeric import _solve, _vec
from ovf_pin.model.states import LinkPoint

if TYPE_CHECKING:
    from ovf_pin.model.robot import FreeFloatingRobot

__all__ = ["Kinematics", "KinematicsMixin"]


class Kinematics:
    """Everything of a configuration that depends on ``q`` alone, computed once.

    Built by :meth:`FreeFloatingRobot.kinematics`. It owns copies of what it needs, so it stays
    valid when the robot is used for other configurations afterwards.

    Attributes:
        q: The configuration (nq,).
        points: World positions (n+1, dim) of the joints P_1..P_n then the end effector P_ee
            (eq. 4) [m].
        reaction: The zero-momentum base map G (nb, n) with v_b = G theta_dot, i.e.
            G = -M_bb^-1 M_bm (eq. 15); v_b in Pinocchio's base-frame convention.
    """

    __slots__ = ("_jac", "_robot", "points", "q", "reaction")

    def __init__(self, robot: FreeFloatingRobot, q: np.ndarray):
        model, data = robot.model, robot._data
        self._robot = robot
        self.q = np.array(q, dtype=float)
        pin.computeJointJacobians(model, data, q)  # also does forward kinematics
        self._jac = data.J.copy()  # (6, nv) spatial columns, world frame, at the world origin
        self.points = robot._points_from(data)
        self.reaction = robot._reaction_from_crba(q)

    @property
    def ee(self) -> np.ndarray:
        """End-effector position P_ee (dim,) [m], world frame."""
        return self.points[-1]

    def segments(self) -> np.ndarray:
        """Link segments (n, 2, dim): row k is [P_k, P_k+1] in the world frame [m]."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)

    def point(self, where: LinkPoint) -> np.ndarray:
        """World position (dim,) of a point on a link [m]."""
        self._robot._check_link(where.link)
        k = where.link
        return self.points[k] + where.s * (self.points[k + 1] - self.points[k])

    def point_jacobian(self, where: LinkPoint | None = None) -> np.ndarray:
        """Fixed-base-style Jacobian of a point, all of ``v`` (dim, nv), world frame.

        The linear velocity of the point is ``J @ v`` [m/s] for the full velocity ``v`` (base
        part in the base frame). Columns of joints after the point's link are zero.

        Args:
            where: The point; ``None`` for the end effector.
        """
        robot = self._robot
        if where is None:
            p = self.points[-1]
            last = robot.n_joints - 1
        else:
            p = self.point(where)
            last = where.link
        jac = self._jac
        d = robot.dim
        # v_p = v_O + omega x p for each spatial column [v_O; omega] at the world origin.
        lin = jac[:3]
        ang = jac[3:]
        if d == 2:
            out = lin[:2].copy()
            out[0] -= ang[2] * p[1]
            out[1] += ang[2] * p[0]
        else:
            out = lin + np.cross(ang.T, p).T
        out[:, robot.nb + last + 1 :] = 0.0
        return out

    def generalized_jacobian(self, where: LinkPoint | None = None) -> np.ndarray:
        """Generalized (dynamic) Jacobian J_D (dim, n) of a point, eq. (16), world frame.

        ``J_D @ theta_dot`` is the point's linear velocity [m/s] when the system moves at zero
        momentum: J_D = J_m + J_b G = J_m - J_b M_bb^-1 M_bm. Through the base reaction every
        joint moves the point, so columns of joints after the point's link are not zero.

        Args:
            where: The point; ``None`` for the end effector.
        """
        nb = self._robot.nb
        jac = self.point_jacobian(where)
        return jac[:, nb:] + jac[:, :nb] @ self.reaction


class KinematicsMixin:
    """The kinematics methods of :class:`~ovf_pin.model.FreeFloatingRobot`."""

    def kinematics(self, q: np.ndarray) -> Kinematics:
        """Forward kinematics, joint Jacobians and the zero-momentum map at ``q``."""
        q = _vec(q, self.nq, "configuration q")
        return Kinematics(self, q)

    def points(self, q: np.ndarray) -> np.ndarray:
        """World positions (n+1, dim) of the joints P_1..P_n and the end effector [m], eq. (4)."""
        return self.kinematics(self.check_q(q)).points

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position P_ee (dim,) [m], world frame."""
        return self.points(q)[-1]

    def ee_rotation(self, q: np.ndarray) -> np.ndarray:
        """Orientation R_ee (3, 3) of the end-effector frame ``ee_frame`` in the world frame."""
        q = self.check_q(q)
        data = self.__dict__.setdefault("_rotation_data", self.model.createData())
        pin.forwardKinematics(self.model, data, q)
        return data.oMi[self._ee_joint].rotation @ self._ee_rotation_local

    def link_segments(self, q: np.ndarray) -> np.ndarray:
        """Link segments (n, 2, dim): row k is [P_k, P_k+1] [m], world frame."""
        return self.kinematics(self.check_q(q)).segments()

    def link_point_local(self, where: LinkPoint) -> np.ndarray:
        """Position (3,) of a point on link ``where.link`` in that link's joint frame [m]."""
        self._check_link(where.link)
        return where.s * self._segment_end_local[where.link]

    def joint_id(self, link: int) -> int:
        """Pinocchio joint index of the joint at the start of link ``link``."""
        self._check_link(link)
        return self._joint_ids[link]

    def _check_link(self, link: int) -> None:
        if not 0 <= link < self.n_joints:
            raise ConfigurationError(f"link index {link} not in 0..{self.n_joints - 1}")

    def zero_momentum_base_velocity(self, q: np.ndarray, joint_rates: np.ndarray) -> np.ndarray:
        """Base velocity (nb,) that keeps the total momentum at zero, eq. (15).

        v_b = -M_bb^-1 M_bm theta_dot, in Pinocchio's convention (base frame).
        """
        q = self.check_q(q)
        rates = as_vector(joint_rates, self.n_joints, "joint rates")
        return self.kinematics(q).reaction @ rates

    def generalized_jacobian(self, q: np.ndarray, where: LinkPoint | None = None) -> np.ndarray:
        """Generalized Jacobian J_D (dim, n) of the end effector or of a point on a link, eq. (16).

        See :meth:`Kinematics.generalized_jacobian`.
        """
        q = self.check_q(q)
        if where is not None:
            self._check_link(where.link)
        return self.kinematics(q).generalized_jacobian(where)

    def _points_from(self, data: pin.Data) -> np.ndarray:
        """P_1..P_n and P_ee (n+1, dim) [m] from ``data`` after forward kinematics."""
        d = self.dim
        pts = np.empty((self.n_joints + 1, d))
        for k, jid in enumerate(self._joint_ids):
            pts[k] = data.oMi[jid].translation[:d]
        pts[-1] = data.oMi[self._ee_joint].act(self._ee_local)[:d]
        return pts

    def reaction(self, joints: np.ndarray) -> np.ndarray:
        """Zero-momentum base map G (nb, n) = -M_bb^-1 M_bm at joint positions ``joints``.

        In the base-frame convention M does not depend on the base pose, so G depends on the
        joints alone.
        """
        q = self._scratch_q  # any base pose will do
        q[self.nbq :] = joints
        return self._reaction_from_crba(q)

    def _reaction_from_crba(self, q: np.ndarray) -> np.ndarray:
        """G = -M_bb^-1 M_bm at q. Pinocchio's Python crba returns the full symmetric M."""
        M = pin.crba(self.model, self._data, q)
        nb = self.nb
        return -_solve(M[:nb, :nb], M[:nb, nb:])

    def propagate(
        self,
        q: np.ndarray,
        joints_to: np.ndarray,
        reaction_from: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Move the joints along the straight segment to ``joints_to`` at zero momentum.

        The base follows the zero-momentum relation v_b = G(θ) θ̇ (eq. 15); its pose depends on
        the joint path, not on its timing. One RKMK4 step over the segment (parameter s in
        [0, 1], θ̇ = Δθ; :func:`~ovf_pin.model.propagation.propagate_segment`): split long
        segments for accuracy (the error is O(|Δθ|^5)).

        Args:
            q: Start configuration (nq,).
            joints_to: Joint positions (n,) at the end of the segment.
            reaction_from: G at the start joints if already known (saves one CRBA).

        Returns:
            (q at the end (nq,), G at the end joints (nb, n)).

        Raises:
            ConfigurationError: A singular base inertia or RKMK Jacobian on the way.
        """
        from ovf_pin.model.propagation import propagate_segment  # numba, loaded on first use

        joints_to = np.asarray(joints_to, dtype=float)
        g_a = self.reaction(q[self.nbq :]) if reaction_from is None else reaction_from
        try:
            return propagate_segment(self.model, self._data, self._scratch_q, q, joints_to, g_a)
        except ZeroDivisionError:
            raise ConfigurationError(
                f"singular base inertia or RKMK Jacobian between joints "
                f"{q[self.nbq :].tolist()} and {joints_to.tolist()}"
            ) from None
