"""Configurations and velocities of the robot: building, splitting and checking q and v."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_vector
from ovf_pin.errors import ConfigurationError
from ovf_pin.model.states import State
from ovf_pin.model_kinds import BaseType

__all__ = ["ConfigurationMixin"]


class ConfigurationMixin:
    """The configuration and velocity methods of :class:`~ovf_pin.model.FreeFloatingRobot`."""

    @property
    def nq(self) -> int:
        """Configuration size (base + joints)."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Velocity size (base + joints)."""
        return self.model.nv

    @property
    def base_pose_size(self) -> int:
        """Length of a base pose: 3 (x, y, yaw) planar, 7 (x, y, z, qx, qy, qz, qw) spatial."""
        return 3 if self.base_type is BaseType.PLANAR else 7

    def configuration(
        self, base_pose: np.ndarray, joints: np.ndarray, *, check: bool = True
    ) -> np.ndarray:
        """Build ``q`` (nq,) from a base pose and joint positions.

        Args:
            base_pose: Planar: (x [m], y [m], yaw [rad]). Free flyer: (x, y, z [m], qx, qy, qz,
                qw), a unit quaternion (normalized here; a zero quaternion is an error).
            joints: Joint positions (n,) [rad] or [m].
            check: Raise if a joint is outside its limits.

        Raises:
            ConfigurationError: Wrong length, non-finite value or joint outside its limits.
        """
        pose = as_vector(base_pose, self.base_pose_size, "base pose")
        theta = as_vector(joints, self.n_joints, "joint positions")
        if check:
            self.check_joint_limits(theta)
        if self.base_type is BaseType.PLANAR:
            base_q = [pose[0], pose[1], np.cos(pose[2]), np.sin(pose[2])]
        else:
            quat = pose[3:]
            norm = np.linalg.norm(quat)
            if norm < 1e-12:
                raise ConfigurationError("base pose quaternion must not be zero")
            base_q = [*pose[:3], *(quat / norm)]
        return np.concatenate([base_q, theta])

    def check_base_orientation(self, q: np.ndarray, tol: float = 1e-6) -> None:
        """Raise :class:`ConfigurationError` if the base orientation in ``q`` is not unit.

        Planar: (cos ψ, sin ψ) = q[2:4]; free flyer: the quaternion q[3:7]. Their norm must be
        1 within ``tol`` ((0, 0) or (2, 0) is no orientation).
        """
        q = self.check_q(q)
        rot = q[2:4] if self.base_type is BaseType.PLANAR else q[3:7]
        norm = float(np.linalg.norm(rot))
        if not abs(norm - 1.0) <= tol:
            what = "(cos ψ, sin ψ)" if self.base_type is BaseType.PLANAR else "quaternion"
            raise ConfigurationError(
                f"base orientation {what} = {[float(x) for x in rot]} has norm {norm:.6g}; it "
                f"must be a unit vector (within {tol:g}): give the base pose as x, y, yaw "
                "(robot.state) or normalize it"
            )

    def check_joint_limits(self, joints: np.ndarray) -> None:
        """Raise :class:`ConfigurationError` naming each joint outside its limits."""
        joints = as_vector(joints, self.n_joints, "joint positions")
        bad = [
            f"{name}={x:.6g} not in [{lo:.6g}, {hi:.6g}]"
            for name, x, lo, hi in zip(
                self.joint_names, joints, self.lower_limits, self.upper_limits, strict=True
            )
            if not lo <= x <= hi
        ]
        if bad:
            raise ConfigurationError("joint outside its limits: " + "; ".join(bad))

    def within_limits(self, joints: np.ndarray) -> bool:
        """Whether every joint position is inside its limits (inclusive)."""
        joints = as_vector(joints, self.n_joints, "joint positions")
        return bool(np.all(joints >= self.lower_limits) and np.all(joints <= self.upper_limits))

    def split(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (base pose, joint positions) of ``q``; the inverse of :meth:`configuration`.

        The base pose is (x, y, yaw) for a planar base, (x, y, z, qx, qy, qz, qw) otherwise.
        """
        q = np.asarray(q, dtype=float)
        b = self.nbq
        if self.base_type is BaseType.PLANAR:
            pose = np.array([q[0], q[1], np.arctan2(q[3], q[2])])
        else:
            pose = q[:7].copy()
        return pose, q[b:].copy()

    def base_rotation(self, q: np.ndarray) -> np.ndarray:
        """Rotation matrix (3, 3) from the satellite frame to the world frame."""
        if self.base_type is BaseType.PLANAR:
            c, s = q[2], q[3]
            return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return pin.Quaternion(q[6], q[3], q[4], q[5]).normalized().toRotationMatrix()

    def base_velocity_world(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Base velocity in the world frame.

        Returns:
            Planar: (vx, vy [m/s], yaw rate [rad/s]). Free flyer: (vx, vy, vz, wx, wy, wz),
            linear velocity of the satellite frame origin and angular velocity, world axes.
        """
        R = self.base_rotation(q)
        if self.base_type is BaseType.PLANAR:
            lin = R[:2, :2] @ v[:2]
            return np.array([lin[0], lin[1], v[2]])
        return np.concatenate([R @ v[:3], R @ v[3:6]])

    def velocity(
        self,
        q: np.ndarray,
        joint_rates: np.ndarray | None = None,
        base_velocity_world: np.ndarray | None = None,
    ) -> np.ndarray:
        """Build ``v`` (nv,) from joint rates and a world-frame base velocity.

        Args:
            q: Configuration (nq,).
            joint_rates: Joint rates (n,) [rad/s]; zero if omitted.
            base_velocity_world: As returned by :meth:`base_velocity_world`. If omitted, the
                zero-momentum base velocity of eq. (15) for these joint rates.
        """
        q = self.check_q(q)
        rates = (
            np.zeros(self.n_joints)
            if joint_rates is None
            else as_vector(joint_rates, self.n_joints, "joint rates")
        )
        if base_velocity_world is None:
            return np.concatenate([self.kinematics(q).reaction @ rates, rates])
        bw = as_vector(base_velocity_world, self.nb, "base velocity")
        R = self.base_rotation(q)
        if self.base_type is BaseType.PLANAR:
            lin = R[:2, :2].T @ bw[:2]
            base = np.array([lin[0], lin[1], bw[2]])
        else:
            base = np.concatenate([R.T @ bw[:3], R.T @ bw[3:]])
        return np.concatenate([base, rates])

    def state(
        self,
        base_pose: np.ndarray,
        joints: np.ndarray,
        joint_rates: np.ndarray | None = None,
        base_velocity_world: np.ndarray | None = None,
    ) -> State:
        """Build a :class:`State` from a base pose, joint positions and velocities.

        With no velocities given the system is at rest. With joint rates but no base velocity,
        the base moves at the zero-momentum velocity of eq. (15).
        """
        q = self.configuration(base_pose, joints)
        return State(q, self.velocity(q, joint_rates, base_velocity_world))

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """Return ``q`` as a float array after checking its length and finiteness."""
        return as_vector(q, self.nq, "configuration q")

    def check_v(self, v: np.ndarray) -> np.ndarray:
        """Return ``v`` as a float array after checking its length and finiteness."""
        return as_vector(v, self.nv, "velocity v")

    def joints_of(self, q: np.ndarray) -> np.ndarray:
        """Joint positions (n,) of a configuration."""
        return np.asarray(q)[self.nbq :]
