"""The free-floating satellite-manipulator model on Pinocchio.

A :class:`FreeFloatingRobot` is built from any URDF whose root link is the satellite body and
whose joints form a serial chain of 1-DoF joints (revolute or prismatic). The satellite gets a
floating base: planar (``pinocchio.JointModelPlanar``, motion in the world XY plane) or spatial
(``pinocchio.JointModelFreeFlyer``). Gravity is zero (free fall, Rybus 2022, eq. 18).

Conventions:
    * ``q`` (nq,) and ``v`` (nv,) are Pinocchio's configuration and velocity. The base velocity
      inside ``v`` is expressed in the *base (satellite) frame*, as Pinocchio does. Use
      :meth:`FreeFloatingRobot.base_velocity_world` and :meth:`FreeFloatingRobot.velocity` to
      work with world-frame base velocities.
    * Positions are world-frame vectors with ``robot.dim`` components: 2 for a planar base
      (x, y), 3 for a spatial one. Units are SI: [m], [rad], [kg], [s].
    * Links are numbered 0..n-1 in code; link k is the segment from joint k to joint k+1 (the
      last one ends at the end-effector frame). The paper numbers them 1..n.
    * Configuration arithmetic goes through ``pin.integrate`` / ``pin.difference``, never ``+``
      on raw ``q`` (it holds cos/sin or a quaternion).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ovf_pin._validation import as_vector
from ovf_pin.errors import ConfigurationError, ModelError
from ovf_pin.model_check import check_model, check_srdf_file, check_urdf_file
from ovf_pin.model_kinds import BaseType, CollisionMode
from ovf_pin.mounted_model import build_mounted_model
from ovf_pin.obstacles import Box
from ovf_pin.satellite import Satellite

__all__ = [
    "BaseType",
    "CollisionMode",
    "FreeFloatingRobot",
    "Kinematics",
    "LinkPoint",
    "Momentum",
    "State",
]

_ARG1 = pin.ArgumentPosition.ARG1


def _vec(x: object, size: int, name: str, finite: bool = True) -> np.ndarray:
    """``x`` as a float vector of length ``size`` (finite unless ``finite`` is False).

    Cheap for float arrays of the right shape, which are returned as given. ``finite=False``
    is for the integrator's hot loop: NaN there makes a diverged status, not a C++ error.
    """
    if (
        type(x) is np.ndarray
        and x.shape == (size,)
        and x.dtype == np.float64
        and (not finite or np.isfinite(x).all())
    ):
        return x
    return as_vector(x, size, name)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b for a small dense matrix (LAPACK dgesv: a fraction of numpy's overhead).

    Raises:
        ConfigurationError: If ``a`` is singular.
    """
    _, _, x, info = _dgesv(a, b)
    if info != 0:
        raise ConfigurationError(f"singular matrix in a small solve (LAPACK info {info})")
    return x


def load_urdf_models(
    path: Path,
    base_type: BaseType,
    *,
    package_dirs: list[str] | None = None,
    collision: bool = False,
) -> tuple[pin.Model, pin.GeometryModel | None, pin.GeometryModel | None, tuple[str, ...]]:
    """The model of a URDF whose root link is the satellite, on a floating base.

    Returns:
        (model, collision geometry or None, visual geometry or None, unbounded joint names).

    Continuous joints become revolute joints with infinite limits (see
    :mod:`ovf_pin.urdf_loading`); mimic joints are refused by name.
    """
    from ovf_pin.urdf_loading import load_urdf

    root = pin.JointModelPlanar() if base_type is BaseType.PLANAR else pin.JointModelFreeFlyer()
    loaded = load_urdf(path, root, package_dirs=package_dirs, collision=collision)
    if loaded.mimic:
        name, other = next(iter(loaded.mimic.items()))
        raise ModelError(
            f"{path}: joint '{name}' mimics '{other}'; ovf_pin does not couple joints. Lock "
            f"it (locked_joints = {{ {name} = 0.0, {other} = 0.0 }} with a [satellite] mount) "
            "or remove the <mimic> tag"
        )
    return loaded.model, loaded.collision, loaded.visual, loaded.unbounded


@dataclass(frozen=True)
class State:
    """A state of the satellite-manipulator system.

    Attributes:
        q: Configuration (nq,): base position, base orientation (cos/sin of the yaw for a
            planar base, quaternion x, y, z, w for a free flyer), then joint positions [rad]/[m].
        v: Velocity (nv,): base velocity in the base frame, then joint rates [rad/s]/[m/s].
    """

    q: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        q = as_vector(self.q, None, "state q")
        v = as_vector(self.v, None, "state v")
        q.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)


class Momentum(NamedTuple):
    """Total momentum of the system, world frame.

    Attributes:
        linear: Linear momentum (3,) [kg m/s].
        angular: Angular momentum about the world origin (3,) [kg m^2/s].
    """

    linear: np.ndarray
    angular: np.ndarray


@dataclass(frozen=True)
class LinkPoint:
    """A point on the segment that stands for a link.

    Attributes:
        link: Link index k in 0..n-1 (link k runs from joint k to joint k+1 or the end effector).
        s: Position along the segment in [0, 1] (0 at joint k, 1 at the far end).

    Raises:
        ConfigurationError: A link index that is not an integer, or s outside [0, 1] (it
            would extrapolate beyond the link).
    """

    link: int
    s: float

    def __post_init__(self) -> None:
        if isinstance(self.link, bool) or not isinstance(self.link, (int, np.integer)):
            raise ConfigurationError(f"LinkPoint link must be an integer index, got {self.link!r}")
        s = self.s
        if isinstance(s, bool):
            raise ConfigurationError(f"LinkPoint s must be a number in [0, 1], got {s!r}")
        if isinstance(s, (int, float, np.integer, np.floating)) and not 0.0 <= float(s) <= 1.0:
            raise ConfigurationError(
                f"LinkPoint s = {float(s):g} is outside [0, 1]: s = 0 is joint k, 1 the far end "
                "of the link (it would extrapolate beyond the link)"
            )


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


class FreeFloatingRobot:
    """A serial manipulator on a free-floating satellite, modelled with Pinocchio.

    Implements the dynamics of Rybus (2022), Section 2, eqs. (1)-(23), through Pinocchio:
    CRBA for the mass matrix, ABA for forward dynamics (eq. 23) with zero base wrench, frame
    Jacobians for eqs. (5)-(7) and (16), centroidal momentum for eq. (9).

    Args:
        urdf_path: URDF whose root link is the satellite body and whose movable joints form a
            serial chain of revolute or prismatic joints.
        base: ``"planar"`` (motion in the world XY plane; every joint must keep the arm in that
            plane) or ``"free_flyer"``.
        ee_frame: Name of the end-effector frame, attached to the last link.
        package_dirs: Where ``package://`` mesh paths resolve (visual meshes only).

    Raises:
        ModelError: Missing or malformed URDF, unsupported joints, a branching tree, an
            unknown end-effector frame, or a planar base with joints that leave the plane.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        base: BaseType | str = BaseType.PLANAR,
        ee_frame: str = "end_effector",
        package_dirs: list[str] | None = None,
        *,
        collision: str = "segments",
        capsule_radius: float = 0.0,
    ):
        if not isinstance(urdf_path, (str, os.PathLike)):
            raise ModelError(
                f"urdf_path must be the path of a URDF file (str or Path), got "
                f"{type(urdf_path).__name__}"
            )
        path = Path(urdf_path)
        if not path.is_file():
            raise ModelError(f"URDF file not found: {path}")
        check_urdf_file(path)  # before Pinocchio: a cycle would crash it, NaN loads as 0
        base_type = BaseType.parse(base)
        mode = CollisionMode.parse(collision)
        model, collision_model, visual_model, unbounded = load_urdf_models(
            path,
            base_type,
            package_dirs=package_dirs,
            collision=mode is CollisionMode.URDF,
        )
        self._setup(
            model,
            base_type,
            ee_frame,
            source=path.resolve(),
            collision_model=collision_model,
            visual_model=visual_model,
            satellite=None,
            collision=mode,
            capsule_radius=capsule_radius,
            package_dirs=package_dirs,
            unbounded_joints=unbounded,
        )

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        ee_frame: str,
        *,
        collision_model: pin.GeometryModel | None = None,
        visual_model: pin.GeometryModel | None = None,
        satellite: Satellite | None = None,
        source: str | Path | None = None,
        collision: str = "segments",
        capsule_radius: float = 0.0,
        srdf_path: str | Path | None = None,
        unbounded_joints: tuple[str, ...] = (),
        description: dict[str, Any] | None = None,
        package_dirs: list[str] | None = None,
    ) -> FreeFloatingRobot:
        """Wrap a Pinocchio model whose joint 1 is the satellite's floating base.

        The base type is read from joint 1 (``JointModelPlanar`` or ``JointModelFreeFlyer``);
        joints 2.. must form a serial chain of 1-DoF joints. The model is copied, and its
        gravity set to zero.

        Args:
            model: The satellite-manipulator model.
            ee_frame: End-effector frame, attached to the last joint.
            collision_model: Collision geometry of the links (needed for ``collision="urdf"``).
            visual_model: Visual geometry (meshes) for the viewer.
            satellite: The :class:`~ovf_pin.satellite.Satellite` body, if it was mounted.
            source: The file the model comes from (for messages and trajectory files).
            collision: ``"segments"`` (the paper's), ``"capsules"`` or ``"urdf"``.
            capsule_radius: Radius [m] of the link capsules for ``collision="capsules"``.
            srdf_path: SRDF whose disabled collision pairs apply to self-collision checks.
            unbounded_joints: Names of joints without position limits (URDF ``continuous``).
            description: How the model was built (JSON-ready), for fingerprints and workers.
            package_dirs: Where ``package://`` meshes were found.

        Raises:
            ModelError: Not a floating base, unsupported joints, unknown frame.
        """
        if not isinstance(model, pin.Model):
            raise ModelError(f"expected a pinocchio.Model, got {type(model).__name__}")
        if model.njoints < 2:
            raise ModelError("the model has no floating base joint (joint 1)")
        short = model.joints[1].shortname()
        if short == "JointModelPlanar":
            base_type = BaseType.PLANAR
        elif short == "JointModelFreeFlyer":
            base_type = BaseType.FREE_FLYER
        else:
            raise ModelError(
                f"joint 1 '{model.names[1]}' is a {short}; the satellite needs a "
                "JointModelPlanar or JointModelFreeFlyer base"
            )
        robot = cls.__new__(cls)
        robot._setup(
            pin.Model(model),
            base_type,
            ee_frame,
            source=Path(source) if source is not None else None,
            collision_model=collision_model,
            visual_model=visual_model,
            satellite=satellite,
            collision=CollisionMode.parse(collision),
            capsule_radius=capsule_radius,
            srdf_path=srdf_path,
            unbounded_joints=unbounded_joints,
            description=description,
            package_dirs=package_dirs,
        )
        return robot

    @classmethod
    def mounted(cls, arm: Any, satellite: Satellite, **kwargs: Any) -> FreeFloatingRobot:
        """Mount an arm (a URDF path, a known robot name or a pinocchio.Model) on a satellite.

        See :func:`ovf_pin.mounting.mount_arm` for the arguments.
        """
        parts = build_mounted_model(arm, satellite, **kwargs)
        robot = cls.from_model(
            parts.model,
            parts.ee_frame,
            collision_model=parts.collision_model,
            visual_model=parts.visual_model,
            satellite=parts.satellite,
            source=parts.source,
            collision=parts.collision,
            capsule_radius=parts.capsule_radius,
            srdf_path=parts.srdf_path,
            unbounded_joints=parts.unbounded_joints,
            description=parts.description,
            package_dirs=parts.package_dirs,
        )
        robot._visual_factory = parts.visual_loader
        return robot

    def _setup(
        self,
        model: pin.Model,
        base_type: BaseType,
        ee_frame: str,
        *,
        source: Path | None,
        collision_model: pin.GeometryModel | None,
        visual_model: pin.GeometryModel | None,
        satellite: Satellite | None,
        collision: CollisionMode,
        capsule_radius: float,
        package_dirs: list[str] | None = None,
        srdf_path: str | Path | None = None,
        unbounded_joints: tuple[str, ...] = (),
        description: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(ee_frame, str) or not ee_frame:
            raise ModelError(f"ee_frame must be the name of a frame (a string), got {ee_frame!r}")
        check_model(model, str(source) if source is not None else "pinocchio.Model")
        self.urdf_path = source if source is not None else Path("<pinocchio.Model>")
        self.base_type = base_type
        model.gravity = pin.Motion.Zero()
        self.model: pin.Model = model
        self.collision_model: pin.GeometryModel | None = collision_model
        self._visual_model = visual_model
        self._visual_factory: Any = None
        self.satellite: Satellite | None = satellite
        self.collision_mode = collision
        self.capsule_radius = float(capsule_radius)
        if not np.isfinite(self.capsule_radius) or self.capsule_radius < 0.0:
            raise ModelError(f"capsule_radius must be >= 0 [m], got {float(capsule_radius)!r}")
        if collision is CollisionMode.CAPSULES and self.capsule_radius == 0.0:
            raise ModelError(
                "collision = 'capsules' needs capsule_radius > 0 [m] (the links' radius); give "
                "it, or use collision = 'segments' for links of zero thickness"
            )
        if collision is CollisionMode.URDF and collision_model is None:
            raise ModelError(
                f"{self.urdf_path}: collision = 'urdf' needs the URDF's collision geometry"
            )
        self.package_dirs = list(package_dirs or [])
        self.srdf_path = None if srdf_path is None else Path(srdf_path)
        if self.srdf_path is not None:
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            check_srdf_file(self.srdf_path, links)
        self.unbounded_joints = tuple(unbounded_joints)
        self.description = dict(description or {"urdf": str(self.urdf_path)})
        self._data = model.createData()
        self.dim = 2 if self.base_type is BaseType.PLANAR else 3
        self.nb = model.joints[1].nv  # base velocity dimension: 3 or 6
        self._zero_base = np.zeros(self.nb)
        self._scratch_q = pin.neutral(model)
        self.nbq = model.joints[1].nq  # base configuration dimension: 4 or 7
        self._check_joints()
        self.n_joints = model.njoints - 2
        self._joint_ids = list(range(2, model.njoints))
        self.joint_names: tuple[str, ...] = tuple(model.names[j] for j in self._joint_ids)
        self.ee_frame = ee_frame
        self._ee_frame_id = self._find_ee_frame(ee_frame)
        frame = model.frames[self._ee_frame_id]
        self._ee_joint = frame.parentJoint
        self._ee_local = frame.placement.translation.copy()
        self._ee_rotation_local = frame.placement.rotation.copy()
        # Far end of each link segment, in that link's joint frame (n, 3).
        ends = [model.jointPlacements[j + 1].translation.copy() for j in self._joint_ids[:-1]]
        ends.append(self._ee_local.copy())
        self._segment_end_local = np.array(ends)
        self.link_lengths = np.linalg.norm(self._segment_end_local, axis=1)
        nb_q = self.nbq
        self.lower_limits = model.lowerPositionLimit[nb_q:].copy()
        self.upper_limits = model.upperPositionLimit[nb_q:].copy()
        self.total_mass = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))
        if self.total_mass <= 0.0:
            raise ModelError(
                f"{self.urdf_path}: the system has no mass; give the links <inertial> tags"
            )
        if satellite is None:
            base_mass = float(model.inertias[1].mass)
            arm_mass = self.total_mass - base_mass
            if base_mass < arm_mass:
                root = next(
                    (f.name for f in model.frames if f.parentJoint == 1 and f.type == pin.BODY),
                    model.names[1],
                )
                raise ModelError(
                    f"{self.urdf_path}: the URDF's root link '{root}' "
                    f"({base_mass:.3g} kg) is lighter than the arm it carries ({arm_mass:.3g} kg), "
                    "so it cannot be the satellite. Describe the satellite with a [satellite] "
                    "table (mass, size) and mount the arm with [robot] arm_urdf = ... (or "
                    "FreeFloatingRobot.mounted in Python)"
                )
        if self.base_type is BaseType.PLANAR:
            self._check_planar()

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """Visual geometry (meshes) of the system, loaded on first use; ``None`` if none."""
        if self._visual_model is None and self._visual_factory is not None:
            self._visual_model = self._visual_factory()
            self._visual_factory = None
        return self._visual_model

    # ------------------------------------------------------------------ construction checks
    def _check_joints(self) -> None:
        model = self.model
        if model.njoints < 3:
            raise ModelError(
                f"{self.urdf_path}: no movable joint found; the URDF must describe an arm "
                "(revolute or prismatic joints) attached to the satellite root link"
            )
        for j in range(2, model.njoints):
            jm = model.joints[j]
            if jm.nq != 1 or jm.nv != 1:
                raise ModelError(
                    f"{self.urdf_path}: joint '{model.names[j]}' is a {jm.shortname()} "
                    f"(nq={jm.nq}, nv={jm.nv}); only 1-DoF revolute or prismatic joints with "
                    "limits are supported (a 'continuous' joint: give it a 'revolute' type "
                    "and limits)"
                )
            if model.parents[j] != j - 1:
                raise ModelError(
                    f"{self.urdf_path}: joint '{model.names[j]}' branches from "
                    f"'{model.names[model.parents[j]]}'; ovf_pin supports serial arms only"
                )

    def _find_ee_frame(self, name: str) -> int:
        model = self.model
        if not model.existFrame(name):
            names = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise ModelError(
                f"{self.urdf_path}: no frame named '{name}'; frames of links are: "
                + ", ".join(names),
                key="robot.ee_frame",
            )
        # A link's frame wins over a joint's of the same name (URDFs may share names).
        same = [i for i, f in enumerate(model.frames) if f.name == name]
        links = [i for i in same if model.frames[i].type == pin.FrameType.BODY]
        fid = (links or same)[0]
        parent = model.frames[fid].parentJoint
        if parent != model.njoints - 1:
            raise ModelError(
                f"{self.urdf_path}: end-effector frame '{name}' is attached to joint "
                f"'{model.names[parent]}', not to the last joint "
                f"'{model.names[model.njoints - 1]}'; pick a frame on the last link",
                key="robot.ee_frame",
            )
        return fid

    def _check_planar(self) -> None:
        """Every joint must move the arm within the XY plane (z = 0).

        Checked on the world Jacobian at a few configurations: each joint's spatial column
        [v_O; ω] must have ω along z and v_O in the plane, and every joint origin and the end
        effector must lie at z = 0.
        """
        rng = np.random.default_rng(0)
        data = self.model.createData()
        for _ in range(5):
            q = self.configuration(
                rng.uniform(-1, 1, 3), rng.uniform(-1.5, 1.5, self.n_joints), check=False
            )
            pin.computeJointJacobians(self.model, data, q)
            for k, jid in enumerate(self._joint_ids):
                col = data.J[:, self.nb + k]
                p = data.oMi[jid].translation
                if max(abs(col[2]), abs(col[3]), abs(col[4]), abs(p[2])) > 1e-9:
                    raise ModelError(
                        f"{self.urdf_path}: joint '{self.model.names[jid]}' leaves the XY "
                        "plane; a planar base needs revolute joints about z and prismatic "
                        "joints in the plane, with joint origins at z = 0. Use "
                        "base='free_flyer' for a spatial arm."
                    )
            ee = data.oMi[self._ee_joint].act(self._ee_local)
            if abs(ee[2]) > 1e-9:
                raise ModelError(
                    f"{self.urdf_path}: end-effector frame '{self.ee_frame}' is not in the XY "
                    "plane (z != 0); a planar base needs the whole arm at z = 0"
                )

    # ------------------------------------------------------------------ states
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

    # ------------------------------------------------------------------ kinematics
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

    def _dexpinv(self, q: np.ndarray, omega: np.ndarray, vel_base: np.ndarray) -> np.ndarray:
        """Jr(Omega)^-1 applied to a base velocity (nb,): the RKMK correction.

        The derivative of ``pin.difference`` would avoid the solve but loses ~1e-11 near
        Omega = 0 through log6; ``pin.dIntegrate`` stays exact there.
        """
        nb = self.nb
        return _solve(pin.dIntegrate(self.model, q, omega, _ARG1)[:nb, :nb], vel_base)

    def propagate(
        self,
        q: np.ndarray,
        joints_to: np.ndarray,
        reaction_from: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Move the joints along the straight segment to ``joints_to`` at zero momentum.

        The base follows the zero-momentum relation v_b = G(θ) θ̇ (eq. 15); its pose depends on
        the joint path, not on its timing. One RKMK4 step over the segment (parameter s in
        [0, 1], θ̇ = Δθ): split long segments for accuracy (the error is O(|Δθ|^5)).

        Args:
            q: Start configuration (nq,).
            joints_to: Joint positions (n,) at the end of the segment.
            reaction_from: G at the start joints if already known (saves one CRBA).

        Returns:
            (q at the end (nq,), G at the end joints (nb, n)).
        """
        nb, nbq = self.nb, self.nbq
        theta_a = q[nbq:]
        delta = joints_to - theta_a
        g_a = self.reaction(theta_a) if reaction_from is None else reaction_from
        g_m = self.reaction(theta_a + 0.5 * delta)
        g_b = self.reaction(joints_to)
        k1 = g_a @ delta
        xi_m = g_m @ delta
        omega = np.zeros(self.nv)
        omega[:nb] = 0.5 * k1
        k2 = self._dexpinv(q, omega, xi_m)
        omega[:nb] = 0.5 * k2
        k3 = self._dexpinv(q, omega, xi_m)
        omega[:nb] = k3
        k4 = self._dexpinv(q, omega, g_b @ delta)
        step = np.empty(self.nv)
        step[:nb] = (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        step[nb:] = delta
        q_b = pin.integrate(self.model, q, step)
        q_b[nbq:] = joints_to  # exact joint end point, no round-off drift along a path
        return q_b, g_b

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
            (q_next (nq,), v_next (nv,)).

        Raises:
            ConfigurationError: ``q``, ``v`` or ``u`` of the wrong length or not finite, or
                ``dt`` not a positive finite time.
        """
        q = _vec(q, self.nq, "configuration q", finite=False)
        v = _vec(v, self.nv, "velocity v", finite=False)
        u = _vec(u, self.n_joints, "joint torques u", finite=False)
        if not (isinstance(dt, (int, float, np.floating)) and 0.0 < dt < float("inf")):
            raise ConfigurationError(f"time step dt must be a positive finite time [s], got {dt!r}")
        model, data = self.model, self._data
        nb = self.nb
        tau = np.concatenate((self._zero_base, u))
        integ, aba = pin.integrate, pin.aba

        def dexpinv(omega: np.ndarray, vel: np.ndarray) -> np.ndarray:
            # Jr is the identity on the joints: only the base block is corrected.
            return np.concatenate((self._dexpinv(q, omega, vel[:nb]), vel[nb:]))

        # pin.aba returns a new array (not a view of data.ddq), so no copies are needed.
        h = dt
        hh = 0.5 * h
        a1 = aba(model, data, q, v, tau)
        o2 = hh * v
        v2 = v + hh * a1
        a2 = aba(model, data, integ(model, q, o2), v2, tau)
        k2 = dexpinv(o2, v2)
        o3 = hh * k2
        v3 = v + hh * a2
        a3 = aba(model, data, integ(model, q, o3), v3, tau)
        k3 = dexpinv(o3, v3)
        o4 = h * k3
        v4 = v + h * a3
        a4 = aba(model, data, integ(model, q, o4), v4, tau)
        k4 = dexpinv(o4, v4)
        q_next = integ(model, q, (h / 6.0) * (v + 2.0 * (k2 + k3) + k4))
        v_next = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        return q_next, v_next

    # ------------------------------------------------------------------ satellite body
    def satellite_shape(self) -> tuple[np.ndarray, pin.SE3] | None:
        """The box of the satellite (root) link in its URDF, if it has one.

        Read from the root link's visual geometry (or its collision geometry when it has no
        visual box), once, then cached.

        Returns:
            (full side lengths (3,) [m], placement of the box in the satellite frame), or
            ``None`` when the root link has no box (no geometry, or meshes).
        """
        cached = self.__dict__.get("_satellite_shape", ())
        if cached != ():
            return cached
        if self.satellite is not None:  # mounted: the Satellite box, centred on its frame
            shape = (np.array(self.satellite.size, dtype=float), pin.SE3.Identity())
            self.__dict__["_satellite_shape"] = shape
            return shape
        model = self.model
        body = next(
            (
                i
                for i, f in enumerate(model.frames)
                if f.parentJoint == 1 and f.type == pin.FrameType.BODY
            ),
            None,
        )
        shape = None
        for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
            try:
                geoms = pin.buildGeomFromUrdf(model, str(self.urdf_path), kind)
            except Exception:  # meshes that cannot be resolved: no box known
                continue
            for obj in geoms.geometryObjects:
                half = getattr(obj.geometry, "halfSide", None)
                if half is not None and obj.parentJoint == 1 and obj.parentFrame == body:
                    shape = (2.0 * np.array(half, dtype=float), pin.SE3(obj.placement))
                    break
            if shape is not None:
                break
        self.__dict__["_satellite_shape"] = shape
        return shape

    def satellite_box(self, q: np.ndarray) -> Box | None:
        """The satellite body in the world frame at configuration ``q``, from its URDF box.

        Args:
            q: Configuration (nq,).

        Returns:
            A planar rectangle (its cross-section with the XY plane, as seen from above) for
            a planar base, an oriented box for a free flyer; ``None`` if the root link has no
            box geometry (see :meth:`satellite_shape`).
        """
        q = _vec(q, self.nq, "configuration q")
        shape = self.satellite_shape()
        if shape is None:
            return None
        size, placement = shape
        position = np.zeros(3)
        position[: self.dim] = q[: self.dim]
        world = pin.SE3(self.base_rotation(q), position) * placement
        rot = world.rotation
        center = world.translation
        if self.dim == 3:
            return Box.spatial(center, size, rot, "satellite")
        # The box axis closest to the world z axis is the thickness; the other two span the plane.
        k_z = int(np.argmax(np.abs(rot[2])))
        i, j = (k for k in range(3) if k != k_z)
        angle = float(np.arctan2(rot[1, i], rot[0, i]))
        return Box.planar(center[:2], size[i], size[j], angle, "satellite")

    def __repr__(self) -> str:
        return (
            f"FreeFloatingRobot({self.urdf_path.name!r}, base={self.base_type.value!r}, "
            f"joints={list(self.joint_names)}, ee_frame={self.ee_frame!r})"
        )
