"""Mount any URDF arm on a satellite: the satellite-manipulator model of a real arm.

A :class:`Satellite` is a rigid box (mass, size, inertia about its centre of mass). The arm's
URDF is loaded with its collision and visual geometry, its branches off the chain to the end
effector are locked (``pinocchio.buildReducedModel``: their mass stays in the model), and it is
appended to a one-body satellite model at the mount frame (``pinocchio.appendModel``): the arm's
root links merge into the satellite body with their mass. The satellite frame is the frame of
the floating base joint; trajectories give its pose.

Robots shipped by the ``example-robot-data`` package are found by name (:data:`KNOWN_ARMS`);
its share folder is located through the installed distribution's files, never a fixed path.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import MissingDependencyError, ModelError
from ovf_pin.model import BaseType, CollisionMode, FreeFloatingRobot
from ovf_pin.model_check import check_urdf_file
from ovf_pin.obstacles import Box
from ovf_pin.urdf_loading import load_urdf

__all__ = [
    "KNOWN_ARMS",
    "ArmSpec",
    "Satellite",
    "example_robot_data_dir",
    "find_arm",
    "mount_arm",
]

#: Name of the satellite body frame and of its floating joint in a mounted model.
SATELLITE_FRAME = "satellite"
SATELLITE_JOINT = "satellite_base"
MOUNT_FRAME = "mount"
# (an arm that already has frames of these names gets ``ovf_``-prefixed ones instead)


@dataclass(frozen=True)
class Satellite:
    """The satellite body: a rigid box centred on the satellite frame, which is its CoM.

    Attributes:
        mass: Mass [kg], appendages included.
        size: Side lengths (3,) [m] along the satellite frame's axes.
        inertia: Principal moments (ixx, iyy, izz) [kg m^2] about the CoM, or ``None`` for the
            uniform box of that mass and size (give them when the appendages matter).
        appendages: Boxes fixed to the satellite (solar arrays, antennas, a docking fixture),
            each a :class:`~ovf_pin.obstacles.Box` in the satellite frame (spatial for a
            free-flying base, planar for a planar one). They move with the satellite; the arm
            avoids them as it avoids the obstacles (safe zone included) and they are checked
            against the obstacles. Their mass is in ``mass`` and ``inertia``.
    """

    mass: float
    size: tuple[float, float, float]
    inertia: tuple[float, float, float] | None = None
    appendages: tuple[Box, ...] = ()

    def __post_init__(self) -> None:
        mass = _number(self.mass, "satellite mass [kg]")
        size = _positive_triple(self.size, "satellite size [m]")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "size", size)
        if self.inertia is not None:
            inertia = _positive_triple(self.inertia, "satellite inertia [kg m^2]")
            a, b, c = sorted(inertia)
            if c > a + b + 1e-12 * c:
                raise ModelError(
                    f"satellite inertia {list(inertia)} violates the triangle inequality "
                    "(no rigid body has it: each principal moment must be at most the sum of "
                    "the other two)"
                )
            object.__setattr__(self, "inertia", inertia)
        appendages = tuple(self.appendages)
        for i, box in enumerate(appendages):
            if not isinstance(box, Box):
                raise ModelError(
                    f"satellite appendage {i} is a {type(box).__name__}, not a Box (use "
                    "Box.spatial or Box.planar, in the satellite frame)"
                )
        object.__setattr__(self, "appendages", appendages)

    @property
    def principal_inertia(self) -> np.ndarray:
        """(ixx, iyy, izz) [kg m^2] about the CoM: the given ones or the uniform box's."""
        if self.inertia is not None:
            return np.array(self.inertia, dtype=float)
        a, b, c = self.size
        m = self.mass
        return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (``appendages`` only when there are some)."""
        out: dict[str, Any] = {
            "mass": self.mass,
            "size": list(self.size),
            "inertia": None if self.inertia is None else list(self.inertia),
        }
        if self.appendages:
            out["appendages"] = [
                {
                    "name": box.name,
                    "center": box.center.tolist(),
                    "size": box.size.tolist(),
                    "rotation": box.rotation.tolist(),
                }
                for box in self.appendages
            ]
        return out


def _number(value: Any, name: str, *, zero: bool = False) -> float:
    """``value`` as a finite float > 0 (``zero``: >= 0), else a ModelError naming ``name``."""
    kind = "a number >= 0" if zero else "a positive number"
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be {kind}, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(x) or x < 0.0 or (x == 0.0 and not zero):
        raise ModelError(f"{name} must be {kind}, got {value!r}")
    return x


def _positive_triple(value: Any, name: str) -> tuple[float, float, float]:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be 3 positive numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ModelError(f"{name} must be 3 positive numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class ArmSpec:
    """A robot arm shipped by ``example-robot-data``.

    Attributes:
        urdf: URDF path inside the package's ``robots`` folder.
        srdf: SRDF path there (disabled self-collision pairs), or ``None``.
        ee_frame: The default end-effector frame.
        locked_joints: Joints off the chain to the end effector, with the values they are
            locked at [rad] or [m] by default (e.g. gripper fingers).
    """

    urdf: str
    srdf: str | None
    ee_frame: str
    locked_joints: Mapping[str, float] = field(default_factory=dict)


#: Arms found by name (``arm = "ur5"`` in a scenario file).
KNOWN_ARMS: dict[str, ArmSpec] = {
    "ur5": ArmSpec("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", "tool0"),
    "panda": ArmSpec(
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        "panda_hand_tcp",
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    ),
    "kinova": ArmSpec(
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",
        "j2s6s200_end_effector",
    ),
    "xarm7": ArmSpec(
        "xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", "link_eef"
    ),
}


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed ``example-robot-data`` package.

    Raises:
        MissingDependencyError: If the package is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise MissingDependencyError(
            "the robots shipped by example-robot-data ("
            + ", ".join(sorted(KNOWN_ARMS))
            + ') need that package: pip install "ovf-pin[all]" (or example-robot-data)'
        ) from None
    for f in dist.files or []:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            if i > 0 and parts[i - 1] == "example-robot-data":
                return Path(str(dist.locate_file(Path(*parts[: i + 1])))).resolve()
    raise MissingDependencyError(
        "example-robot-data is installed but its robots folder was not found in its files"
    )


def find_arm(name: str) -> tuple[Path, Path | None, ArmSpec, Path]:
    """Locate a known arm: (URDF path, SRDF path or None, spec, package dir for meshes).

    Raises:
        ModelError: Unknown name (the message lists the known ones).
        MissingDependencyError: example-robot-data is not installed.
    """
    key = str(name).lower()
    if key not in KNOWN_ARMS:
        raise ModelError(
            f"no known arm named {name!r}; known arms (from example-robot-data): "
            + ", ".join(sorted(KNOWN_ARMS))
            + ". Give arm_urdf = 'path/arm.urdf' for another one"
        )
    spec = KNOWN_ARMS[key]
    robots = example_robot_data_dir()
    urdf = robots / spec.urdf
    srdf = robots / spec.srdf if spec.srdf else None
    if not urdf.is_file():
        raise MissingDependencyError(
            f"example-robot-data has no {spec.urdf} (looked in {robots}); upgrade it"
        )
    # package://example-robot-data/robots/... resolves against the share folder.
    return urdf, (srdf if srdf is not None and srdf.is_file() else None), spec, robots.parent.parent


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


def mount_arm(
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
) -> FreeFloatingRobot:
    """Mount an arm on a satellite and return the free-floating system.

    Args:
        arm: A URDF path, the name of a robot of :data:`KNOWN_ARMS`, a ``pinocchio.Model``
            (fixed-base arm), or a tuple (model, collision GeometryModel, visual GeometryModel).
        satellite: The satellite body.
        mount_xyz: Position (3,) [m] of the arm's root frame in the satellite frame.
        mount_rpy: Roll, pitch, yaw (3,) [rad] of the arm's root frame in the satellite frame.
        base: ``"free_flyer"`` or ``"planar"`` (then the arm must move in the XY plane).
        ee_frame: End-effector frame; default: the known arm's (required otherwise).
        locked_joints: Joint name -> value [rad] or [m] for joints held fixed (branches off the
            chain to ``ee_frame``, grippers); a known arm's defaults apply when omitted.
        package_dirs: Folders where ``package://`` meshes are found.
        collision: ``"urdf"`` (the arm's collision geometry), ``"capsules"`` or ``"segments"``.
        capsule_radius: Capsule radius [m] for ``collision="capsules"``.
        srdf: SRDF with disabled self-collision pairs; a known arm's by default.
        visual: Load the visual meshes now; otherwise ``robot.visual_model`` loads them when
            first asked for (the viewer), since DAE meshes take seconds.
        mount_tolerance: Depth [m] to which the arm's collision geometry fixed to the
            satellite or on its first joint may reach into the satellite body at rest
            (contact by design, not checked); deeper is refused as a buried mount when a
            scenario is built. Default :data:`~ovf_pin.geometry.MOUNT_TOLERANCE` (5 mm).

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
        from ovf_pin.urdf_loading import unbound_to_revolute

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
            _number(mount_tolerance, "mount_tolerance [m]", zero=True)
        )
    robot = FreeFloatingRobot.from_model(
        model,
        ee_frame,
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
    )
    if arm_vis is None and isinstance(original_arm, (str, Path)) and not visual:
        robot._visual_factory = lambda: mount_arm(original_arm, visual=True, **call).visual_model
    return robot


def _triple(value: Sequence[float], name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr
