"""Package hygiene: public names resolve, core modules never import the visualizers."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = [
    "ovf_pin",
    "ovf_pin.cli",
    "ovf_pin.mounting",
    "ovf_pin.planners",
    "ovf_pin.planners.registry",
    "ovf_pin.model",
    "ovf_pin.model.configuration",
    "ovf_pin.model.dynamics",
    "ovf_pin.model.kinematics",
    "ovf_pin.model.propagation",
    "ovf_pin.model.robot",
    "ovf_pin.model.states",
    "ovf_pin.geometry",
    "ovf_pin.geometry.checker",
    "ovf_pin.geometry.mount",
    "ovf_pin.geometry.queries",
    "ovf_pin.geometry.scene",
    "ovf_pin.geometry.shapes",
    "ovf_pin.obstacles",
    "ovf_pin.scenario",
    "ovf_pin.scenario.bundle",
    "ovf_pin.scenario.files",
    "ovf_pin.scenario.grid",
    "ovf_pin.scenario.loader",
    "ovf_pin.scenario.problem",
    "ovf_pin.retime",
    "ovf_pin.retime.dynamics",
    "ovf_pin.retime.limits",
    "ovf_pin.retime.paths",
    "ovf_pin.retime.result",
    "ovf_pin.retime.retiming",
    "ovf_pin.retime.time_law",
    "ovf_pin.trajectory",
    "ovf_pin.study",
    "ovf_pin.backends",
    "ovf_pin.planners.ovf",
    "ovf_pin.planners.apf",
    "ovf_pin.planners.rrt",
    "ovf_pin.planners.rrt.options",
    "ovf_pin.planners.rrt.planner",
    "ovf_pin.planners.rrt.polyline",
    "ovf_pin.planners.rrt.tree",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_all_names_resolve(name):
    """Every name a module lists in __all__ exists."""
    module = importlib.import_module(name)
    missing = [n for n in getattr(module, "__all__", []) if not hasattr(module, n)]
    assert not missing


def test_core_does_not_import_viewers():
    """Library, planning and CLI parser load neither meshcat nor matplotlib (viz leaves)."""
    code = (
        "import sys, ovf_pin, ovf_pin.study, ovf_pin.backends, ovf_pin.cli\n"
        "from ovf_pin import load_scenario, make_planner\n"
        "make_planner('ovf', load_scenario('case1'), k_step=5).plan()\n"
        "ovf_pin.cli.build_parser()\n"
        "bad = [m for m in ('meshcat', 'matplotlib') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_version_and_console_script():
    """The console script reports the package version."""
    import ovf_pin

    out = subprocess.run(
        [sys.executable, "-m", "ovf_pin.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0
    assert ovf_pin.__version__ in out.stdout


def test_every_package_is_packaged():
    """pyproject's explicit [tool.setuptools] packages list names every package folder."""
    from pathlib import Path

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    root = Path(__file__).resolve().parents[1]
    setuptools = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    inits = (root / "ovf_pin").rglob("__init__.py")
    found = {".".join(init.parent.relative_to(root).parts) for init in inits}
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
