"""Momentum and dynamics of the free-floating system: eq. (9), ABA (eq. 23) and its RKMK4 step."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ovf_pin.errors import ConfigurationError
from ovf_pin.model._numeric import _vec
from ovf_pin.model.states import Momentum

__all__ = ["DynamicsMixin"]


class DynamicsMixin:
    """The momentum and dynamics methods of :class:`~ovf_pin.model.FreeFloatingRobot`."""

    # ------------------------------------------------------------------ momentum
    def momentum(self, q: np.ndarray, v: np.ndarray) -> Momentum:
        """Total linear momentum and angular momentum about the world origin, eq. (9)."""
        q = _vec(q, self.nq, "configuration q")
        v = _vec(v, self.nv, "velocity v")
        model, data = self.model, self._data
        hg = pin.computeCentroidalMomentum(model, data, q, v)
        lin = hg.linear.copy()
        ang = hg.angular + np.cross(data.com[0], lin)
        return Momentum(lin, ang)

    def link_momentum_scale(self, q: np.ndarray, v: np.ndarray) -> float:
        """Sum over the arm links of m_i |v_ci| [kg m/s]: the scale of momenta that cancel.

        Used to state momentum-conservation bounds relative to what the links carry.
        """
        model, data = self.model, self._data
        pin.forwardKinematics(model, data, q, v)
        total = 0.0
        for j in self._joint_ids:
            inertia = model.inertias[j]
            vel = data.v[j]  # local frame of joint j
            v_com = vel.linear + np.cross(vel.angular, inertia.lever)
            total += inertia.mass * float(np.linalg.norm(v_com))
        return total

    def max_reach_from_com(self) -> float:
        """Upper bound [m] on |P_ee - c| over all configurations, c the system CoM.

        At zero momentum c stays fixed, so a target farther than this from c is unreachable.
        Virtual-manipulator construction (Vafa and Dubowsky): P_ee - c = sum_k R_k W_k with
        body-fixed W_k = a_k (sum_{i<=k} m_i) / M - (m_k / M) l_k (a_k: joint k+1 origin in
        body k, l_k: body k's CoM), W_n = e - (m_n / M) l_n (e: end-effector point), so
        |P_ee - c| <= sum_k |W_k|. Joint limits are ignored (it is a bound). Infinite if the
        arm has a prismatic joint.
        """
        model = self.model
        # Arm joints are 1-DoF: revolute (JointModelR*) or prismatic (JointModelP*).
        if any(model.joints[j].shortname().startswith("JointModelP") for j in self._joint_ids):
            return float("inf")
        total = self.total_mass
        bodies = [1, *self._joint_ids]  # base joint then arm joints
        reach = 0.0
        cumulative = 0.0
        for k, jid in enumerate(bodies):
            inertia = model.inertias[jid]
            cumulative += inertia.mass
            if k < len(bodies) - 1:
                a_k = model.jointPlacements[bodies[k + 1]].translation
                w = a_k * (cumulative / total) - (inertia.mass / total) * inertia.lever
            else:
                w = self._ee_local - (inertia.mass / total) * inertia.lever
            reach += float(np.linalg.norm(w))
        return reach

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """System centre of mass (3,) [m], world frame."""
        q = _vec(q, self.nq, "configuration q")
        return pin.centerOfMass(self.model, self._data, q).copy()

    # ------------------------------------------------------------------ dynamics
    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Accelerations (nv,) from eq. (23) with zero base wrench and joint torques ``u`` (n,).

        Computed by ABA; the base part is the time derivative of the base-frame base velocity.
        """
        q = _vec(q, self.nq, "configuration q", finite=False)
        v = _vec(v, self.nv, "velocity v", finite=False)
        u = _vec(u, self.n_joints, "joint torques u", finite=False)
        tau = np.zeros(self.nv)
        tau[self.nb :] = u
        return pin.aba(self.model, self._data, q, v, tau).copy()

    def rk4_step(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the state by ``dt`` [s] with torques ``u`` (n,) [N m] held constant.

        Fourth-order Runge-Kutta on the configuration manifold (Runge-Kutta-Munthe-Kaas): the
        configuration is q exp(Omega) with Omega' = Jr(Omega)^-1 v, Jr the right Jacobian of
        ``pin.integrate``; the velocity is integrated as a vector. Base-frame velocity stages
        are thereby mapped consistently, which keeps the base pose fourth-order accurate.

        Returns:
            (q_next (nq,), v_next (nv,)); NaN where the stages are not finite (the motion
            diverged).

        Raises:
            ConfigurationError: ``q``, ``v`` or ``u`` of the wrong length or not finite, or
                ``dt`` not a positive finite time.
        """
        q = _vec(q, self.nq, "configuration q", finite=False)
        v = _vec(v, self.nv, "velocity v", finite=False)
        u = _vec(u, self.n_joints, "joint torques u", finite=False)
        if not (isinstance(dt, (int, float, np.floating)) and 0.0 < dt < float("inf")):
            raise ConfigurationError(f"time step dt must be a positive finite time [s], got {dt!r}")
        from ovf_pin.model._dynamics_kernel import rk4_step  # numba, loaded on first use

        try:
            return rk4_step(self, q, v, u, float(dt))
        except np.linalg.LinAlgError:  # a stage that is not finite: the motion diverged
            return np.full(self.nq, np.nan), np.full(self.nv, np.nan)
