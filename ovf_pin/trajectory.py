"""Planned trajectories: storage, retiming to t_f, CSV and NPZ files.

A :class:`Trajectory` holds the system state at every planning step: time, full configuration
(base pose and joints), full velocity and end-effector position. Rybus (2022), Section 3.4:
"the time of motion t_f can be arbitrarily selected". For a free-floating system at zero
momentum the base motion depends on the joint path, not on its speed (eq. 15 is linear in
θ̇), so :meth:`Trajectory.retimed` scales time and velocities and keeps the path, base included.
"""

from __future__ import annotations

import csv
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovf_pin._atomic import atomic_path
from ovf_pin.errors import TrajectoryError
from ovf_pin.model import BaseType, FreeFloatingRobot

__all__ = ["Trajectory"]

_FORMAT_VERSION = 1


@dataclass(frozen=True)
class Trajectory:
    """A time-stamped sequence of states of one robot.

    Attributes:
        t: Times (N,) [s], increasing from 0.
        q: Configurations (N, nq).
        v: Velocities (N, nv), base part in the base frame (Pinocchio convention).
        ee: End-effector positions (N, dim) [m], world frame.
        joint_names: Names of the n joints, in order.
        base_type: "planar" or "free_flyer".
        robot_name: The URDF file name of the robot, to reject files of other robots.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    ee: np.ndarray
    joint_names: tuple[str, ...]
    base_type: str
    robot_name: str

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        q = np.asarray(self.q, dtype=float)
        v = np.asarray(self.v, dtype=float)
        ee = np.asarray(self.ee, dtype=float)
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 1 or q.ndim != 2 or v.ndim != 2 or ee.ndim != 2:
            raise TrajectoryError("trajectory arrays must be t (N,), q, v, ee (N, .)")
        if q.shape[0] != n or v.shape[0] != n or ee.shape[0] != n:
            raise TrajectoryError(
                f"trajectory arrays disagree in length: t {t.shape}, q {q.shape}, "
                f"v {v.shape}, ee {ee.shape}"
            )
        if not np.all(np.isfinite(t)):
            raise TrajectoryError("trajectory times must be finite")
        if n > 1 and np.any(np.diff(t) <= 0.0):
            raise TrajectoryError("trajectory times must increase strictly")
        nb_q = 4 if self.base_type == BaseType.PLANAR.value else 7
        if q.shape[1] != nb_q + len(self.joint_names):
            raise TrajectoryError(
                f"q has {q.shape[1]} columns; a {self.base_type} base with "
                f"{len(self.joint_names)} joints needs {nb_q + len(self.joint_names)}"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)
        object.__setattr__(self, "ee", ee)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    # ------------------------------------------------------------------ views
    @classmethod
    def from_states(
        cls,
        robot: FreeFloatingRobot,
        t: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        ee: np.ndarray,
    ) -> Trajectory:
        """A trajectory of ``robot`` from stacked states."""
        return cls(t, q, v, ee, robot.joint_names, robot.base_type.value, robot.urdf_path.name)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)

    @property
    def _nbq(self) -> int:
        return self.q.shape[1] - self.n_joints

    @property
    def _nb(self) -> int:
        return self.v.shape[1] - self.n_joints

    @property
    def duration(self) -> float:
        """t_f [s]: time of the last state."""
        return float(self.t[-1])

    @property
    def joints(self) -> np.ndarray:
        """Joint positions θ (N, n) [rad]."""
        return self.q[:, self._nbq :]

    @property
    def joint_rates(self) -> np.ndarray:
        """Joint rates θ̇ (N, n) [rad/s]."""
        return self.v[:, self._nb :]

    @property
    def base_pose(self) -> np.ndarray:
        """Base pose (N, 3) x, y [m], yaw [rad] (planar) or (N, 7) x, y, z, qx, qy, qz, qw."""
        if self.base_type == BaseType.PLANAR.value:
            yaw = np.unwrap(np.arctan2(self.q[:, 3], self.q[:, 2]))
            return np.column_stack([self.q[:, 0], self.q[:, 1], yaw])
        return self.q[:, :7].copy()

    def attitude_change(self) -> np.ndarray:
        """Rotation angle (N,) [rad] of the satellite frame from its orientation at row 0.

        Planar: |ψ_k - ψ_0| (unwrapped). Spatial: the angle of R_0^T R_k, in [0, π].
        """
        if self.base_type == BaseType.PLANAR.value:
            yaw = self.base_pose[:, 2]
            return np.abs(yaw - yaw[0])
        quat = self.q[:, 3:7] / np.linalg.norm(self.q[:, 3:7], axis=1, keepdims=True)
        dot = np.abs(quat @ quat[0])  # |<q_0, q_k>| = cos(angle / 2)
        return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))

    def base_columns(self) -> list[str]:
        """Names of the base-pose columns of :attr:`base_pose`."""
        if self.base_type == BaseType.PLANAR.value:
            return ["base_x", "base_y", "base_yaw"]
        return ["base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]

    def ee_columns(self) -> list[str]:
        """Names of the end-effector columns."""
        return ["ee_x", "ee_y", "ee_z"][: self.ee.shape[1]]

    # ------------------------------------------------------------------ retiming
    def retimed(self, t_f: float) -> Trajectory:
        """The same path run in time ``t_f`` [s]: times scaled by t_f / T, velocities by T / t_f.

        At zero momentum the base velocity is linear in the joint rates (eq. 15), so scaling
        time keeps the base path: configurations are unchanged, only their timing.
        """
        t_f = float(t_f)
        if not np.isfinite(t_f) or t_f <= 0.0:
            raise TrajectoryError(f"t_f must be a positive time [s], got {t_f}")
        if len(self) < 2 or self.duration <= 0.0:
            return Trajectory(
                self.t.copy(),
                self.q,
                self.v * 0.0,
                self.ee,
                self.joint_names,
                self.base_type,
                self.robot_name,
            )
        scale = t_f / self.duration
        with np.errstate(over="ignore", invalid="ignore"):
            t = self.t * scale
        if not (np.isfinite(scale) and np.all(np.isfinite(t))):
            raise TrajectoryError(
                f"t_f = {t_f:g} s is too long to represent for this trajectory; use a shorter t_f"
            )
        return Trajectory(
            t,
            self.q,
            self.v / scale,
            self.ee,
            self.joint_names,
            self.base_type,
            self.robot_name,
        )

    # ------------------------------------------------------------------ files
    def columns(self) -> list[str]:
        """CSV header: t, base pose, joints by name, end effector, base velocity, joint rates."""
        nb = self._nb
        base_vel = (
            ["base_vx_local", "base_vy_local", "base_wz"]
            if nb == 3
            else [f"base_{c}_local" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
        )
        return [
            "t",
            *self.base_columns(),
            *self.joint_names,
            *self.ee_columns(),
            *base_vel,
            *(f"{name}_rate" for name in self.joint_names),
        ]

    def table(self) -> np.ndarray:
        """The trajectory as one array (N, len(columns())) in the order of :meth:`columns`."""
        return np.column_stack(
            [self.t, self.base_pose, self.joints, self.ee, self.v[:, : self._nb], self.joint_rates]
        )

    def to_csv(self, path: str | Path) -> Path:
        """Write a CSV file with a header row (SI units, angles in radians)."""
        path = Path(path)
        with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(self.columns())
            for row in self.table():
                writer.writerow([repr(float(x)) for x in row])
        return path

    def to_npz(self, path: str | Path) -> Path:
        """Write an NPZ file that :meth:`from_npz` reads back exactly."""
        path = Path(path)
        # A file object: np.savez would append ".npz" to a name.
        with atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez(
                fh,
                format_version=_FORMAT_VERSION,
                t=self.t,
                q=self.q,
                v=self.v,
                ee=self.ee,
                joint_names=np.array(self.joint_names),
                base_type=self.base_type,
                robot_name=self.robot_name,
            )
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_npz`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(
                    data["t"],
                    data["q"],
                    data["v"],
                    data["ee"],
                    tuple(str(x) for x in data["joint_names"]),
                    str(data["base_type"]),
                    str(data["robot_name"]),
                )
        except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory file ({exc})") from None

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_csv` (robot name taken from the file name)."""
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
            header, body = rows[0], np.array(rows[1:], dtype=float)
        except (OSError, IndexError, ValueError, UnicodeDecodeError, csv.Error) as exc:
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory CSV ({exc})") from None
        if body.ndim != 2 or body.shape[0] < 1 or header[0] != "t":
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory CSV (no rows or no t)")
        planar = "base_yaw" in header
        n_base = 3 if planar else 7
        rate_cols = [c for c in header if c.endswith("_rate")]
        names = tuple(c[: -len("_rate")] for c in rate_cols)
        col = {c: i for i, c in enumerate(header)}
        try:
            base = body[:, 1 : 1 + n_base]
            joints = body[:, [col[n] for n in names]]
            ee = body[:, [col[c] for c in header if c.startswith("ee_")]]
            rates = body[:, [col[c] for c in rate_cols]]
            vel_base = body[
                :,
                [col[c] for c in header if c.startswith("base_") and c.endswith(("_local", "_wz"))],
            ]
        except KeyError as exc:
            raise TrajectoryError(f"{path}: missing column {exc}") from None
        if planar:
            q_base = np.column_stack(
                [base[:, 0], base[:, 1], np.cos(base[:, 2]), np.sin(base[:, 2])]
            )
        else:
            q_base = base
        base_type = BaseType.PLANAR.value if planar else BaseType.FREE_FLYER.value
        return cls(
            body[:, 0],
            np.column_stack([q_base, joints]),
            np.column_stack([vel_base, rates]),
            ee,
            names,
            base_type,
            path.stem,
        )

    @classmethod
    def read(cls, path: str | Path) -> Trajectory:
        """Read a ``.npz`` or ``.csv`` trajectory file."""
        path = Path(path)
        if not path.is_file():
            raise TrajectoryError(f"trajectory file not found: {path}")
        if path.suffix.lower() not in (".npz", ".csv"):
            raise TrajectoryError(f"{path}: unknown trajectory format; use .csv or .npz")
        try:
            traj = cls.from_npz(path) if path.suffix.lower() == ".npz" else cls.from_csv(path)
        except TrajectoryError as exc:
            if str(path) in str(exc):
                raise
            raise TrajectoryError(f"{path}: {exc}") from None
        for name in ("q", "v", "ee"):
            if not np.all(np.isfinite(getattr(traj, name))):
                raise TrajectoryError(f"{path}: column(s) of {name} hold NaN or inf values")
        return traj

    def write(self, path: str | Path) -> Path:
        """Write CSV or NPZ according to the file suffix."""
        path = Path(path)
        if path.suffix.lower() == ".csv":
            return self.to_csv(path)
        if path.suffix.lower() == ".npz":
            return self.to_npz(path)
        raise TrajectoryError(f"{path}: unknown trajectory format; use a .csv or .npz suffix")

    def check_robot(self, robot: FreeFloatingRobot) -> None:
        """Raise :class:`TrajectoryError` if this trajectory belongs to another robot."""
        if (
            self.joint_names != robot.joint_names
            or self.base_type != robot.base_type.value
            or self.q.shape[1] != robot.nq
        ):
            raise TrajectoryError(
                f"trajectory of robot {self.robot_name!r} ({self.base_type} base, joints "
                f"{list(self.joint_names)}) does not match {robot.urdf_path.name!r} "
                f"({robot.base_type.value} base, joints {list(robot.joint_names)})"
            )
