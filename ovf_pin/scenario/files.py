"""The bundled scenario files, and a path or a bundled name resolved to its file."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ovf_pin.errors import ScenarioError

__all__ = ["BUNDLED_SCENARIOS", "bundled_scenario_path", "resolve_scenario_path"]

#: Names of the scenario files shipped with ovf_pin.
BUNDLED_SCENARIOS = (
    "case1",
    "case2",
    "case3",
    "spatial_demo",
    "spatial_wall",
    "ur5_satellite",
    "panda_satellite",
    "ur5_solar_array",
)


def bundled_scenario_path(name: str) -> Path:
    """Path of a bundled scenario file (one of :data:`BUNDLED_SCENARIOS`)."""
    if name not in BUNDLED_SCENARIOS:
        raise ScenarioError(
            f"no bundled scenario named {name!r}; bundled: {', '.join(BUNDLED_SCENARIOS)}"
        )
    # A source checkout (or editable install) has scenarios/ beside the package; an installed
    # wheel carries them as ovf_pin._data.scenarios.
    checkout = Path(__file__).resolve().parents[2] / "scenarios" / f"{name}.toml"
    if checkout.is_file():
        return checkout
    return Path(str(resources.files("ovf_pin._data.scenarios").joinpath(f"{name}.toml")))


def resolve_scenario_path(path: str | Path) -> Path:
    """Turn a path or a bundled scenario name into an existing file path."""
    p = Path(path)
    if p.is_file():
        return p.resolve()
    if str(path) in BUNDLED_SCENARIOS:
        return bundled_scenario_path(str(path))
    raise ScenarioError(
        f"scenario file not found: {p} (bundled scenarios: {', '.join(BUNDLED_SCENARIOS)})"
    )
