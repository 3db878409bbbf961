"""Planned trajectories: storage, time scaling, CSV and NPZ files.

A :class:`Trajectory` holds the system state at every planning step: time, full configuration
(base pose and joints), full velocity and end-effector position, and the status of the plan
it comes from. Rybus (2022), Section 3.4: "the time of motion t_f can be arbitrarily
selected". For a free-floating system at zero momentum the base motion depends on the joint
path, not on its speed (eq. 15 is linear in θ̇), so :meth:`Trajectory.time_scaled` scales
time and velocities uniformly and keeps the path, base included; it keeps the plan's end
rates (scaled), so it is not rest to rest. :meth:`Trajectory.rest_to_rest` is
(:func:`ovf_pin.retime.retime`: starts and ends at rest, within the URDF limits).

Files (format version 2). CSV: comment lines ``# key = JSON value`` first (``format_version``,
``robot``, ``base_type``, ``status``, ``message``), then a header row and one row per state:
``t``, the base pose (``base_x``, ``base_y``, ``base_yaw`` or ``base_x`` .. ``base_qw``),
``joint:<name>`` per joint, ``ee_x``, ``ee_y`` (, ``ee_z``), the base velocity in the base
frame (``base_vx_local`` ..), ``rate:<name>`` per joint. No fixed column contains a colon, so
no joint name can collide with one. Files of version 1 (no comment lines, bare joint names,
``<name>_rate``) are read by position. NPZ: arrays ``t``, ``q``, ``v``, ``ee``,
``joint_names``, strings ``base_type``, ``robot_name``, ``format_version``, and ``status`` /
``message`` when known.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovf_pin._atomic import atomic_path
from ovf_pin.errors import TrajectoryError
from ovf_pin.model import BaseType, FreeFloatingRobot

if TYPE_CHECKING:
    from ovf_pin.retime import RetimeOptions

__all__ = ["FORMAT_VERSION", "Trajectory"]

#: Version of the files :meth:`Trajectory.write` writes; :meth:`Trajectory.read` reads 1 and 2.
FORMAT_VERSION = 2
_READABLE_VERSIONS = (1, 2)
#: Prefixes of the joint columns of a version-2 CSV (no fixed column has a colon).
JOINT_PREFIX, RATE_PREFIX = "joint:", "rate:"
#: |x| above which a stored position or velocity is refused as corrupt ([m], [rad], [rad/s], [m/s]).
MAX_ABS_VALUE = 1e9
#: Allowed deviation of the norm of the base orientation ((cos ψ, sin ψ) or a quaternion) from 1.
UNIT_NORM_TOL = 1e-6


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
        status: Status of the plan it comes from (``"success"``, ``"collision"``, ...; see
            :class:`ovf_pin.planners.Status`), or ``None`` when unknown (e.g. a file of
            format version 1).
        message: The plan's message, or ``None``.

    Raises:
        TrajectoryError: Arrays of the wrong shape or length, times that are not finite or
            not increasing, a base orientation that is not of unit norm.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    ee: np.ndarray
    joint_names: tuple[str, ...]
    base_type: str
    robot_name: str
    status: str | None = None
    message: str | None = None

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
        if self.base_type == BaseType.PLANAR.value:
            if v.shape[1] != 3 + len(self.joint_names):
                raise TrajectoryError(
                    f"v has {v.shape[1]} columns; a planar base with {len(self.joint_names)} "
                    f"joints needs {3 + len(self.joint_names)}"
                )
            rot, what = q[:, 2:4], "planar base orientation (cos ψ, sin ψ)"
        else:
            rot, what = q[:, 3:7], "base quaternion (qx, qy, qz, qw)"
        with np.errstate(invalid="ignore", over="ignore"):
            dev = np.abs(np.linalg.norm(rot, axis=1) - 1.0)
        bad = np.flatnonzero(dev > UNIT_NORM_TOL)  # NaN rows are left to read()'s check
        if bad.size:
            k = int(bad[0])
            raise TrajectoryError(
                f"the {what} of state {k} is {[float(x) for x in rot[k]]}, of norm "
                f"{float(np.linalg.norm(rot[k])):.6g}; it must be a unit vector (within "
                f"{UNIT_NORM_TOL:g})"
            )
        for name in ("status", "message"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise TrajectoryError(f"trajectory {name} must be a string or None, got {value!r}")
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

    def with_status(self, status: str | None, message: str | None = None) -> Trajectory:
        """The same states labelled with a plan's status (e.g. ``"success"``) and message.

        The states were checked when this trajectory was made; they are shared, not checked
        again (a plan stamps every result).
        """
        for name, value in (("status", status), ("message", message)):
            if value is not None and not isinstance(value, str):
                raise TrajectoryError(f"trajectory {name} must be a string or None, got {value!r}")
        out = copy.copy(self)
        object.__setattr__(out, "status", status)
        object.__setattr__(out, "message", message)
        return out

    @property
    def succeeded(self) -> bool | None:
        """Whether the plan it comes from succeeded; ``None`` when its status is unknown."""
        return None if self.status is None else self.status == "success"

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

    def attitude_figures(self) -> dict[str, float]:
        """The satellite's rotation from row 0 [deg], at the last row and at most.

        Keys ``attitude_final_deg`` and ``attitude_max_deg`` (:meth:`attitude_change`).
        """
        change = np.degrees(self.attitude_change())
        return {"attitude_final_deg": float(change[-1]), "attitude_max_deg": float(change.max())}

    def base_columns(self) -> list[str]:
        """Names of the base-pose columns of :attr:`base_pose`."""
        if self.base_type == BaseType.PLANAR.value:
            return ["base_x", "base_y", "base_yaw"]
        return ["base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]

    def ee_columns(self) -> list[str]:
        """Names of the end-effector columns."""
        return ["ee_x", "ee_y", "ee_z"][: self.ee.shape[1]]

    # ------------------------------------------------------------------ timing
    def time_scaled(self, t_f: float) -> Trajectory:
        """The same path run in time ``t_f`` [s]: times scaled by t_f / T, velocities by T / t_f.

        At zero momentum the base velocity is linear in the joint rates (eq. 15), so scaling
        time keeps the base path: configurations are unchanged, only their timing. This is a
        uniform scaling, not a rest-to-rest retiming: a plan that ends moving still ends
        moving (slower). Use :meth:`rest_to_rest` for a motion that starts and ends at rest.

        Raises:
            TrajectoryError: A t_f that is not a positive finite time, or so short or long
                that times or rates overflow.
        """
        t_f = float(t_f)
        if not np.isfinite(t_f) or t_f <= 0.0:
            raise TrajectoryError(f"t_f must be a positive time [s], got {t_f}")
        if len(self) < 2 or self.duration <= 0.0:
            return replace(self, t=self.t.copy(), v=self.v * 0.0)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            scale = t_f / self.duration
            t = self.t * scale
            v = self.v / scale
        if not (np.isfinite(scale) and scale > 0.0 and np.all(np.isfinite(t))):
            raise TrajectoryError(
                f"t_f = {t_f:g} s is too long to represent for this trajectory; use a shorter t_f"
            )
        if not np.all(np.isfinite(v)) or np.any(np.abs(v) > MAX_ABS_VALUE):
            raise TrajectoryError(
                f"t_f = {t_f:g} s is too short for this trajectory of {self.duration:g} s: the "
                f"rates would exceed {MAX_ABS_VALUE:g}; use a longer t_f"
            )
        if np.any(np.diff(t) <= 0.0):
            raise TrajectoryError(
                f"t_f = {t_f:g} s is too short to keep the {len(self)} states' times distinct; "
                "use a longer t_f"
            )
        return replace(self, t=t, v=v)

    def rest_to_rest(
        self,
        robot: FreeFloatingRobot,
        t_f: float | None = None,
        *,
        options: RetimeOptions | None = None,
    ) -> Trajectory:
        """The same joint path retimed rest to rest within the URDF limits.

        Delegates to :func:`ovf_pin.retime.retime` (what ``ovf-pin plan --out`` writes): the
        joint rates are zero at both ends and within the URDF's velocity and effort limits
        where they exist; the base follows at zero momentum. The status is kept.

        Args:
            robot: The robot the trajectory belongs to.
            t_f: Time of motion [s]; ``None`` for the time-optimal motion (needs limits).
            options: Retiming settings (:class:`ovf_pin.retime.RetimeOptions`).

        Raises:
            TrajectoryError: A trajectory of another robot, a bad t_f, or a retiming that
                fails (a t_f shorter than the limits allow, infeasible limits); the message
                gives the retiming's reason.
        """
        from ovf_pin.retime import retime

        res = retime(robot, self, t_f, options=options)
        if not res.ok or res.trajectory is None:
            raise TrajectoryError(
                f"rest-to-rest retiming failed ({res.status.value}): {res.message}"
            )
        return res.trajectory

    # ------------------------------------------------------------------ files
    def _base_velocity_columns(self) -> list[str]:
        return _base_velocity_names(self.base_type)

    def columns(self) -> list[str]:
        """CSV header: t, base pose, ``joint:<name>``, ee, base velocity, ``rate:<name>``."""
        return [
            "t",
            *self.base_columns(),
            *(JOINT_PREFIX + name for name in self.joint_names),
            *self.ee_columns(),
            *self._base_velocity_columns(),
            *(RATE_PREFIX + name for name in self.joint_names),
        ]

    def table(self) -> np.ndarray:
        """The trajectory as one array (N, len(columns())) in the order of :meth:`columns`."""
        return np.column_stack(
            [self.t, self.base_pose, self.joints, self.ee, self.v[:, : self._nb], self.joint_rates]
        )

    def metadata(self) -> dict[str, Any]:
        """The CSV comment lines' keys and values (JSON-ready)."""
        return {
            "format_version": FORMAT_VERSION,
            "robot": self.robot_name,
            "base_type": self.base_type,
            "status": self.status,
            "message": self.message,
        }

    def to_csv(self, path: str | Path) -> Path:
        """Write a CSV file: ``# key = value`` lines, a header row, one row per state (SI, rad)."""
        path = Path(path)
        with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
            fh.write("# ovf_pin trajectory\n")
            for key, value in self.metadata().items():
                fh.write(f"# {key} = {json.dumps(value)}\n")
            writer = csv.writer(fh)
            writer.writerow(self.columns())
            for row in self.table():
                writer.writerow([repr(float(x)) for x in row])
        return path

    def to_npz(self, path: str | Path) -> Path:
        """Write an NPZ file that :meth:`from_npz` reads back exactly."""
        path = Path(path)
        known = {
            name: np.array(getattr(self, name))
            for name in ("status", "message")
            if getattr(self, name) is not None
        }
        # A file object: np.savez would append ".npz" to a name.
        with atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez(
                fh,
                format_version=FORMAT_VERSION,
                t=self.t,
                q=self.q,
                v=self.v,
                ee=self.ee,
                joint_names=np.array(self.joint_names, dtype=str),
                base_type=self.base_type,
                robot_name=self.robot_name,
                **known,
            )
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_npz` (format version 1 or 2)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                files = set(data.files)
                missing = [k for k in ("t", "q", "v", "ee", "joint_names") if k not in files]
                if missing:
                    raise TrajectoryError(
                        f"{path}: not an ovf_pin trajectory file: missing array(s) "
                        f"{', '.join(missing)}"
                    )
                version = (
                    _check_version(data["format_version"].item(), path)
                    if "format_version" in files
                    else 1
                )
                arrays = [_real_array(data[k], k, path) for k in ("t", "q", "v", "ee")]
                names = data["joint_names"]
                if names.dtype.kind != "U" or names.ndim != 1:
                    raise TrajectoryError(f"{path}: joint_names must be a 1-D array of strings")
                text = {k: _npz_text(data, k, path) for k in ("base_type", "robot_name")}
                for key in ("base_type", "robot_name"):
                    if text[key] is None:
                        raise TrajectoryError(f"{path}: not an ovf_pin trajectory file: no {key}")
                status = _npz_text(data, "status", path) if version >= 2 else None
                message = _npz_text(data, "message", path) if version >= 2 else None
                return cls(
                    *arrays,
                    tuple(str(x) for x in names),
                    str(text["base_type"]),
                    str(text["robot_name"]),
                    status,
                    message,
                )
        except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory file ({exc})") from None

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read a CSV written by :meth:`to_csv`, of format version 2 or 1.

        A UTF-8 byte-order mark is accepted. Version 1 files (no comment lines) take the
        robot name from the file name and have no status.

        Raises:
            TrajectoryError: An empty file, a newer format version, a row with too few or
                too many values, a value that is not a real number, missing columns.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")  # -sig: a BOM is dropped
        except (OSError, UnicodeDecodeError) as exc:
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory CSV ({exc})") from None
        lines = text.splitlines(keepends=True)
        meta: dict[str, Any] = {}
        first = 0
        while first < len(lines) and lines[first].startswith("#"):
            line = lines[first][1:].strip()
            if "=" in line:
                key, raw = (x.strip() for x in line.split("=", 1))
                try:
                    meta[key] = json.loads(raw)
                except ValueError:
                    raise TrajectoryError(
                        f"{path}, line {first + 1}: the value of {key!r} is not valid JSON: "
                        f"{raw[:80]!r}"
                    ) from None
            first += 1
        version = _check_version(meta.get("format_version", 1), path)
        try:
            reader = csv.reader(io.StringIO("".join(lines[first:])))
            rows = [(first + reader.line_num, row) for row in reader if row]
        except csv.Error as exc:
            raise TrajectoryError(f"{path}: not an ovf_pin trajectory CSV ({exc})") from None
        if not rows:
            raise TrajectoryError(f"{path}: empty trajectory CSV: no header row")
        header = rows[0][1]
        if header[0] != "t":
            raise TrajectoryError(
                f"{path}: not an ovf_pin trajectory CSV: the header must start with 't', got "
                f"{header[0][:40]!r}"
            )
        if len(rows) < 2:
            raise TrajectoryError(f"{path}: the trajectory CSV has a header but no rows")
        for line_no, row in rows[1:]:
            if len(row) != len(header):
                raise TrajectoryError(
                    f"{path}, line {line_no}: {len(row)} values, but the header has "
                    f"{len(header)} columns (a truncated or damaged line)"
                )
        body = _parse_numbers(rows[1:], header, path)
        layout = _layout_v2(header, meta, path) if version >= 2 else _layout_v1(header, path)
        base_type, names, base_cols, joint_cols, ee_cols, vel_cols, rate_cols = layout
        base = body[:, base_cols]
        if base_type == BaseType.PLANAR.value:
            q_base = np.column_stack(
                [base[:, 0], base[:, 1], np.cos(base[:, 2]), np.sin(base[:, 2])]
            )
        else:
            q_base = base
        robot_name = meta.get("robot", path.stem) if version >= 2 else path.stem
        status, message = meta.get("status"), meta.get("message")
        for key, value in (("robot", robot_name), ("status", status), ("message", message)):
            if value is not None and not isinstance(value, str):
                raise TrajectoryError(f"{path}: {key} must be a string, got {value!r}")
        return cls(
            body[:, 0],
            np.column_stack([q_base, body[:, joint_cols]]),
            np.column_stack([body[:, vel_cols], body[:, rate_cols]]),
            body[:, ee_cols],
            names,
            base_type,
            str(robot_name),
            status,
            message,
        )

    @classmethod
    def read(cls, path: str | Path) -> Trajectory:
        """Read a ``.npz`` or ``.csv`` trajectory file.

        Raises:
            TrajectoryError: A missing or damaged file, NaN or inf values, or values beyond
                :data:`MAX_ABS_VALUE` (a corrupt file: no joint sits at 1e308 rad).
        """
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
        for name in ("q", "v", "ee"):  # times may be long: t_f = 1e300 s is allowed
            x = getattr(traj, name)
            big = np.argwhere(np.abs(x) > MAX_ABS_VALUE)
            if big.size:
                at = tuple(int(i) for i in big[0])
                raise TrajectoryError(
                    f"{path}: {name}{list(at)} = {float(x[at]):g} is beyond {MAX_ABS_VALUE:g} in "
                    "magnitude: a damaged trajectory file"
                )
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


# ---------------------------------------------------------------------- file helpers
def _base_velocity_names(base_type: str) -> list[str]:
    """The base-velocity columns (base frame) of a base type."""
    if base_type == BaseType.PLANAR.value:
        return ["base_vx_local", "base_vy_local", "base_wz"]
    return [f"base_{c}_local" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]


def _fixed_columns(base_type: str) -> tuple[list[str], list[str], list[str]]:
    """Base pose, end-effector and base-velocity columns of a base type."""
    if base_type == BaseType.PLANAR.value:
        return ["base_x", "base_y", "base_yaw"], ["ee_x", "ee_y"], _base_velocity_names(base_type)
    base = ["base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]
    return base, ["ee_x", "ee_y", "ee_z"], _base_velocity_names(base_type)


def _check_version(value: Any, path: Path) -> int:
    """The file's format version, if this ovf_pin reads it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, float)):
        raise TrajectoryError(f"{path}: format_version must be an integer, got {value!r}")
    if isinstance(value, float) and not value.is_integer():
        raise TrajectoryError(f"{path}: format_version must be an integer, got {value!r}")
    version = int(value)
    if version not in _READABLE_VERSIONS:
        raise TrajectoryError(
            f"{path}: trajectory format_version {version} is not supported; this ovf_pin reads "
            f"versions {', '.join(map(str, _READABLE_VERSIONS))} (a newer ovf_pin wrote it? "
            "upgrade ovf_pin)"
        )
    return version


def _real_array(x: np.ndarray, name: str, path: Path) -> np.ndarray:
    """x as float, refusing complex, string or object arrays."""
    if x.dtype.kind not in "fiu":
        kind = "complex" if x.dtype.kind == "c" else str(x.dtype)
        raise TrajectoryError(f"{path}: array {name} must hold real numbers, got {kind} values")
    return x.astype(float)


def _npz_text(data: Any, key: str, path: Path) -> str | None:
    """A 0-d string entry of an NPZ file, or None when absent."""
    if key not in data.files:
        return None
    x = data[key]
    if x.dtype.kind != "U" or x.ndim != 0:
        raise TrajectoryError(f"{path}: {key} must be a string")
    return str(x)


def _parse_numbers(rows: list[tuple[int, list[str]]], header: list[str], path: Path) -> np.ndarray:
    """The CSV body as floats (N, columns); a cell that is not a real number is named."""
    try:
        return np.array([row for _, row in rows], dtype=float)
    except ValueError:
        pass
    for line_no, row in rows:
        for col, cell in zip(header, row, strict=True):
            try:
                float(cell)
            except ValueError:
                raise TrajectoryError(
                    f"{path}, line {line_no}, column {col!r}: {cell[:40]!r} is not a real number"
                ) from None
    raise TrajectoryError(f"{path}: values that are not real numbers")  # pragma: no cover


_Layout = tuple[str, tuple[str, ...], list[int], list[int], list[int], list[int], list[int]]


def _layout_v1(header: list[str], path: Path) -> _Layout:
    """Column indices of a version-1 CSV, by position (its joint names are bare)."""
    base_type = (
        BaseType.PLANAR.value if len(header) > 3 and header[3] == "base_yaw" else "free_flyer"
    )
    base, ee, vel = _fixed_columns(base_type)
    fixed = 1 + len(base) + len(ee) + len(vel)
    n2 = len(header) - fixed
    if n2 < 0 or n2 % 2:
        raise TrajectoryError(
            f"{path}: {len(header)} columns do not fit a {base_type} trajectory (t, "
            f"{', '.join(base)}, the joints, {', '.join(ee)}, {', '.join(vel)}, the joint rates)"
        )
    n = n2 // 2
    nb = len(base)
    spans = {
        "base pose": (1, base),
        "end-effector": (1 + nb + n, ee),
        "base velocity": (1 + nb + n + len(ee), vel),
    }
    for what, (at, names) in spans.items():
        got = header[at : at + len(names)]
        if got != names:
            raise TrajectoryError(
                f"{path}: missing {what} columns: expected {', '.join(names)} at columns "
                f"{at + 1}..{at + len(names)}, got {', '.join(got)}"
            )
    joints = tuple(header[1 + nb : 1 + nb + n])
    rates = header[len(header) - n :]
    if rates != [f"{name}_rate" for name in joints]:
        raise TrajectoryError(
            f"{path}: the joint-rate columns {rates} do not match the joints {list(joints)}"
        )
    j0, e0, v0, r0 = 1 + nb, 1 + nb + n, 1 + nb + n + len(ee), len(header) - n
    return (
        base_type,
        joints,
        list(range(1, 1 + nb)),
        list(range(j0, j0 + n)),
        list(range(e0, e0 + len(ee))),
        list(range(v0, v0 + len(vel))),
        list(range(r0, r0 + n)),
    )


def _layout_v2(header: list[str], meta: dict[str, Any], path: Path) -> _Layout:
    """Column indices of a version-2 CSV, by name (joint columns are prefixed)."""
    base_type = meta.get("base_type")
    if base_type is None:
        base_type = BaseType.PLANAR.value if "base_yaw" in header else "free_flyer"
    if base_type not in (BaseType.PLANAR.value, BaseType.FREE_FLYER.value):
        raise TrajectoryError(
            f"{path}: base_type must be 'planar' or 'free_flyer', got {base_type!r}"
        )
    base, ee, vel = _fixed_columns(base_type)
    col: dict[str, int] = {}
    for i, c in enumerate(header):
        if c in col:
            raise TrajectoryError(f"{path}: column {c!r} appears twice")
        col[c] = i
    for what, names in (("base pose", base), ("end-effector", ee), ("base velocity", vel)):
        missing = [c for c in names if c not in col]
        if missing:
            raise TrajectoryError(f"{path}: missing {what} column(s) {', '.join(missing)}")
    joints = tuple(c[len(JOINT_PREFIX) :] for c in header if c.startswith(JOINT_PREFIX))
    rates = tuple(c[len(RATE_PREFIX) :] for c in header if c.startswith(RATE_PREFIX))
    if rates != joints:
        raise TrajectoryError(
            f"{path}: the rate columns (rate:<name>) {list(rates)} do not match the joint "
            f"columns (joint:<name>) {list(joints)}"
        )
    known = {"t", *base, *ee, *vel}
    extra = [c for c in header if c not in known and not c.startswith((JOINT_PREFIX, RATE_PREFIX))]
    if extra:
        raise TrajectoryError(f"{path}: unknown column(s) {', '.join(map(repr, extra))}")
    return (
        str(base_type),
        joints,
        [col[c] for c in base],
        [col[JOINT_PREFIX + n] for n in joints],
        [col[c] for c in ee],
        [col[c] for c in vel],
        [col[RATE_PREFIX + n] for n in joints],
    )
