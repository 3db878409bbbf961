"""Loading URDF files into Pinocchio models the way ovf_pin needs them.

Real arms come with joints the planners cannot use as they are:

* ``continuous`` joints become Pinocchio's unbounded revolute joints (nq = 2: cos, sin). They
  are turned into ordinary revolute joints (nq = 1: the angle, which is what trajectory files
  carry) with infinite position limits, so that every arm joint has one coordinate.
* ``mimic`` joints are listed, so that a caller can lock them or refuse the model by name.

The geometry models (collision and visual) refer to joints and frames by index; the
conversion keeps every index, so they stay valid.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ovf_pin.errors import ModelError
from ovf_pin.meshes import check_mesh_files, check_vertices, mesh_references

__all__ = ["LoadedURDF", "load_urdf", "mimic_joints", "unbound_to_revolute"]

_UNBOUNDED = {
    "JointModelRUBX": pin.JointModelRX,
    "JointModelRUBY": pin.JointModelRY,
    "JointModelRUBZ": pin.JointModelRZ,
}


@dataclass
class LoadedURDF:
    """A URDF as Pinocchio models.

    Attributes:
        model: The kinematic tree (no root joint: the URDF's root link is fixed to the world,
            unless a root joint was asked for).
        collision: Collision geometry, or ``None`` if not loaded.
        visual: Visual geometry, or ``None`` if not loaded.
        unbounded: Names of the joints that were ``continuous`` (now revolute, limits ±inf).
        mimic: Joint name -> name of the joint it mimics, from the URDF's ``<mimic>`` tags.
        path: The URDF file.
    """

    model: pin.Model
    collision: pin.GeometryModel | None
    visual: pin.GeometryModel | None
    unbounded: tuple[str, ...]
    mimic: dict[str, str]
    path: Path


def mimic_joints(urdf_text: str) -> dict[str, str]:
    """Joint name -> mimicked joint name for every ``<mimic>`` tag of a URDF text."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError:
        return {}
    out = {}
    for joint in root.iter("joint"):
        tag = joint.find("mimic")
        if tag is not None:
            out[joint.get("name", "?")] = tag.get("joint", "?")
    return out


def unbound_to_revolute(model: pin.Model) -> tuple[pin.Model, tuple[str, ...]]:
    """Replace unbounded revolute joints (nq 2) by revolute joints (nq 1) with limits ±inf.

    Joints, bodies and frames keep their indices, so geometry models built for ``model`` stay
    valid for the result.

    Returns:
        (the new model, names of the converted joints); ``model`` itself if none.
    """
    names = [
        model.names[j]
        for j in range(1, model.njoints)
        if model.joints[j].shortname() in _UNBOUNDED
        or model.joints[j].shortname() == "JointModelRevoluteUnboundedUnaligned"
    ]
    if not names:
        return model, ()
    new = pin.Model()
    new.name = model.name
    for j in range(1, model.njoints):
        jm = model.joints[j]
        short = jm.shortname()
        iq, nq = jm.idx_q, jm.nq
        iv, nv = jm.idx_v, jm.nv
        if short in _UNBOUNDED:
            joint = _UNBOUNDED[short]()
            lower, upper = np.array([-np.inf]), np.array([np.inf])
        elif short == "JointModelRevoluteUnboundedUnaligned":
            axis = getattr(jm, "axis", None)
            if axis is None:  # pragma: no cover - depends on the Pinocchio binding
                raise ModelError(
                    f"continuous joint '{model.names[j]}' has an unaligned axis, which this "
                    "Pinocchio build cannot convert; align it with x, y or z in the URDF"
                )
            joint = pin.JointModelRevoluteUnaligned(np.asarray(axis, dtype=float))
            lower, upper = np.array([-np.inf]), np.array([np.inf])
        else:
            joint = jm
            lower = model.lowerPositionLimit[iq : iq + nq].copy()
            upper = model.upperPositionLimit[iq : iq + nq].copy()
        jid = new.addJoint(
            model.parents[j],
            joint,
            model.jointPlacements[j],
            model.names[j],
            model.effortLimit[iv : iv + nv].copy(),
            model.velocityLimit[iv : iv + nv].copy(),
            lower,
            upper,
        )
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
    new.inertias[0] = model.inertias[0]
    for f in range(1, model.nframes):  # frame 0 is the universe, already there
        new.addFrame(model.frames[f], False)
    if new.nframes != model.nframes:  # pragma: no cover - guards the index contract
        raise ModelError("internal error: frames were renumbered while converting joints")
    return new, tuple(names)


def _check_loaded_meshes(
    geometry: pin.GeometryModel, model: pin.Model, kind: str, path: Path
) -> None:
    """Every mesh Coal loaded has finite vertices (formats not read by :mod:`ovf_pin.meshes`)."""
    for obj in geometry.geometryObjects:
        shape = obj.geometry
        if not hasattr(shape, "vertices") or not obj.meshPath:
            continue
        link = model.frames[obj.parentFrame].name if obj.parentFrame < model.nframes else "?"
        check_vertices(
            np.array(shape.vertices(), dtype=float),
            f"{path}: {kind} mesh '{obj.meshPath}' of link '{link}'",
        )


def load_urdf(
    path: str | Path,
    root_joint: pin.JointModel | None = None,
    *,
    package_dirs: Sequence[str | Path] | None = None,
    collision: bool = False,
    visual: bool = False,
) -> LoadedURDF:
    """Build the Pinocchio model (and optionally geometry) of a URDF file.

    Args:
        path: The URDF file.
        root_joint: A floating joint for the root link, or ``None`` (root fixed to the world).
        package_dirs: Folders where ``package://`` mesh paths are found; the URDF's own folder
            and its parents are searched too.
        collision: Load the collision geometry (meshes through Coal).
        visual: Load the visual geometry.

    Raises:
        ModelError: The file cannot be parsed, a mesh cannot be found (the message says
            which one and where it was looked for), or a mesh file is damaged (vertices that
            are not finite; see :mod:`ovf_pin.meshes`).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read URDF {path}: {exc}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if root_joint is None:
                model = pin.buildModelFromUrdf(str(path))
            else:
                model = pin.buildModelFromUrdf(str(path), root_joint)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        raise ModelError(f"cannot parse URDF {path}: {exc}") from exc
    dirs = [str(Path(d)) for d in (package_dirs or [])]
    dirs += [str(p) for p in path.resolve().parents[:4]]
    geoms: dict[str, pin.GeometryModel | None] = {"collision": None, "visual": None}
    for key, wanted, kind in (
        ("collision", collision, pin.GeometryType.COLLISION),
        ("visual", visual, pin.GeometryType.VISUAL),
    ):
        if not wanted:
            continue
        # Coal would crash on a NaN vertex or build garbage from it: check the files first.
        refs = mesh_references(text, dirs, [key])
        try:
            check_mesh_files(refs, dirs)
        except ModelError as exc:
            raise ModelError(f"{path}: {exc}") from None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                geoms[key] = pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=dirs)
        except Exception as exc:
            meshes = ", ".join(ref.describe() for ref in refs) or "none"
            raise ModelError(
                f"cannot load the {key} geometry of {path}: {exc}. Meshes: {meshes}. If its "
                "meshes use package:// paths, give package_dirs (the folder that holds the "
                f"package folders); searched: {dirs}"
            ) from exc
        _check_loaded_meshes(geoms[key], model, key, path)
    model, unbounded = unbound_to_revolute(model)
    return LoadedURDF(
        model, geoms["collision"], geoms["visual"], unbounded, mimic_joints(text), path
    )
