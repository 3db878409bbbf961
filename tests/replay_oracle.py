"""An independent replay of planned trajectories of arms mounted on a free-floating satellite.

This module re-checks a plan from its *description* alone (the ``[satellite]`` table, the mount,
the arm URDF, the locked joints, the real obstacles), without ovf_pin's model code: it imports
nothing from ``ovf_pin``. It

1. writes its own combined URDF text (:func:`combined_urdf`): a ``satellite`` link with the box
   inertia and a collision box, a fixed joint at the mount to the arm's root link, the arm's
   links and joints copied from its file (locked joints become fixed joints at their values,
   continuous joints become revolute joints, mesh paths resolved to absolute files), and loads
   it with ``pinocchio.buildModelsFromUrdf`` on a ``JointModelFreeFlyer`` root, collision
   geometry included (Pinocchio merges fixed-joint links into their parent body, so the arm's
   root links and locked fingers keep their mass);
2. re-integrates the satellite pose from the joint path alone at zero momentum
   (:meth:`OracleModel.replay_base`): the joints move linearly between trajectory samples,
   v_b = -M_bb^-1 M_bm θ̇ (base-frame twist, from ``pinocchio.crba`` of its own model), and
   the pose (position, unit quaternion) is integrated with ``scipy.integrate.solve_ivp``
   (DOP853, rtol 1e-11, atol 1e-13) using its own quaternion kinematics (no ``pin.integrate``);
3. checks the URDF collision meshes against the real (not enlarged) boxes and the satellite
   body box, densely along the path: every trajectory segment is split until no point of any
   collision geometry moves more than ``max_motion`` (2 mm) between consecutive checks (bound
   |Δt_g| + ||ΔR_g||_2 r_g, r_g the radius of the geometry's bounding sphere about its frame,
   times 1.05 for the arc), so an overlap deeper than about ``max_motion / 2`` cannot fall
   between two checks. At each check: ``pinocchio.computeCollisions`` on the meshes (the
   verdict), ``pinocchio.computeDistances`` on their convex hulls (qhull; a hull contains its
   mesh, so its distance is a lower bound), and ``pinocchio.computeDistance`` on the meshes for
   every pair whose hull distance could beat the smallest distance found so far, so the
   reported clearance is the meshes' own.

Coal's signed distance between a triangle mesh and a box is not a penetration depth once they
overlap, so a colliding pair gets two depths: a lower bound (the deepest triangle-box contact:
separating the solid separates each of its triangles) and an upper bound (the depth between the
mesh's convex hull and the box, by GJK/EPA).

Satellite-body pairs: the satellite box against every arm geometry, except those that touch it
by design: geometry fixed to the satellite or on the first moving joint whose hull reaches at
most ``mount_tolerance`` (5 mm unless the scenario says) into the box at the initial state (a
base plate flush with the mount face). Deeper is reported as a penetration (a buried mount).
Obstacle pairs: every geometry (satellite box and arm root included) against every real box.
"""

from __future__ import annotations

import copy
import importlib.metadata
import math
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ARMS",
    "MountDescription",
    "OracleModel",
    "ReplayReport",
    "ScenarioDescription",
    "arm_description",
    "combined_urdf",
    "read_scenario",
    "replay",
    "urdf_link_masses",
]

SATELLITE_LINK = "oracle_satellite"
SATELLITE_BOX = "oracle_satellite_box"

#: The robots of example-robot-data a scenario may name: URDF (under ``robots/``), end-effector
#: frame, joints locked by default. Written from the URDF files, as a user would.
ARMS: dict[str, tuple[str, str, dict[str, float]]] = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", {}),
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    ),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", {}),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef", {}),
}


# ---------------------------------------------------------------------- descriptions
def example_robot_data_share() -> Path:
    """The ``share/example-robot-data`` folder, found from the distribution's package.xml."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        p = Path(str(f))
        if p.name == "package.xml" and p.parent.name == "example-robot-data":
            return Path(str(dist.locate_file(p))).resolve().parent
    raise FileNotFoundError("example-robot-data has no share/example-robot-data/package.xml")


@dataclass(frozen=True)
class MountDescription:
    """What a scenario says about the robot (SI units, frames as in the issue's keys).

    Attributes:
        urdf: The arm's URDF file.
        package_dirs: Folders that hold the ``package://`` packages.
        mass: Satellite mass [kg].
        size: Satellite box sides (3,) [m], centred on the satellite frame (its CoM).
        inertia: Principal moments (3,) [kg m^2] about the CoM.
        mount_xyz: Arm root frame position in the satellite frame (3,) [m].
        mount_rpy: Arm root frame roll, pitch, yaw in the satellite frame (3,) [rad].
        ee_frame: End-effector frame name.
        locked_joints: Joint name -> locked value [rad] or [m].
        mount_tolerance: Depth [m] to which geometry fixed to the satellite or on the first
            moving joint may reach into the satellite box at rest (contact by design).
        appendages: Boxes fixed to the satellite: (centre (3,) [m], sides (3,) [m], rotation
            (3, 3) box to satellite frame).
    """

    urdf: Path
    package_dirs: tuple[Path, ...]
    mass: float
    size: tuple[float, float, float]
    inertia: tuple[float, float, float]
    mount_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ee_frame: str = "tool0"
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    mount_tolerance: float = 0.005
    appendages: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...] = ()


def box_inertia(mass: float, size: Sequence[float]) -> tuple[float, float, float]:
    """Principal moments [kg m^2] of a uniform box of ``mass`` [kg] and sides ``size`` [m]."""
    a, b, c = (float(s) for s in size)
    k = mass / 12.0
    return (k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b))


def arm_description(
    arm: str | Path,
    *,
    mass: float = 150.0,
    size: Sequence[float] = (0.8, 0.8, 0.8),
    inertia: Sequence[float] | None = None,
    mount_xyz: Sequence[float] = (0.0, 0.0, 0.4),
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    ee_frame: str | None = None,
    locked_joints: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] = (),
    mount_tolerance: float = 0.005,
    appendages: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = (),
) -> MountDescription:
    """A :class:`MountDescription` for a known arm name or a URDF path."""
    dirs = [Path(d) for d in package_dirs]
    default_ee, default_locks = "tool0", {}
    if str(arm).lower() in ARMS and not Path(arm).is_file():
        sub, default_ee, default_locks = ARMS[str(arm).lower()]
        share = example_robot_data_share()
        urdf = share / "robots" / sub
        dirs.append(share.parent)  # package://example-robot-data/... resolves from share/
    else:
        urdf = Path(arm)
        for sub, ee, locks in ARMS.values():
            if urdf.as_posix().endswith(sub):
                default_ee, default_locks = ee, locks
                dirs.append(urdf.resolve().parents[sub.count("/") + 2])
                break
    return MountDescription(
        urdf=urdf,
        package_dirs=tuple(dirs),
        mass=float(mass),
        size=tuple(float(s) for s in size),
        inertia=tuple(float(i) for i in (inertia or box_inertia(mass, size))),
        mount_xyz=tuple(float(x) for x in mount_xyz),
        mount_rpy=tuple(float(x) for x in mount_rpy),
        ee_frame=ee_frame or default_ee,
        locked_joints=dict(default_locks if locked_joints is None else locked_joints),
        mount_tolerance=float(mount_tolerance),
        appendages=tuple(appendages),
    )


@dataclass(frozen=True)
class ScenarioDescription:
    """A scenario file read by the oracle's own parser.

    Attributes:
        mount: The robot.
        base_pose: Initial satellite pose (7,): x, y, z [m], qx, qy, qz, qw.
        joints: Initial joint positions (n,), in the arm's chain order.
        boxes: Real obstacles: (centre (3,) [m], sides (3,) [m], rotation (3, 3) box to world).
        target: Default target (3,) [m] or ``None``.
    """

    mount: MountDescription
    base_pose: np.ndarray
    joints: np.ndarray
    boxes: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    target: np.ndarray | None


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) to a rotation matrix: Rz(y) Ry(p) Rx(r)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix` (pitch in [-pi/2, pi/2])."""
    pitch = math.atan2(-rot[2, 0], math.hypot(rot[0, 0], rot[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:  # gimbal lock: put everything in yaw
        return 0.0, pitch, math.atan2(-rot[0, 1], rot[1, 1])
    return math.atan2(rot[2, 1], rot[2, 2]), pitch, math.atan2(rot[1, 0], rot[0, 0])


def quat_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    return out / np.linalg.norm(out)


def rotation_angle(quat_a: Sequence[float], quat_b: Sequence[float]) -> float:
    """Angle [rad] of the rotation between two attitudes given as quaternions (x, y, z, w).

    2 atan2(|v|, |w|) of q_a^-1 q_b: accurate for small angles, unlike acos of a trace.
    """
    xa, ya, za, wa = np.asarray(quat_a, dtype=float) / np.linalg.norm(quat_a)
    xb, yb, zb, wb = np.asarray(quat_b, dtype=float) / np.linalg.norm(quat_b)
    # conj(a) ⊗ b
    w = wa * wb + xa * xb + ya * yb + za * zb
    v = np.array(
        [
            wa * xb - xa * wb - ya * zb + za * yb,
            wa * yb - ya * wb - za * xb + xa * zb,
            wa * zb - za * wb - xa * yb + ya * xb,
        ]
    )
    return 2.0 * math.atan2(float(np.linalg.norm(v)), abs(w))


def quat_matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), normalized first."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=float) / np.linalg.norm(quat_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def read_scenario(path: str | Path) -> ScenarioDescription:
    """Read a mounted-arm scenario file (TOML) with the oracle's own parser.

    Only the mounted-arm keys are read: ``[satellite]``, ``[robot]`` (``arm`` or ``arm_urdf``,
    ``package_dirs``, ``mount_xyz``, ``mount_rpy``/``mount_rpy_deg``, ``ee_frame``,
    ``locked_joints``; ``base`` must be ``"free_flyer"``), ``[initial]``, ``[[obstacles]]``,
    ``[target]``.
    """
    path = Path(path)
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    sat, rob = doc["satellite"], doc["robot"]
    if rob.get("base", "free_flyer") != "free_flyer":
        raise ValueError("the oracle replays free-flyer scenarios only")
    rpy = (
        np.deg2rad(rob["mount_rpy_deg"])
        if "mount_rpy_deg" in rob
        else rob.get("mount_rpy", [0] * 3)
    )
    arm = rob["arm"] if "arm" in rob else (path.parent / rob["arm_urdf"]).resolve()
    mount = arm_description(
        arm,
        mass=sat["mass"],
        size=sat["size"],
        inertia=sat.get("inertia"),
        mount_xyz=rob.get("mount_xyz", [0.0, 0.0, 0.0]),
        mount_rpy=rpy,
        ee_frame=rob.get("ee_frame"),
        locked_joints=rob.get("locked_joints"),
        package_dirs=[(path.parent / d).resolve() for d in rob.get("package_dirs", [])],
        mount_tolerance=rob.get("mount_tolerance", 0.005),
        appendages=[_box_table(b) for b in sat.get("appendages", [])],
    )
    ini = doc["initial"]
    if "base_pose" in ini:
        base = np.array(ini["base_pose"], dtype=float)
        base[3:] /= np.linalg.norm(base[3:])
    else:
        pos = np.array(ini.get("base_position", [0.0, 0.0, 0.0]), dtype=float)
        brpy = (
            np.deg2rad(ini["base_rpy_deg"])
            if "base_rpy_deg" in ini
            else ini.get("base_rpy", [0] * 3)
        )
        base = np.concatenate([pos, quat_from_matrix(rpy_matrix(brpy))])
    joints = (
        np.deg2rad(ini["joints_deg"]) if "joints_deg" in ini else np.array(ini["joints"], float)
    )
    boxes = [_box_table(ob) for ob in doc.get("obstacles", [])]
    target = doc.get("target", {}).get("default")
    return ScenarioDescription(
        mount,
        base,
        np.asarray(joints, dtype=float),
        tuple(boxes),
        None if target is None else np.array(target, dtype=float),
    )


def _box_table(tab: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, sides, rotation) of a spatial box table (``center``, ``size``, ``rpy[_deg]``)."""
    rpy = np.deg2rad(tab["rpy_deg"]) if "rpy_deg" in tab else tab.get("rpy", [0.0] * 3)
    return (np.array(tab["center"], float), np.array(tab["size"], float), rpy_matrix(rpy))


# ---------------------------------------------------------------------- the combined URDF
def _resolve_mesh(filename: str, urdf: Path, package_dirs: Sequence[Path]) -> str:
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for d in package_dirs:
            if (Path(d) / rest).is_file():
                return str((Path(d) / rest).resolve())
        raise FileNotFoundError(f"{filename} not found under {list(map(str, package_dirs))}")
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    p = Path(filename)
    return str(p if p.is_absolute() else (urdf.parent / p).resolve())


def _origin(elem: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    o = elem.find("origin")
    if o is None:
        return np.eye(3), np.zeros(3)
    xyz = np.array([float(x) for x in o.get("xyz", "0 0 0").split()])
    rpy = [float(x) for x in o.get("rpy", "0 0 0").split()]
    return rpy_matrix(rpy), xyz


def _set_origin(elem: ET.Element, rot: np.ndarray, xyz: np.ndarray) -> None:
    o = elem.find("origin")
    if o is None:
        o = ET.SubElement(elem, "origin")
    o.set("xyz", " ".join(repr(float(x)) for x in xyz))
    o.set("rpy", " ".join(repr(float(x)) for x in matrix_rpy(rot)))


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by ``angle`` [rad] about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def urdf_link_masses(urdf: str | Path) -> dict[str, float]:
    """Link name -> ``<inertial><mass value>`` [kg] of a URDF file (0 for links without one)."""
    root = ET.parse(urdf).getroot()
    out = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        out[link.get("name")] = 0.0 if m is None else float(m.get("value"))
    return out


def chain_joints(urdf: str | Path, ee_link_or_frame: str) -> list[str]:
    """Movable joints (not fixed) from the root link to ``ee_link_or_frame``, root first."""
    root = ET.parse(urdf).getroot()
    parent_joint = {j.find("child").get("link"): j for j in root.findall("joint")}
    out = []
    link = ee_link_or_frame
    while link in parent_joint:
        j = parent_joint[link]
        if j.get("type") != "fixed":
            out.append(j.get("name"))
        link = j.find("parent").get("link")
    return out[::-1]


def combined_urdf(mount: MountDescription, *, with_visuals: bool = False) -> str:
    """The satellite-manipulator as one URDF text (see the module docstring).

    Raises:
        ValueError: A mimic joint left free, a locked joint that does not exist.
    """
    src = ET.parse(mount.urdf).getroot()
    links = src.findall("link")
    joints = src.findall("joint")
    children = {j.find("child").get("link") for j in joints}
    roots = [lk.get("name") for lk in links if lk.get("name") not in children]
    if len(roots) != 1:
        raise ValueError(f"{mount.urdf}: expected one root link, found {roots}")
    names = {j.get("name") for j in joints}
    unknown = set(mount.locked_joints) - names
    if unknown:
        raise ValueError(f"locked joints {sorted(unknown)} are not joints of {mount.urdf}")
    out = ET.Element("robot", name="oracle_" + src.get("name", "arm"))
    # The satellite: inertia about its CoM at the link origin, and the collision box.
    sat = ET.SubElement(out, "link", name=SATELLITE_LINK)
    inertial = ET.SubElement(sat, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(mount.mass))
    ixx, iyy, izz = mount.inertia
    ET.SubElement(
        inertial, "inertia", ixx=repr(ixx), iyy=repr(iyy), izz=repr(izz), ixy="0", ixz="0", iyz="0"
    )
    col = ET.SubElement(sat, "collision", name=SATELLITE_BOX)
    ET.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(ET.SubElement(col, "geometry"), "box", size=" ".join(map(repr, mount.size)))
    for k, (center, size, rot) in enumerate(mount.appendages):  # after the body box
        col = ET.SubElement(sat, "collision", name=f"oracle_appendage_{k}")
        ET.SubElement(
            col,
            "origin",
            xyz=" ".join(repr(float(x)) for x in center),
            rpy=" ".join(repr(float(x)) for x in matrix_rpy(rot)),
        )
        ET.SubElement(
            ET.SubElement(col, "geometry"), "box", size=" ".join(repr(float(x)) for x in size)
        )
    mj = ET.SubElement(out, "joint", name="oracle_mount", type="fixed")
    ET.SubElement(mj, "parent", link=SATELLITE_LINK)
    ET.SubElement(mj, "child", link=roots[0])
    ET.SubElement(
        mj,
        "origin",
        xyz=" ".join(map(repr, mount.mount_xyz)),
        rpy=" ".join(map(repr, mount.mount_rpy)),
    )
    for link in links:
        new = copy.deepcopy(link)
        if not with_visuals:
            for v in new.findall("visual"):
                new.remove(v)
        for mesh in new.iter("mesh"):
            mesh.set(
                "filename", _resolve_mesh(mesh.get("filename"), mount.urdf, mount.package_dirs)
            )
        out.append(new)
    for joint in joints:
        new = copy.deepcopy(joint)
        name = new.get("name")
        kind = new.get("type")
        mimic = new.find("mimic")
        if name in mount.locked_joints and kind != "fixed":
            value = float(mount.locked_joints[name])
            axis_el = new.find("axis")
            axis = np.array(
                [float(x) for x in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()]
            )
            axis /= np.linalg.norm(axis)
            rot, xyz = _origin(new)
            if kind == "prismatic":
                xyz = xyz + rot @ (value * axis)
            else:  # revolute or continuous
                rot = rot @ _axis_rotation(axis, value)
            _set_origin(new, rot, xyz)
            new.set("type", "fixed")
            for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller"):
                for el in new.findall(tag):
                    new.remove(el)
        elif mimic is not None and kind != "fixed":
            raise ValueError(f"joint {name!r} mimics {mimic.get('joint')!r}: lock both")
        elif kind == "continuous":
            new.set("type", "revolute")
            lim = new.find("limit")
            if lim is None:
                lim = ET.SubElement(new, "limit", effort="0", velocity="0")
            lim.set("lower", "-1e6")
            lim.set("upper", "1e6")
        out.append(new)
    return ET.tostring(out, encoding="unicode")


# ---------------------------------------------------------------------- the model
class OracleModel:
    """The satellite-manipulator built from :func:`combined_urdf` (free-flyer root).

    Attributes:
        model: Pinocchio model (joint 1: the satellite's free flyer; gravity zero).
        geometry: Collision geometry with the real boxes and the checked pairs, or ``None``.
        joint_names: Arm joint names in the model's order.
        chain: Arm joint names in the chain order of the URDF (root to end effector).
    """

    def __init__(
        self,
        mount: MountDescription,
        boxes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = (),
        *,
        collision: bool = True,
    ):
        self.mount = mount
        text = combined_urdf(mount)
        with tempfile.TemporaryDirectory() as tmp:
            file = Path(tmp) / "oracle.urdf"
            file.write_text(text, encoding="utf-8")
            if collision:
                self.model, geom = pin.buildModelsFromUrdf(
                    str(file),
                    root_joint=pin.JointModelFreeFlyer(),
                    geometry_types=pin.GeometryType.COLLISION,
                )
            else:
                self.model, geom = (
                    pin.buildModelFromUrdf(str(file), pin.JointModelFreeFlyer()),
                    None,
                )
        self.model.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self.joint_names = tuple(self.model.names[j] for j in range(2, self.model.njoints))
        for j in range(2, self.model.njoints):
            if self.model.joints[j].nq != 1:
                raise ValueError(f"joint {self.model.names[j]} has nq != 1")
        self.chain = tuple(
            n for n in chain_joints(mount.urdf, mount.ee_frame) if n not in mount.locked_joints
        )
        if sorted(self.chain) != sorted(self.joint_names):
            raise ValueError(f"free joints {self.joint_names} are not the chain {self.chain}")
        # A link's frame wins over a joint's of the same name (URDFs may share names).
        same = [i for i, f in enumerate(self.model.frames) if f.name == mount.ee_frame]
        links = [i for i in same if self.model.frames[i].type == pin.FrameType.BODY]
        self.ee_id = (links or same or [self.model.nframes])[0]
        if self.ee_id >= self.model.nframes:
            raise ValueError(f"no frame {mount.ee_frame!r}")
        self.geometry = None if geom is None else self._add_boxes(geom, boxes)
        self.geometry_data = None if geom is None else pin.GeometryData(self.geometry)
        if geom is not None:
            self._build_hulls()

    # -- geometry
    def _add_boxes(
        self, geom: pin.GeometryModel, boxes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]
    ) -> pin.GeometryModel:
        # Pinocchio names a link's collision objects "<link>_<index>": the satellite's body
        # box first, then its appendages.
        on_satellite = [
            i
            for i, g in enumerate(geom.geometryObjects)
            if g.name.startswith(SATELLITE_LINK + "_") and isinstance(g.geometry, coal.Box)
        ]
        sat_box = on_satellite[0]
        self.appendage_ids = on_satellite[1 : 1 + len(self.mount.appendages)]
        arm = [i for i in range(geom.ngeoms) if i not in self.appendage_ids]
        self.box_ids = []
        for k, (center, size, rot) in enumerate(boxes):
            obj = pin.GeometryObject(
                f"oracle_box_{k}",
                0,
                0,
                pin.SE3(np.asarray(rot), np.asarray(center)),
                coal.Box(*size),
            )
            self.box_ids.append(geom.addGeometryObject(obj))
        self.pair_kind: list[str] = []
        self.pair_joint: list[int] = []  # the arm geometry's joint (1: fixed to the satellite)
        for i in arm:
            g = geom.geometryObjects[i]
            if i != sat_box:
                geom.addCollisionPair(pin.CollisionPair(sat_box, i))
                self.pair_kind.append("satellite")
                self.pair_joint.append(int(g.parentJoint))
        for a in self.appendage_ids:  # against the arm off the satellite
            for i in arm:
                if geom.geometryObjects[i].parentJoint >= 2:
                    geom.addCollisionPair(pin.CollisionPair(a, i))
                    self.pair_kind.append("appendage")
                    self.pair_joint.append(int(geom.geometryObjects[i].parentJoint))
        for b in self.box_ids:
            for i in arm + self.appendage_ids:
                geom.addCollisionPair(pin.CollisionPair(i, b))
                self.pair_kind.append("obstacle")
                self.pair_joint.append(int(geom.geometryObjects[i].parentJoint))
        # Bounding-sphere radius of each arm geometry about its own frame [m].
        self.radius = np.zeros(geom.ngeoms)
        for i in arm + self.appendage_ids:
            shape = geom.geometryObjects[i].geometry
            shape.computeLocalAABB()
            self.radius[i] = float(np.linalg.norm(shape.aabb_center)) + float(shape.aabb_radius)
        self.moving = np.array(arm + self.appendage_ids)
        return geom

    # -- configurations
    def q(self, base_pose: np.ndarray, joints: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """Configuration (nq,) from a base pose (7,) and joints given in the order ``names``."""
        by_name = dict(zip(names, joints, strict=True))
        return np.concatenate([base_pose, [by_name[n] for n in self.joint_names]])

    def to_model_order(self, joints: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """Joint columns (..., n) reordered from ``names`` to the model's order."""
        idx = [list(names).index(n) for n in self.joint_names]
        return np.asarray(joints)[..., idx]

    def ee(self, q: np.ndarray) -> np.ndarray:
        """End-effector position (3,) [m], world frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_id].translation.copy()

    def ee_rotation(self, q: np.ndarray) -> np.ndarray:
        """End-effector frame orientation (3, 3), world frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_id].rotation.copy()

    @property
    def total_mass(self) -> float:
        """Sum of all body masses [kg]."""
        return float(sum(self.model.inertias[j].mass for j in range(self.model.njoints)))

    def com(self, q: np.ndarray) -> np.ndarray:
        """System CoM (3,) [m] as Σ m_i c_i / Σ m_i over the bodies (world frame)."""
        pin.forwardKinematics(self.model, self.data, q)
        num = np.zeros(3)
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            num += inertia.mass * self.data.oMi[j].act(inertia.lever)
        return num / self.total_mass

    def momentum(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Σ m v_c, Σ (R I R^T ω + c × m v_c)) [kg m/s], [kg m^2/s], world frame, origin."""
        pin.forwardKinematics(self.model, self.data, q, v)
        lin, ang = np.zeros(3), np.zeros(3)
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            omi = self.data.oMi[j]
            vel = self.data.v[j]
            c = omi.act(inertia.lever)
            v_c = omi.rotation @ (vel.linear + np.cross(vel.angular, inertia.lever))
            w = omi.rotation @ vel.angular
            lin += inertia.mass * v_c
            ang += omi.rotation @ inertia.inertia @ omi.rotation.T @ w + np.cross(
                c, inertia.mass * v_c
            )
        return lin, ang

    # -- zero-momentum base motion
    def base_twist(self, joints: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """Base twist (6,) (linear, angular; satellite frame) at zero momentum for θ̇.

        ``joints`` and ``rates`` in the model's order. M in this convention does not depend on
        the base pose.
        """
        q = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], joints])
        M = pin.crba(self.model, self.data, q)
        return -np.linalg.solve(M[:6, :6], M[:6, 6:] @ rates)

    def propagate(self, base_pose: np.ndarray, theta_a: np.ndarray, theta_b: np.ndarray):
        """Base motion along the straight joint segment a -> b (s in [0, 1]) at zero momentum.

        Returns:
            (pose at s = 1 (7,), a function s (m,) -> poses (m, 7) on the segment).
        """
        delta = theta_b - theta_a

        def rhs(s: float, y: np.ndarray) -> np.ndarray:
            twist = self.base_twist(theta_a + s * delta, delta)
            x, yq, z, w = y[3:] / np.linalg.norm(y[3:])
            rot = quat_matrix((x, yq, z, w))
            wx, wy, wz = twist[3:]
            # q_dot = 0.5 q ⊗ (ω, 0), body-frame ω; quaternion stored (x, y, z, w).
            dq = 0.5 * np.array(
                [
                    w * wx + yq * wz - z * wy,
                    w * wy + z * wx - x * wz,
                    w * wz + x * wy - yq * wx,
                    -x * wx - yq * wy - z * wz,
                ]
            )
            return np.concatenate([rot @ twist[:3], dq])

        sol = solve_ivp(
            rhs,
            (0.0, 1.0),
            np.asarray(base_pose, dtype=float),
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            dense_output=True,
        )
        end = sol.y[:, -1].copy()
        end[3:] /= np.linalg.norm(end[3:])

        def dense(s: np.ndarray) -> np.ndarray:
            poses = np.atleast_2d(sol.sol(np.asarray(s, dtype=float)).T)
            poses[:, 3:] /= np.linalg.norm(poses[:, 3:], axis=1, keepdims=True)
            return poses

        return end, dense

    def replay_base(self, base0: np.ndarray, path: np.ndarray) -> tuple[np.ndarray, list]:
        """Base poses (N, 7) along a joint path (N, n) (model order) from ``base0`` (7,).

        Returns:
            (poses at the samples, per segment the dense-output function of
            :meth:`propagate`).
        """
        out = [np.asarray(base0, dtype=float)]
        dense = []
        for k in range(len(path) - 1):
            end, f = self.propagate(out[-1], path[k], path[k + 1])
            out.append(end)
            dense.append(f)
        return np.array(out), dense

    # -- collision
    def _build_hulls(self) -> None:
        """A copy of the geometry model with each mesh replaced by its convex hull."""
        self.hulls = pin.GeometryModel()
        for g in self.geometry.geometryObjects:
            h = pin.GeometryObject(g)
            if isinstance(g.geometry, coal.BVHModelBase):
                # A real hull (qhull): buildConvexRepresentation would take the mesh as convex.
                # (It returns whether the mesh was convex already.)
                g.geometry.buildConvexHull(False, "Qt")
                if g.geometry.convex is None:
                    raise ValueError(f"qhull failed on the mesh of {g.name}")
                h.geometry = g.geometry.convex
            self.hulls.addGeometryObject(h)
        for cp in self.geometry.collisionPairs:
            self.hulls.addCollisionPair(pin.CollisionPair(cp.first, cp.second))
        self.hull_data = pin.GeometryData(self.hulls)

    def placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations (G, 3) and rotations (G, 3, 3) of the moving geometries."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
        oMg = self.geometry_data.oMg
        t = np.array([oMg[int(i)].translation for i in self.moving])
        r = np.array([oMg[int(i)].rotation for i in self.moving])
        return t, r

    def motion_bound(self, qs: Sequence[np.ndarray]) -> float:
        """Largest displacement [m] of any geometry point between consecutive ``qs``.

        Per geometry: |Δt| + ||ΔR||_2 r (r its bounding radius about its frame), the chord
        between the two poses, times 1.05 for the arc travelled in between.
        """
        worst = 0.0
        prev = self.placements(qs[0])
        rad = self.radius[self.moving]
        for q in qs[1:]:
            cur = self.placements(q)
            dt = np.linalg.norm(cur[0] - prev[0], axis=1)
            dr = np.linalg.norm(cur[1] - prev[1], ord=2, axis=(1, 2))
            worst = max(worst, float(np.max(dt + dr * rad)))
            prev = cur
        return 1.05 * worst

    def check(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per collision pair at ``q``: (mesh collision flag, hull distance [m]).

        Distances: ``pinocchio.computeDistances`` on the convex hulls (fast; a lower bound of
        the mesh distance, since a hull contains its mesh; negative: the hulls' penetration
        depth). Collisions: ``pinocchio.computeCollision`` on the meshes (exact for triangles
        against the solid boxes) of the pairs whose hulls touch (separated hulls have
        separated meshes). :meth:`mesh_distance` gives the exact distance of a pair.
        """
        model, data = self.model, self.data
        gm, gd, hm, hd = self.geometry, self.geometry_data, self.hulls, self.hull_data
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        pin.updateGeometryPlacements(model, data, hm, hd)
        pin.computeDistances(hm, hd)
        hull = np.array([r.min_distance for r in hd.distanceResults])
        hit = np.zeros(len(hull), dtype=bool)
        for p in map(int, np.flatnonzero(hull <= 0.0)):
            hit[p] = bool(pin.computeCollision(gm, gd, p))
        return hit, hull

    def mount_contacts(self, q: np.ndarray) -> np.ndarray:
        """Per collision pair, whether it touches by design at rest ``q`` (not checked).

        A satellite pair of geometry fixed to the satellite (joint 1) or on the first moving
        joint (joint 2) whose hull distance at ``q`` is in [-mount_tolerance, 0].
        """
        _, hull = self.check(q)
        tol = self.mount.mount_tolerance
        kind = np.array(self.pair_kind)
        joint = np.array(self.pair_joint)
        return (kind == "satellite") & (joint <= 2) & (hull >= -tol) & (hull <= 0.0)

    def mesh_distance(self, pair: int) -> float:
        """Distance [m] between the meshes of a pair (``pinocchio.computeDistance``).

        At the placements of the last :meth:`check`; meaningful for a pair that does not collide.
        """
        pin.computeDistance(self.geometry, self.geometry_data, pair)
        return float(self.geometry_data.distanceResults[pair].min_distance)

    def depth(self, pair: int, hull_distance: float) -> tuple[float, float]:
        """(lower, upper) penetration depth [m] of a colliding pair at the current placements.

        Lower: the deepest triangle-box contact of the meshes. Upper: the hulls' depth.
        """
        gm, gd = self.geometry, self.geometry_data
        cp = gm.collisionPairs[pair]
        a, b = gm.geometryObjects[cp.first], gm.geometryObjects[cp.second]
        ta, tb = gd.oMg[cp.first], gd.oMg[cp.second]
        req = coal.CollisionRequest()
        req.enable_contact = True
        req.num_max_contacts = 100000
        res = coal.CollisionResult()
        coal.collide(
            a.geometry,
            coal.Transform3s(ta.rotation, ta.translation),
            b.geometry,
            coal.Transform3s(tb.rotation, tb.translation),
            req,
            res,
        )
        depths = [-res.getContact(i).penetration_depth for i in range(res.numContacts())]
        lower = max(0.0, *depths) if depths else 0.0
        return lower, max(-float(hull_distance), lower)

    def pair_name(self, pair: int) -> str:
        """'geometry_a / geometry_b' of a collision pair."""
        cp = self.geometry.collisionPairs[pair]
        objs = self.geometry.geometryObjects
        return f"{objs[cp.first].name} / {objs[cp.second].name}"


# ---------------------------------------------------------------------- the replay
@dataclass(frozen=True)
class ReplayReport:
    """What the oracle measured along one trajectory.

    Attributes:
        base_position_error: Largest |p_oracle - p_trajectory| over the samples [m].
        base_rotation_error: Largest rotation angle between the two base attitudes [rad].
        ee_error: |P_ee(oracle, last sample) - target| [m].
        ee_vs_trajectory: Largest |P_ee(oracle) - trajectory ee column| [m].
        min_distance_obstacles: Smallest arm/satellite-to-real-box distance [m] (inf: no box;
            negative: the hull depth of a colliding pair; nan: collisions not checked).
        min_distance_satellite: Smallest arm-link-to-satellite-box distance [m], the same way.
        closest_obstacle_pair: Pair names at ``min_distance_obstacles``.
        closest_satellite_pair: Pair names at ``min_distance_satellite``.
        penetrations: (pair names, sample parameter along the path, lower, upper depth [m]),
            the deepest sample per pair.
        joint_limit_violation: Largest excess of a joint over its URDF limits [rad] or [m].
        checks: Configurations checked.
        max_motion: Largest point displacement between consecutive checks [m].
        min_distance_appendages: Smallest arm-to-appendage distance [m] (inf: none), the same
            way.
        closest_appendage_pair: Pair names at ``min_distance_appendages``.
        ee_rotation: The end-effector frame's orientation (3, 3) at the last sample, world
            frame, from the oracle's own kinematics (for pose targets).
    """

    base_position_error: float
    base_rotation_error: float
    ee_error: float
    ee_vs_trajectory: float
    min_distance_obstacles: float
    min_distance_satellite: float
    closest_obstacle_pair: str
    closest_satellite_pair: str
    penetrations: tuple[tuple[str, float, float, float], ...]
    joint_limit_violation: float
    checks: int
    max_motion: float
    min_distance_appendages: float = math.inf
    closest_appendage_pair: str = ""
    ee_rotation: np.ndarray | None = None

    @property
    def max_depth(self) -> float:
        """Deepest penetration's upper bound [m] (0 if none)."""
        return max((p[3] for p in self.penetrations), default=0.0)

    def summary(self) -> str:
        """One line of the numbers."""
        pen = "; ".join(
            f"{n} at s={s:.2f}: {lo * 1e3:.1f}-{hi * 1e3:.1f} mm"
            for n, s, lo, hi in self.penetrations
        )
        return (
            f"base {self.base_position_error * 1e3:.3g} mm / {self.base_rotation_error * 1e3:.3g} "
            f"mrad, ee error {self.ee_error * 1e3:.3g} mm (vs trajectory ee "
            f"{self.ee_vs_trajectory * 1e3:.3g} mm), clearance obstacles "
            f"{self.min_distance_obstacles * 1e3:.1f} mm ({self.closest_obstacle_pair}), "
            f"satellite {self.min_distance_satellite * 1e3:.1f} mm "
            f"({self.closest_satellite_pair}), appendages "
            f"{self.min_distance_appendages * 1e3:.1f} mm ({self.closest_appendage_pair}), "
            f"{self.checks} checks (<= {self.max_motion * 1e3:.2f} mm apart), joint limit excess "
            f"{self.joint_limit_violation:.2g}; penetrations: {pen or 'none'}"
        )


def _joint_limits(urdf: Path) -> dict[str, tuple[float, float]]:
    root = ET.parse(urdf).getroot()
    out = {}
    for j in root.findall("joint"):
        lim = j.find("limit")
        if j.get("type") in ("revolute", "prismatic") and lim is not None:
            out[j.get("name")] = (float(lim.get("lower", 0)), float(lim.get("upper", 0)))
    return out


def replay(
    scenario: ScenarioDescription | str | Path,
    trajectory: Any,
    target: np.ndarray,
    *,
    model: OracleModel | None = None,
    max_motion: float = 0.002,
    collisions: bool = True,
) -> ReplayReport:
    """Replay a planned trajectory independently (see the module docstring).

    Args:
        scenario: The scenario description, or its TOML file.
        trajectory: Anything with ``q`` (N, 7 + n) (base pose x, y, z, qx, qy, qz, qw, then
            joints), ``ee`` (N, 3) and ``joint_names`` (n,), e.g. an ovf_pin Trajectory.
        target: P_T (3,) [m].
        model: A prebuilt :class:`OracleModel` for this scenario (saves the mesh loading).
        max_motion: Largest displacement of a geometry point between checks [m].
        collisions: Run the collision checks (``False``: base, EE and limits only; the
            distances are then reported as ``nan`` and ``checks`` as 0).
    """
    desc = scenario if isinstance(scenario, ScenarioDescription) else read_scenario(scenario)
    om = model or OracleModel(desc.mount, desc.boxes)
    names = tuple(trajectory.joint_names)
    if names != om.chain:
        raise ValueError(f"trajectory joints {names} are not the arm's chain {om.chain}")
    q_traj = np.asarray(trajectory.q, dtype=float)
    path = om.to_model_order(q_traj[:, 7:], names)
    joints0 = om.to_model_order(desc.joints, names)
    start_gap = float(np.max(np.abs(path[0] - joints0)))
    if start_gap > 1e-9:
        raise ValueError(f"trajectory does not start at the scenario's joints ({start_gap:.3g})")
    # 1. base pose re-integrated from the joint path alone, from the file's initial pose.
    bases, dense = om.replay_base(desc.base_pose, path)
    pos_err = float(np.max(np.linalg.norm(bases[:, :3] - q_traj[:, :3], axis=1)))
    rot_err = 0.0
    ee_gap = 0.0
    for k in range(len(path)):
        rot_err = max(rot_err, rotation_angle(bases[k, 3:], q_traj[k, 3:7]))
        ee_k = om.ee(np.concatenate([bases[k], path[k]]))
        ee_gap = max(ee_gap, float(np.linalg.norm(ee_k - trajectory.ee[k])))
    ee_final = om.ee(np.concatenate([bases[-1], path[-1]]))
    rotation_final = om.ee_rotation(np.concatenate([bases[-1], path[-1]]))
    # 2. joint limits from the URDF.
    limits = _joint_limits(desc.mount.urdf)
    excess = 0.0
    for i, n in enumerate(om.joint_names):
        if n in limits:
            lo, hi = limits[n]
            excess = max(excess, float(np.max(lo - path[:, i])), float(np.max(path[:, i] - hi)))
    # 3. dense collision checks along every segment.
    kinds = np.array(om.pair_kind)
    by_design = om.mount_contacts(np.concatenate([desc.base_pose, joints0]))
    kinds_checked = ("obstacle", "satellite", "appendage")
    masks = {kind: (kinds == kind) & ~by_design for kind in kinds_checked}
    best = {kind: (math.inf, "") for kind in kinds_checked}
    deepest: dict[int, tuple[float, float, float, float]] = {}
    checks = 0
    worst_motion = 0.0
    segments = [(k, k + 1) for k in range(len(path) - 1)] or [(0, 0)]
    if not collisions:
        segments = []
        best = {kind: (math.nan, "") for kind in kinds_checked}
    for k, b in segments:
        step = path[b] - path[k]
        n_sub = max(1, math.ceil(np.max(np.abs(step)) / 0.002))
        while True:
            s = np.linspace(0.0, 1.0, n_sub + 1) if b > k else np.zeros(1)
            poses = dense[k](s) if b > k else bases[k][None, :]
            qs = [np.concatenate([poses[i], path[k] + si * step]) for i, si in enumerate(s)]
            motion = om.motion_bound(qs)
            if motion <= max_motion:
                break
            n_sub = math.ceil(n_sub * motion / max_motion * 1.2)
        worst_motion = max(worst_motion, motion)
        for i, qi in enumerate(qs[:-1] if k < len(segments) - 1 else qs):
            checks += 1
            hit, hull = om.check(qi)
            for kind, mask in masks.items():
                # Mesh distances only where the hull's (a lower bound) could beat the best.
                for j in map(int, np.flatnonzero(mask & ~hit & (hull < best[kind][0]))):
                    d = om.mesh_distance(j)
                    if d < best[kind][0]:
                        best[kind] = (d, om.pair_name(j))
                for j in map(int, np.flatnonzero(mask & hit)):
                    d = min(float(hull[j]), 0.0)
                    if d < best[kind][0]:
                        best[kind] = (d, om.pair_name(j))
            for j in map(int, np.flatnonzero(hit & ~by_design)):
                # Upper bound: the deepest hull penetration seen. Lower bound: the deepest
                # triangle contact, recomputed when the hull depth has grown by 1 mm.
                up = max(-float(hull[j]), 0.0)
                s_j, lo, hi, at = deepest.get(j, (0.0, 0.0, 0.0, -math.inf))
                if up > at + 1e-3:
                    lo = max(lo, om.depth(j, hull[j])[0])
                    at = up
                if up >= hi:
                    s_j, hi = k + float(s[i]), up
                deepest[j] = (s_j, lo, max(hi, lo), at)
    penetrations = tuple(
        (om.pair_name(j), s_, lo, hi) for j, (s_, lo, hi, _) in sorted(deepest.items())
    )
    return ReplayReport(
        base_position_error=pos_err,
        base_rotation_error=rot_err,
        ee_error=float(np.linalg.norm(ee_final - np.asarray(target, dtype=float))),
        ee_vs_trajectory=ee_gap,
        min_distance_obstacles=best["obstacle"][0],
        min_distance_satellite=best["satellite"][0],
        closest_obstacle_pair=best["obstacle"][1],
        closest_satellite_pair=best["satellite"][1],
        min_distance_appendages=best["appendage"][0],
        closest_appendage_pair=best["appendage"][1],
        penetrations=penetrations,
        joint_limit_violation=max(excess, 0.0),
        checks=checks,
        max_motion=worst_motion,
        ee_rotation=rotation_final,
    )
