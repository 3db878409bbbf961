"""Scenario bundles: a scenario file, its URDF and meshes as text, rebuilt on a worker."""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from pathlib import Path

from ovf_pin.errors import ScenarioError
from ovf_pin.meshes import MeshReference, mesh_references
from ovf_pin.model import FreeFloatingRobot
from ovf_pin.scenario.loader import _scenario_from_text
from ovf_pin.scenario.problem import Scenario

__all__ = ["scenario_bundle", "scenario_from_bundle", "urdf_mesh_files"]


def urdf_mesh_files(robot: FreeFloatingRobot) -> list[MeshReference]:
    """The mesh files (collision and visual) of a robot's URDF, resolved as its loader does.

    Folders searched: the robot's ``package_dirs``, then the URDF's folder and its parents.
    A mounted robot's URDF is its arm's; a robot not loaded from a file has none.
    """
    path = Path(robot.urdf_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return []
    dirs = [*robot.package_dirs, *(str(d) for d in path.resolve().parents[:4])]
    return mesh_references(text, dirs)


def scenario_bundle(scenario: Scenario) -> dict[str, str]:
    """The scenario file, its URDF and the URDF's mesh files, to rebuild it on another machine.

    The meshes travel as base64 text (``"meshes"``: a JSON object, mesh ``filename`` as
    written -> file content), so a URDF with relative or ``package://`` mesh paths loads the
    same in a worker's folder. A scenario whose arm is mounted on a ``[satellite]`` carries
    its file's absolute path instead of a URDF text: its arm URDF and meshes must exist at the
    same paths on the workers (the same machine or a shared file system), or come from
    example-robot-data there.

    Raises:
        ScenarioError: If the scenario was not loaded from a file, or a mesh cannot be read.
    """
    if scenario.path is None:
        raise ScenarioError(
            "only scenarios loaded from a file can be shipped to workers; save it as TOML"
        )
    bundle = {
        "name": scenario.path.name,
        "scenario_text": scenario.path.read_text(encoding="utf-8"),
    }
    if scenario.robot.satellite is not None:
        bundle["scenario_path"] = str(scenario.path.resolve())
        bundle["description"] = json.dumps(scenario.robot.description, sort_keys=True)
        return bundle
    bundle["urdf_name"] = scenario.robot.urdf_path.name
    bundle["urdf_text"] = scenario.robot.urdf_path.read_text(encoding="utf-8")
    meshes = {}
    for ref in urdf_mesh_files(scenario.robot):
        if ref.path is None:  # not loaded here either (segments mode needs no mesh)
            continue
        try:
            meshes[ref.filename] = base64.b64encode(ref.path.read_bytes()).decode("ascii")
        except OSError as exc:
            raise ScenarioError(
                f"cannot read {ref.describe()}: {exc}", path=scenario.path
            ) from None
    bundle["meshes"] = json.dumps(meshes, sort_keys=True)
    return bundle


def scenario_from_bundle(bundle: Mapping[str, str], workdir: str | Path) -> Scenario:
    """Rebuild a scenario from :func:`scenario_bundle` output in ``workdir``.

    URDF-root scenarios travel as text: the URDF and its meshes are written to ``workdir``
    (the URDF's mesh paths rewritten to those copies); mounted ones are parsed from their
    text as if they stood at their original path.
    """
    if "scenario_path" in bundle:
        return _scenario_from_text(bundle["scenario_text"], Path(bundle["scenario_path"]))
    workdir = Path(workdir)
    text = bundle["urdf_text"]
    for i, (filename, data) in enumerate(sorted(json.loads(bundle.get("meshes", "{}")).items())):
        copy = workdir / "meshes" / str(i) / (Path(filename.split("://")[-1]).name or "mesh")
        copy.parent.mkdir(parents=True, exist_ok=True)
        copy.write_bytes(base64.b64decode(data))
        for quote in ('"', "'"):
            text = text.replace(f"filename={quote}{filename}{quote}", f'filename="{copy}"')
    urdf = workdir / bundle["urdf_name"]
    urdf.write_text(text, encoding="utf-8")
    return _scenario_from_text(bundle["scenario_text"], Path(bundle["name"]), urdf)
