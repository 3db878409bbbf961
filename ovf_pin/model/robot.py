"""The robot: a serial arm on a free-floating satellite, built from a URDF or a Pinocchio model.

:class:`FreeFloatingRobot` holds the Pinocchio model and what is read from it once (joints,
end-effector frame, limits, masses) and checks it; its methods come by concept from
:mod:`~ovf_pin.model.configuration` (q and v), :mod:`~ovf_pin.model.kinematics` (points,
Jacobians, the zero-momentum map) and :mod:`~ovf_pin.model.dynamics` (momentum, forward
dynamics, integration).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import ModelError
from ovf_pin.model._numeric import _vec
from ovf_pin.model.configuration import ConfigurationMixin
from ovf_pin.model.dynamics import DynamicsMixin
from ovf_pin.model.kinematics import KinematicsMixin
from ovf_pin.model_check import check_model, check_srdf_file, check_urdf_file
from ovf_pin.model_kinds import BaseType, CollisionMode
from ovf_pin.mounted_model import build_mounted_model
from ovf_pin.obstacles import Box
from ovf_pin.satellite import Satellite

__all__ = ["FreeFloatingRobot", "load_urdf_models"]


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


class FreeFloatingRobot(ConfigurationMixin, KinematicsMixin, DynamicsMixin):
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
