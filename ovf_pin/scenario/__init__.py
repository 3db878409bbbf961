"""Scenarios: a robot, its initial state, obstacles, safe zone, targets; TOML files.

A scenario file (TOML) looks like::

    name = "case1"
    description = "Rybus (2022), Section 4.3"
    safe_zone = 0.04                     # z_Γ [m]

    [robot]
    urdf = "../urdf/planar_2dof.urdf"    # relative to this file
    base = "planar"                      # or "free_flyer"
    ee_frame = "end_effector"

    [initial]
    base_pose = [0.0, 0.0, 0.0]          # x [m], y [m], yaw [rad]
    joints = [0.982, -2.608]             # [rad]; or joints_deg = [...]

    [[obstacles]]
    name = "Γ1"
    center = [0.9, -0.215]               # [m]
    width = 0.06                         # [m]
    height = 0.21                        # [m]
    angle_deg = 0.0                      # or angle = ... [rad]

    [target]
    default = [1.0, -0.25]               # [m]
    # orientation_deg = 30.0             # a pose target: the hand's angle (planar) [deg],
    #                                    # or orientation_rpy_deg = [r, p, y] /
    #                                    # orientation_quat = [x, y, z, w] in 3D
    # position_tolerance = 0.002         # [m]; orientation_tolerance_deg = 2.0

    [grid]                               # the effectiveness-map targets Π_T
    x = [0.7, 1.6]                       # [m]
    y = [-0.4, 0.5]                      # [m]
    n = 64                               # n x n points (or nx, ny)

    [planner.ovf]                        # optional option overrides, per planner
    k_step = 2000

Angles are radians unless the key ends in ``_deg``. A spatial (free_flyer) scenario gives
``base_pose = [x, y, z, qx, qy, qz, qw]`` (or ``base_position`` + ``base_rpy``/``base_rpy_deg``)
and obstacles with ``center`` (3), ``size`` (3) and an optional ``rpy``/``rpy_deg``.

The file is data: ``[planner.*]`` tables are read as tables of overrides here, and checked
against the planners' options when a planner is made
(:func:`~ovf_pin.planners.registry.make_planner`, in the file's and key's name).
"""

from __future__ import annotations

from ovf_pin.scenario.bundle import scenario_bundle, scenario_from_bundle
from ovf_pin.scenario.bundle import urdf_mesh_files as urdf_mesh_files
from ovf_pin.scenario.files import (
    BUNDLED_SCENARIOS,
    bundled_scenario_path,
    resolve_scenario_path,
)
from ovf_pin.scenario.grid import TargetGrid
from ovf_pin.scenario.loader import _scenario_from_text as _scenario_from_text
from ovf_pin.scenario.loader import load_scenario
from ovf_pin.scenario.problem import MAX_COORDINATE as MAX_COORDINATE
from ovf_pin.scenario.problem import Scenario

__all__ = [
    "BUNDLED_SCENARIOS",
    "Scenario",
    "TargetGrid",
    "bundled_scenario_path",
    "load_scenario",
    "resolve_scenario_path",
    "scenario_bundle",
    "scenario_from_bundle",
]
