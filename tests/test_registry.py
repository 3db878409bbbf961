"""The planner registry: names without imports, classes on lookup."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ovf_pin.errors import UnknownPlannerError
from ovf_pin.planners import registry
from ovf_pin.planners.base import Planner


@pytest.mark.parametrize("name", registry.available_planners())
def test_each_registered_path_is_that_planner(name):
    """Every registry line names a Planner subclass registered under its own ``name``."""
    cls = registry.get_planner(name)
    assert issubclass(cls, Planner) and cls.name == name
    assert registry.REGISTRY[name] is cls


def test_names_without_planner_imports():
    """Listing the planners imports no planner module (and so not numba)."""
    code = (
        "import sys\n"
        "from ovf_pin.planners import available_planners\n"
        "names = available_planners()\n"
        "loaded = [m for m in sys.modules if m.startswith('ovf_pin.planners.') and "
        "m != 'ovf_pin.planners.registry']\n"
        "print(names, loaded, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    names = "['apf', 'auto', 'ompl_control', 'ovf', 'rrt', 'rrt_ovf', 'shooting']"
    assert out.stdout.strip() == f"{names} [] False"


def test_unknown_planner_lists_the_names():
    """An unknown name raises UnknownPlannerError listing the registered ones."""
    names = "apf, auto, ompl_control, ovf, rrt, rrt_ovf, shooting"
    with pytest.raises(UnknownPlannerError, match=f"available: {names}"):
        registry.get_planner("xyz")


def test_a_class_registers_as_it_is(monkeypatch):
    """``REGISTRY[name] = cls`` registers a planner class; the names and lookups see it."""
    ovf = registry.get_planner("ovf")

    class Mine(ovf):
        name = "mine"

    monkeypatch.setitem(registry.REGISTRY, "mine", Mine)
    assert registry.get_planner("mine") is Mine and "mine" in registry.available_planners()
    monkeypatch.undo()
    assert "mine" not in registry.available_planners()
