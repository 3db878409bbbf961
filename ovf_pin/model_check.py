"""Validation of robot models: the URDF text before Pinocchio parses it, the model after.

Pinocchio's URDF parser (urdfdom) trusts its input: a kinematic cycle crashes the process, a
mass of ``"nan"`` or ``"heavy"`` prints a warning and loads as 0, a negative mass or inertia
loads as given. Any of these later shows up as a divergence or an absurd plan. The checks here
turn them into a :class:`~ovf_pin.errors.ModelError` naming the file, the link or joint, and
what to fix:

* :func:`check_urdf_text` / :func:`check_urdf_file`: the XML, before Pinocchio sees it: one
  root link, no cycles, existing parent and child links, one parent per link; numeric finite
  attributes; masses > 0 (or 0 with zero inertia: a massless frame link); inertia tensors
  positive semi-definite and obeying the triangle inequality of principal moments; non-zero
  finite joint axes; finite limits with lower <= upper, and effort and velocity given;
  numbers without spaces around them (urdfdom cannot read ``" -2.9 "``); mesh tags with a
  filename and a finite, non-zero scale; mimic joints that exist.
* :func:`check_srdf_file`: an SRDF (disabled self-collision pairs) is XML with a <robot> root
  whose ``<disable_collisions>`` name two links of the robot (Pinocchio skips a bad entry
  without a word, so a typo would silently check or skip the wrong pairs).
* :func:`check_model`: a built ``pinocchio.Model`` (e.g. one not loaded from a URDF): masses,
  inertias, joint axes, position limits, and a mass matrix that is positive definite (every
  joint moves some mass).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin.errors import ModelError

__all__ = ["check_model", "check_srdf_file", "check_urdf_file", "check_urdf_text"]

_JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Relative slack of the triangle inequality I1 + I2 >= I3 (round-off in URDF numbers).
_TRIANGLE_RTOL = 1e-6
#: Absolute slack on principal moments [kg m^2]: URDF round-off such as -1e-22.
_ABS_SLACK = 1e-12


def _fail(source: str, where: str, message: str) -> ModelError:
    return ModelError(f"{source}: {where}: {message}")


def _number(source: str, where: str, elem: ET.Element, attr: str, default: str | None) -> float:
    raw = elem.get(attr, default)
    tag = elem.tag
    if raw is None:
        raise _fail(source, where, f"<{tag}> has no '{attr}' attribute; give a number")
    try:
        value = float(raw)
    except ValueError:
        raise _fail(
            source, where, f"<{tag} {attr}={raw!r}> is not a number; give a finite number"
        ) from None
    if raw != raw.strip():  # Python reads " -2.9 ", urdfdom does not (and drops the tag)
        raise _fail(
            source,
            where,
            f"<{tag} {attr}={raw!r}> has spaces around the number; write {attr}=\"{raw.strip()}\"",
        )
    if not math.isfinite(value):
        raise _fail(source, where, f"<{tag} {attr}={raw!r}> must be finite")
    return value


def _numbers(
    source: str, where: str, elem: ET.Element, attr: str, default: str | None, count: int
) -> np.ndarray:
    raw = elem.get(attr, default)
    tag = elem.tag
    if raw is None:
        raise _fail(source, where, f"<{tag}> has no '{attr}' attribute; give {count} numbers")
    parts = raw.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or len(parts) != count:
        raise _fail(
            source, where, f"<{tag} {attr}={raw!r}> must be {count} numbers separated by spaces"
        )
    if not all(math.isfinite(v) for v in values):
        raise _fail(source, where, f"<{tag} {attr}={raw!r}> must be finite")
    return np.array(values)


def _check_origin(source: str, where: str, parent: ET.Element) -> None:
    origin = parent.find("origin")
    if origin is not None:
        _numbers(source, where, origin, "xyz", "0 0 0", 3)
        _numbers(source, where, origin, "rpy", "0 0 0", 3)


def _check_inertia_tensor(
    source: str, where: str, tensor: np.ndarray, kind: str, triangle: bool
) -> None:
    """Symmetric positive semi-definite, principal moments obeying I1 + I2 >= I3.

    Semi-definite: a point mass (zero inertia) is a valid body; round-off of the order of
    1e-9 of the largest moment is tolerated. A joint that then moves no inertia at all is
    caught by :func:`check_model` (singular mass matrix).
    """
    if not np.allclose(tensor, tensor.T, rtol=1e-9, atol=0.0):
        raise _fail(source, where, f"{kind} inertia tensor is not symmetric: {tensor.tolist()}")
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    scale = float(np.max(np.abs(moments)))
    slack = 1e-9 * scale + _ABS_SLACK
    if moments[0] < -slack:
        raise _fail(
            source,
            where,
            f"{kind} inertia tensor has a negative principal moment (principal moments "
            f"{[float(f'{m:.6g}') for m in moments]} kg m^2); give non-negative ixx, iyy, izz "
            "at least as large as the products of inertia",
        )
    if triangle and moments[0] + moments[1] < moments[2] * (1.0 - _TRIANGLE_RTOL) - slack:
        raise _fail(
            source,
            where,
            f"{kind} inertia tensor violates the triangle inequality of principal moments "
            f"({moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g} kg m^2), which no real "
            "body does; fix ixx, iyy, izz",
        )


def _check_link(source: str, link: ET.Element, name: str, triangle: bool) -> None:
    where = f"link '{name}'"
    inertial = link.find("inertial")
    if inertial is not None:
        _check_origin(source, where, inertial)
        mass = inertial.find("mass")
        if mass is None:
            raise _fail(source, where, "<inertial> has no <mass>; give <mass value='...'/> [kg]")
        m = _number(source, where, mass, "value", None)
        if m < 0.0:
            raise _fail(
                source, where, f"mass must be positive, got {m:g} kg; give a positive <mass value>"
            )
        inertia = inertial.find("inertia")
        if inertia is None:
            raise _fail(source, where, "<inertial> has no <inertia>; give ixx .. izz [kg m^2]")
        i = {k: _number(source, where, inertia, k, None) for k in _INERTIA_KEYS}
        tensor = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        if m == 0.0:
            # A massless frame link (common in arm URDFs) is fine; mass 0 with an inertia
            # is a typo that Pinocchio would load as given.
            if np.any(tensor != 0.0):
                raise _fail(
                    source,
                    where,
                    "mass is 0 kg but the inertia is not zero; give a positive <mass value>, "
                    "or zero inertia for a massless frame link",
                )
        else:
            _check_inertia_tensor(source, where, tensor, "the", triangle)
    for tag in ("visual", "collision"):
        for elem in link.findall(tag):
            _check_origin(source, where, elem)
            geometry = elem.find("geometry")
            if geometry is None:
                continue
            mesh = geometry.find("mesh")
            if mesh is not None:
                if not (mesh.get("filename") or "").strip():
                    raise _fail(source, where, f"<{tag}> <mesh> has no 'filename'; give the file")
                scale = _numbers(source, where, mesh, "scale", "1 1 1", 3)
                if np.any(scale == 0.0):
                    raise _fail(
                        source,
                        where,
                        f"<{tag}> <mesh scale={mesh.get('scale')!r}> has a zero factor, which "
                        "flattens the mesh; give non-zero factors such as '1 1 1'",
                    )
            box = geometry.find("box")
            if box is not None and np.any(_numbers(source, where, box, "size", None, 3) <= 0):
                raise _fail(source, where, f"<{tag}> box size must be positive")
            for shape, attrs in (("cylinder", ("radius", "length")), ("sphere", ("radius",))):
                el = geometry.find(shape)
                if el is not None:
                    for attr in attrs:
                        if _number(source, where, el, attr, None) <= 0.0:
                            raise _fail(source, where, f"<{tag}> {shape} {attr} must be positive")


def _check_joint(source: str, joint: ET.Element, name: str, joints: set[str]) -> None:
    where = f"joint '{name}'"
    kind = joint.get("type")
    if kind not in _JOINT_TYPES:
        raise _fail(
            source, where, f"unknown type {kind!r}; use one of {', '.join(sorted(_JOINT_TYPES))}"
        )
    _check_origin(source, where, joint)
    axis = joint.find("axis")
    if axis is not None and kind not in ("fixed", "floating"):
        xyz = _numbers(source, where, axis, "xyz", "1 0 0", 3)
        if np.linalg.norm(xyz) < 1e-12:
            raise _fail(source, where, "<axis xyz> is zero; give a direction such as '0 0 1'")
    limit = joint.find("limit")
    if limit is not None:
        for attr in ("effort", "velocity"):
            if attr not in limit.attrib:  # urdfdom drops the joint without naming it
                raise _fail(
                    source,
                    where,
                    f"<limit> has no '{attr}' attribute; a <limit> needs effort [N or N m] "
                    f"and velocity [m/s or rad/s], e.g. {attr}=\"100\"",
                )
            if attr in limit.attrib and _number(source, where, limit, attr, None) < 0.0:
                raise _fail(source, where, f"<limit {attr}> must be >= 0")
        if kind in ("revolute", "prismatic"):
            lower = _number(source, where, limit, "lower", "0")
            upper = _number(source, where, limit, "upper", "0")
            if lower > upper:
                raise _fail(
                    source, where, f"<limit lower={lower:g} upper={upper:g}>: lower exceeds upper"
                )
    elif kind in ("revolute", "prismatic"):
        raise _fail(source, where, f"a {kind} joint needs <limit lower upper effort velocity>")
    dynamics = joint.find("dynamics")
    if dynamics is not None:
        for attr in ("damping", "friction"):
            if attr in dynamics.attrib:
                _number(source, where, dynamics, attr, None)
    mimic = joint.find("mimic")
    if mimic is not None:
        other = mimic.get("joint")
        if other not in joints or other == name:
            raise _fail(
                source, where, f"<mimic joint={other!r}> names no other joint of this robot"
            )
        for attr in ("multiplier", "offset"):
            if attr in mimic.attrib:
                _number(source, where, mimic, attr, None)


def _named(source: str, elems: list[ET.Element], kind: str) -> dict[str, ET.Element]:
    out: dict[str, ET.Element] = {}
    for i, elem in enumerate(elems):
        name = elem.get("name")
        if not name:
            raise _fail(source, f"{kind} #{i + 1}", "has no 'name' attribute")
        if name in out:
            raise _fail(source, f"{kind} '{name}'", "is defined twice; names must be unique")
        out[name] = elem
    return out


def _check_tree(source: str, links: dict[str, ET.Element], joints: dict[str, ET.Element]) -> None:
    parent_of: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint)
    children: dict[str, list[str]] = {name: [] for name in links}
    for name, joint in joints.items():
        where = f"joint '{name}'"
        ends = {}
        for tag in ("parent", "child"):
            elem = joint.find(tag)
            link = None if elem is None else elem.get("link")
            if not link:
                raise _fail(source, where, f"has no <{tag} link='...'/>")
            if link not in links:
                raise _fail(
                    source, where, f"<{tag} link={link!r}> names no link; links: {sorted(links)}"
                )
            ends[tag] = link
        parent, child = ends["parent"], ends["child"]
        if parent == child:
            raise _fail(source, where, f"joins link {child!r} to itself")
        if child in parent_of:
            raise _fail(
                source,
                where,
                f"link {child!r} already has parent joint '{parent_of[child][1]}', so the "
                "joints close a loop; a URDF must be a tree (one parent per link): remove one "
                "of the two joints",
            )
        parent_of[child] = (parent, name)
        children[parent].append(child)
    roots = [name for name in links if name not in parent_of]
    if not roots:
        raise _fail(
            source,
            "kinematic tree",
            "every link is the child of a joint, so the joints form a cycle; remove the joint "
            "that closes the loop",
        )
    if len(roots) > 1:
        raise _fail(
            source,
            "kinematic tree",
            f"{len(roots)} root links {roots[:5]}; a URDF needs exactly one root (the satellite "
            "body): connect the others with joints or remove them",
        )
    seen = {roots[0]}
    stack = [roots[0]]
    while stack:
        for child in children[stack.pop()]:
            seen.add(child)
            stack.append(child)
    unreached = sorted(set(links) - seen)
    if unreached:
        # A link that is not reachable from the root although it has a parent: a cycle.
        _, joint = parent_of[unreached[0]]
        raise _fail(
            source,
            f"joint '{joint}'",
            f"closes a kinematic cycle through links {unreached}; a URDF must be a tree",
        )


def check_urdf_text(text: str, source: str = "<urdf>", *, triangle: bool = True) -> None:
    """Validate URDF XML before it reaches Pinocchio.

    Args:
        text: The URDF document.
        source: What to call it in messages (e.g. the file path).
        triangle: Also require the triangle inequality of principal moments (some
            third-party URDFs break it on sensor links; pass False to accept them).

    Raises:
        ModelError: Naming ``source``, the link or joint, and what to fix.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"cannot parse URDF {source}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{source}: the root element is <{root.tag}>, not <robot>")
    links = _named(source, root.findall("link"), "link")
    if not links:
        raise ModelError(f"{source}: no <link>; a URDF needs at least its root link")
    joints = _named(source, root.findall("joint"), "joint")
    _check_tree(source, links, joints)
    for name, link in links.items():
        _check_link(source, link, name, triangle)
    names = set(joints)
    for name, joint in joints.items():
        _check_joint(source, joint, name, names)


def check_urdf_file(path: str | Path, *, triangle: bool = True) -> None:
    """Validate a URDF file (see :func:`check_urdf_text`).

    Raises:
        ModelError: The file cannot be read, is not UTF-8, or fails a check.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read URDF {path}: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelError(f"{path}: not UTF-8 text ({exc}); save the URDF as UTF-8") from None
    check_urdf_text(text, str(path), triangle=triangle)


def check_srdf_file(path: str | Path, links: Iterable[str]) -> None:
    """Validate an SRDF against the links of the robot it is used with.

    Args:
        path: The SRDF file.
        links: Names of the robot's links.

    Raises:
        ModelError: The file cannot be read or parsed, its root is not <robot>, or a
            ``<disable_collisions>`` lacks ``link1``/``link2`` or names an unknown link; the
            message names the file and the entry.
    """
    path = Path(path)
    try:
        root = ET.fromstring(path.read_bytes())
    except FileNotFoundError:
        raise ModelError(f"SRDF not found: {path}") from None
    except OSError as exc:
        raise ModelError(f"cannot read SRDF {path}: {exc}") from None
    except ET.ParseError as exc:
        raise ModelError(f"{path}: not a valid SRDF: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: the root element is <{root.tag}>, not <robot>: not an SRDF")
    known = set(links)
    for number, entry in enumerate(root.iter("disable_collisions"), start=1):
        pair = (entry.get("link1"), entry.get("link2"))
        shown = f"<disable_collisions link1={pair[0]!r} link2={pair[1]!r}> (entry {number})"
        if not all(pair):
            raise ModelError(f"{path}: {shown} needs both link1 and link2")
        unknown = [name for name in pair if name not in known]
        if unknown:
            raise ModelError(
                f"{path}: {shown} names link {unknown[0]!r}, which the robot does not have "
                f"(links: {', '.join(sorted(known)[:12])}{', ...' if len(known) > 12 else ''}); "
                "fix the name or use the SRDF of this robot"
            )


def _shortname(joint: Any) -> str:
    return str(joint.shortname())


def check_model(model: Any, source: str = "<model>", *, triangle: bool = True) -> None:
    """Validate a built ``pinocchio.Model``: masses, inertias, axes, limits, mass matrix.

    Bodies of Pinocchio joints (links merged across fixed joints) may be massless, but their
    mass must be finite and >= 0 and their rotational inertia positive semi-definite and
    obeying the triangle inequality; unaligned joint axes must be finite unit vectors; 1-DoF
    joint limits finite with lower <= upper; and the joint-space mass matrix at the neutral
    configuration positive definite (a joint that moves no mass has a zero row).

    Args:
        model: A ``pinocchio.Model``.
        source: What to call it in messages.
        triangle: Also require the triangle inequality of principal moments.

    Raises:
        ModelError: Naming ``source``, the joint, and what to fix.
    """
    import pinocchio as pin

    total = sum(float(model.inertias[j].mass) for j in range(model.njoints))
    if not total > 0.0:  # also catches NaN
        raise ModelError(f"{source}: the system has no mass; give the links <inertial> tags")
    for j in range(1, model.njoints):
        name = model.names[j]
        where = f"joint '{name}'"
        inertia = model.inertias[j]
        mass = float(inertia.mass)
        lever = np.asarray(inertia.lever, dtype=float)
        rot = np.asarray(inertia.inertia, dtype=float)
        if not math.isfinite(mass) or mass < 0.0:
            raise _fail(source, where, f"body mass {mass!r} kg must be finite and >= 0")
        if not (np.all(np.isfinite(lever)) and np.all(np.isfinite(rot))):
            raise _fail(source, where, "body centre of mass and inertia must be finite")
        if mass > 0.0 or np.any(rot != 0.0):
            moments = np.linalg.eigvalsh(0.5 * (rot + rot.T))
            scale = max(abs(moments[-1]), 1e-300)
            if not np.allclose(rot, rot.T, rtol=1e-9, atol=1e-12 * scale):
                raise _fail(source, where, "body inertia tensor is not symmetric")
            if moments[0] < -(1e-9 * scale + _ABS_SLACK):
                raise _fail(
                    source,
                    where,
                    f"body inertia has a negative principal moment ({moments[0]:.6g} kg m^2)",
                )
            if triangle and moments[0] + moments[1] < moments[2] * (1.0 - _TRIANGLE_RTOL) - (
                1e-9 * scale + _ABS_SLACK
            ):
                raise _fail(
                    source,
                    where,
                    "body inertia violates the triangle inequality of principal moments "
                    f"({moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g} kg m^2)",
                )
        joint = model.joints[j]
        axis = getattr(joint, "axis", None)
        if axis is not None and "Unaligned" in _shortname(joint):
            axis = np.asarray(axis, dtype=float)
            if not np.all(np.isfinite(axis)) or abs(np.linalg.norm(axis) - 1.0) > 1e-6:
                raise _fail(
                    source, where, f"axis {axis.tolist()} is not a unit vector; give a direction"
                )
        if joint.nq == 1:
            lo = float(model.lowerPositionLimit[joint.idx_q])
            hi = float(model.upperPositionLimit[joint.idx_q])
            unbounded = lo == -math.inf and hi == math.inf  # a continuous joint, converted
            if not unbounded and not (math.isfinite(lo) and math.isfinite(hi)):
                raise _fail(source, where, f"position limits [{lo}, {hi}] must be finite")
            if lo > hi:
                raise _fail(source, where, f"lower limit {lo:g} exceeds upper limit {hi:g}")
    if model.nv == 0:
        return
    data = model.createData()
    try:
        mass_matrix = np.array(pin.crba(model, data, pin.neutral(model)), dtype=float)
    except Exception as exc:  # Pinocchio's C++ errors
        raise ModelError(f"{source}: cannot compute the mass matrix ({exc})") from None
    mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
    if not np.all(np.isfinite(mass_matrix)):
        raise ModelError(f"{source}: the mass matrix is not finite; check masses and inertias")
    try:
        np.linalg.cholesky(mass_matrix)
    except np.linalg.LinAlgError:
        diag = np.diag(mass_matrix)
        worst = int(np.argmin(diag / max(float(np.max(np.abs(diag))), 1e-300)))
        joint_id = next(
            j
            for j in range(1, model.njoints)
            if model.joints[j].idx_v <= worst < model.joints[j].idx_v + model.joints[j].nv
        )
        raise _fail(
            source,
            f"joint '{model.names[joint_id]}'",
            "moves no mass (the mass matrix is singular): give the links it carries an "
            "<inertial> with positive mass and inertia, and the joint a non-zero axis",
        ) from None
