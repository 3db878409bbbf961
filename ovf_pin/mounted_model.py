"""The Pinocchio model of an arm mounted on a satellite.

The arm's URDF is loaded with its collision and visual geometry, its branches off the chain to
the end effector are locked (``pinocchio.buildReducedModel``: their mass stays in the model),
and it is appended to a one-body satellite model at the mount frame (``pinocchio.appendModel``):
the arm's root links merge into the satellite body with their mass. The satellite frame is the
frame of the floating base joint; trajectories give its pose.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin._validation import as_number
from ovf_pin.errors import ModelError
from ovf_pin.known_arms import KNOWN_ARMS, ArmSpec, find_arm
from ovf_pin.model_check import check_urdf_file
from ovf_pin.model_kinds import BaseType, CollisionMode
from ovf_pin.satellite import Satellite
from ovf_pin.urdf_loading import load_urdf, unbound_to_revolute

__all__ = [
    "MOUNT_FRAME",
    "SATELLITE_FRAME",
    "SATELLITE_JOINT",
    "MountedModel",
    "build_mounted_model",
]

#: Name of the satellite body frame and of its floating joint in a mounted model.
SATELLITE_FRAME = "satellite"
SATELLITE_JOINT = "satellite_base"
MOUNT_FRAME = "mount"
# (an arm that already has frames of these names gets ``ovf_``-prefixed ones instead)


@dataclass(frozen=True)
class MountedModel:
    """An arm mounted on a satellite: the model and what a robot is built from it with.

    Attributes:
        model: The satellite-manipulator model (joint 1: the satellite's floating base).
        ee_frame: The end-effector frame.
        collision_model: Collision geometry of the satellite box and the arm.
        visual_model: Visual geometry, or ``None`` when not loaded (see ``visual_loader``).
        satellite: The satellite body.
        source: The arm's URDF file, or ``None`` for a ``pinocchio.Model``.
        collision: What stands for the links in distance queries.
        capsule_radius: Capsule radius [m] for ``collision="capsules"``.
        srdf_path: SRDF with the disabled self-collision pairs, or ``None``.
        unbounded_joints: Names of joints without position limits (URDF ``continuous``).
        description: How the model was built (JSON-ready), for fingerprints and workers.
        package_dirs: Folders where ``package://`` meshes are found.
        visual_loader: Loads the visual geometry later (DAE meshes take seconds), or ``None``.
    """

    model: pin.Model
    ee_frame: str
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel | None
    satellite: Satellite
    source: Path | None
    collision: CollisionMode
    capsule_radius: float
    srdf_path: Path | None
    unbounded_joints: tuple[str, ...]
    description: dict[str, Any]
    package_dirs: list[str]
    visual_loader: Callable[[], pin.GeometryModel | None] | None


def _chain_to(model: pin.Model, joint: int) -> list[int]:
    """Joint ids from the root to ``joint`` (inclusive), universe excluded."""
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


def _free_name(name: str, taken: set[str]) -> str:
    """``name``, or ``ovf_<name>``, ``ovf_<name>_2``... if the arm already uses it."""
    if name not in taken:
        return name
    k, candidate = 1, f"ovf_{name}"
    while candidate in taken:
        k += 1
        candidate = f"ovf_{name}_{k}"
    return candidate


def _unique_frame_names(model: pin.Model) -> dict[str, str]:
    """Give every frame of ``model`` its own name, in place; returns {URDF joint name: new name}.

    A URDF may name a joint like a link (a fixed joint ``gripperStator`` to the link
    ``gripperStator``, a revolute joint ``gripper`` beside the link ``gripper``): Pinocchio then
    has two frames of one name, and ``getFrameId``, ``buildReducedModel`` and ``appendModel``
    refuse it. The link keeps its name (it is what ``ee_frame`` names); the other frames of
    that name become ``<name>_joint`` (a joint, whose joint is renamed with it) or
    ``<name>_frame``, with ``_2``, ``_3``... if those are taken too.
    """
    names = [f.name for f in model.frames]
    keeper: dict[str, int] = {}  # per name: its first link's frame, else its first frame
    for i, frame in enumerate(model.frames):
        first = keeper.setdefault(frame.name, i)
        if frame.type == pin.BODY and model.frames[first].type != pin.BODY:
            keeper[frame.name] = i
    taken = set(names) | set(model.names)
    renamed: dict[str, str] = {}
    for i, frame in enumerate(model.frames):
        name = names[i]
        if keeper[name] == i:
            continue  # a unique name, or the frame that keeps a shared one
        is_joint = frame.type in (pin.JOINT, pin.FIXED_JOINT)
        base = f"{name}_joint" if is_joint else f"{name}_frame"
        new, k = base, 1
        while new in taken:
            k += 1
            new = f"{base}_{k}"
        taken.add(new)
        model.frames[i].name = new
        if frame.type == pin.JOINT and model.names[frame.parentJoint] == name:
            model.names[frame.parentJoint] = new
        if is_joint:
            renamed[name] = new
    return renamed


def _satellite_model(
    satellite: Satellite,
    base: BaseType,
    mount: pin.SE3,
    names: tuple[str, str, str] = (SATELLITE_JOINT, SATELLITE_FRAME, MOUNT_FRAME),
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, int]:
    """A one-body model: the floating satellite, its box geometry, and a mount frame.

    Args:
        satellite: The satellite body.
        base: Its floating joint type.
        mount: Placement of the mount frame in the satellite frame.
        names: Names of the base joint, the satellite body frame and the mount frame (the
            defaults unless the arm already uses them).
    """
    import coal

    joint_name, body_name, mount_name = names
    model = pin.Model()
    model.name = "satellite"
    joint = pin.JointModelPlanar() if base is BaseType.PLANAR else pin.JointModelFreeFlyer()
    jid = model.addJoint(0, joint, pin.SE3.Identity(), joint_name)
    inertia = pin.Inertia(satellite.mass, np.zeros(3), np.diag(satellite.principal_inertia))
    model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    body = model.addBodyFrame(body_name, jid, pin.SE3.Identity(), 0)
    mount_id = model.addFrame(pin.Frame(mount_name, jid, body, mount, pin.FrameType.OP_FRAME))
    geoms = []
    for _ in range(2):
        g = pin.GeometryModel()
        obj = pin.GeometryObject(
            "satellite_body", jid, body, pin.SE3.Identity(), coal.Box(*satellite.size)
        )
        obj.meshColor = np.array([0.75, 0.75, 0.78, 1.0])
        g.addGeometryObject(obj)
        geoms.append(g)
    return model, geoms[0], geoms[1], mount_id


def build_mounted_model(
    arm: str | Path | pin.Model | tuple,
    satellite: Satellite,
    *,
    mount_xyz: Sequence[float] = (0.0, 0.0, 0.0),
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    base: BaseType | str = BaseType.FREE_FLYER,
    ee_frame: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    collision: CollisionMode | str = CollisionMode.URDF,
    capsule_radius: float = 0.0,
    srdf: str | Path | None = None,
    visual: bool = False,
    mount_tolerance: float | None = None,
) -> MountedModel:
    """Assemble the Pinocchio model of an arm mounted on a satellite.

    :func:`ovf_pin.mounting.mount_arm` (which documents the arguments) and
    :meth:`FreeFloatingRobot.mounted <ovf_pin.model.FreeFloatingRobot.mounted>` wrap the result
    in a robot.

    Returns:
        The model, its geometry and how it was built (:class:`MountedModel`).

    Raises:
        ModelError: Unknown arm or frame, a branch left unlocked (the message gives the
            ``locked_joints`` line to add), a mimic joint left free, bad satellite data.
        MissingDependencyError: A known arm asked for without example-robot-data.
    """
    if not isinstance(satellite, Satellite):
        raise ModelError(f"satellite must be a Satellite, got {type(satellite).__name__}")
    base_type = BaseType.parse(base)
    mode = CollisionMode.parse(collision)
    dirs = [str(d) for d in (package_dirs or [])]
    spec: ArmSpec | None = None
    unbounded: tuple[str, ...] = ()
    mimic: dict[str, str] = {}
    source: Path | None = None
    srdf_path = None if srdf is None else Path(srdf)
    arm_name: str | None = None
    call = {
        "satellite": satellite,
        "mount_xyz": mount_xyz,
        "mount_rpy": mount_rpy,
        "base": base,
        "ee_frame": ee_frame,
        "locked_joints": locked_joints,
        "package_dirs": package_dirs,
        "collision": collision,
        "capsule_radius": capsule_radius,
        "srdf": srdf,
        "mount_tolerance": mount_tolerance,
    }
    original_arm = arm
    if isinstance(arm, (str, Path)) and str(arm).lower() in KNOWN_ARMS and not Path(arm).is_file():
        arm_name = str(arm).lower()
        urdf, known_srdf, spec, pkg = find_arm(arm_name)
        dirs.append(str(pkg))
        arm = urdf
        if srdf_path is None:
            srdf_path = known_srdf
    if isinstance(arm, (str, Path)):
        path = Path(arm)
        if not path.is_file():
            raise ModelError(
                f"arm URDF not found: {path} (known arm names: {', '.join(sorted(KNOWN_ARMS))})"
            )
        check_urdf_file(path)  # before Pinocchio: a cycle would crash it, NaN loads as 0
        loaded = load_urdf(
            path, package_dirs=dirs, collision=mode is CollisionMode.URDF, visual=visual
        )
        arm_model, arm_col, arm_vis = loaded.model, loaded.collision, loaded.visual
        unbounded, mimic, source = loaded.unbounded, loaded.mimic, path.resolve()
    elif isinstance(arm, pin.Model):
        arm_model, arm_col, arm_vis = arm, None, None
    elif isinstance(arm, tuple) and len(arm) == 3 and isinstance(arm[0], pin.Model):
        arm_model, arm_col, arm_vis = arm
    else:
        raise ModelError(
            "arm must be a URDF path, a known arm name, a pinocchio.Model or a tuple "
            f"(model, collision_model, visual_model); got {type(arm).__name__}"
        )
    arm_model = pin.Model(arm_model)  # a copy: the caller's model is never modified
    renamed = _unique_frame_names(arm_model)
    if isinstance(arm_model, pin.Model) and any(
        arm_model.joints[j].nq != arm_model.joints[j].nv for j in range(1, arm_model.njoints)
    ):
        arm_model, unbounded = unbound_to_revolute(arm_model)
    if ee_frame is None:
        if spec is None:
            raise ModelError(
                "give ee_frame: the name of the end-effector frame of the arm",
                key="robot.ee_frame",
            )
        ee_frame = spec.ee_frame
    if not arm_model.existFrame(ee_frame):
        names = [f.name for f in arm_model.frames if f.type in (pin.BODY, pin.OP_FRAME)]
        raise ModelError(
            f"{source or 'arm'}: no frame named '{ee_frame}'; frames of links are: "
            + ", ".join(names),
            key="robot.ee_frame",
        )
    locks = dict(spec.locked_joints) if (spec is not None and locked_joints is None) else {}
    locks.update(dict(locked_joints or {}))
    # Lock joints by name: check names and values against the arm's joints and limits.
    lock_ids = []
    q_ref = pin.neutral(arm_model)
    for name, value in locks.items():
        model_name = name if arm_model.existJointName(name) else renamed.get(name, name)
        if not arm_model.existJointName(model_name):
            movable = [arm_model.names[j] for j in range(1, arm_model.njoints)]
            raise ModelError(
                f"locked joint '{name}' is not a joint of the arm; its joints are: "
                + ", ".join(movable),
                key="robot.locked_joints",
            )
        jid = arm_model.getJointId(model_name)
        jm = arm_model.joints[jid]
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ModelError(
                f"locked joint '{name}': value must be a number, got {value!r}",
                key="robot.locked_joints",
            ) from None
        lo = arm_model.lowerPositionLimit[jm.idx_q]
        hi = arm_model.upperPositionLimit[jm.idx_q]
        if not np.isfinite(x) or not lo <= x <= hi:
            raise ModelError(
                f"locked joint '{name}' = {value!r} is outside its limits "
                f"[{float(lo)}, {float(hi)}]",
                key="robot.locked_joints",
            )
        q_ref[jm.idx_q] = x
        lock_ids.append(jid)
    ee_joint = arm_model.frames[arm_model.getFrameId(ee_frame)].parentJoint
    chain = set(_chain_to(arm_model, ee_joint))
    original = {new: old for old, new in renamed.items()}  # model joint name -> URDF's
    free = [
        original.get(arm_model.names[j], arm_model.names[j])
        for j in range(1, arm_model.njoints)
        if j not in lock_ids
    ]
    free_mimic = [n for n in free if n in mimic]
    if free_mimic:
        name = free_mimic[0]
        raise ModelError(
            f"joint '{name}' mimics '{mimic[name]}'; ovf_pin does not couple joints: lock both, "
            f"e.g. locked_joints = {{ {name} = 0.0, {mimic[name]} = 0.0 }}",
            key="robot.locked_joints",
        )
    off_chain = [
        original.get(arm_model.names[j], arm_model.names[j])
        for j in range(1, arm_model.njoints)
        if j not in lock_ids and j not in chain
    ]
    if off_chain:
        line = ", ".join(f"{n} = 0.0" for n in off_chain)
        raise ModelError(
            f"{source or 'arm'}: joint(s) {off_chain} branch off the chain to '{ee_frame}'; "
            f"lock them: locked_joints = {{ {line} }}",
            key="robot.locked_joints",
        )
    geoms = [g for g in (arm_col, arm_vis) if g is not None]
    if lock_ids:
        reduced = pin.buildReducedModel(arm_model, geoms, sorted(lock_ids), q_ref)
        arm_model, geoms = reduced[0], list(reduced[1])
    if arm_col is not None:
        arm_col = geoms[0]
        arm_vis = geoms[1] if arm_vis is not None else None
    elif arm_vis is not None:
        arm_vis = geoms[0]
    mount = pin.SE3(
        pin.rpy.rpyToMatrix(*_triple(mount_rpy, "mount_rpy")), _triple(mount_xyz, "mount_xyz")
    )
    taken = {f.name for f in arm_model.frames} | set(arm_model.names)
    names = tuple(_free_name(n, taken) for n in (SATELLITE_JOINT, SATELLITE_FRAME, MOUNT_FRAME))
    sat_model, sat_col, sat_vis, mount_id = _satellite_model(satellite, base_type, mount, names)
    model, col = pin.appendModel(
        sat_model, arm_model, sat_col, arm_col or pin.GeometryModel(), mount_id, pin.SE3.Identity()
    )
    _, vis = pin.appendModel(
        sat_model, arm_model, sat_vis, arm_vis or pin.GeometryModel(), mount_id, pin.SE3.Identity()
    )
    if mode is CollisionMode.URDF and (arm_col is None or arm_col.ngeoms == 0):
        raise ModelError(
            f"{source or 'arm'} has no collision geometry; use collision = 'capsules' "
            "(with capsule_radius) or 'segments'"
        )
    description = {
        "arm": arm_name or (str(source) if source else "pinocchio.Model"),
        "satellite": satellite.to_dict(),
        "mount_xyz": list(_triple(mount_xyz, "mount_xyz")),
        "mount_rpy": list(_triple(mount_rpy, "mount_rpy")),
        "base": base_type.value,
        "ee_frame": ee_frame,
        "locked_joints": {k: float(v) for k, v in locks.items()},
        "collision": mode.value,
        "capsule_radius": float(capsule_radius),
    }
    if mount_tolerance is not None:
        description["mount_tolerance"] = float(
            as_number(mount_tolerance, "mount_tolerance [m]", zero=True, error=ModelError)
        )
    loader = None
    if arm_vis is None and isinstance(original_arm, (str, Path)) and not visual:

        def loader() -> pin.GeometryModel | None:
            return build_mounted_model(original_arm, visual=True, **call).visual_model

    return MountedModel(
        model=model,
        ee_frame=ee_frame,
        collision_model=col,
        visual_model=vis if arm_vis is not None else None,
        satellite=satellite,
        source=source,
        collision=mode,
        capsule_radius=capsule_radius,
        srdf_path=srdf_path,
        unbounded_joints=unbounded,
        description=description,
        package_dirs=dirs,
        visual_loader=loader,
    )


def _triple(value: Sequence[float], name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr
