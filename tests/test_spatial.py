"""The 3D (free_flyer) code paths on the bundled spatial scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import links_clear, momentum_independent

from ovf_pin import load_scenario, make_planner
from ovf_pin.planners import Status
from ovf_pin.viz.meshcat_view import build_scene

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "spatial_demo.toml"


@pytest.fixture(scope="module")
def spatial():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def rrt_plan(spatial):
    return make_planner("rrt", spatial).plan()


def test_scenario_loads_as_3d(spatial):
    """The spatial scenario: free-flyer base, 3D boxes with their rotations, 3D target."""
    robot = spatial.robot
    assert robot.dim == 3 and robot.nq == 10 and robot.nv == 9
    assert [b.dim for b in spatial.obstacles] == [3, 3]
    yaw = np.deg2rad(10.0)
    np.testing.assert_allclose(
        spatial.obstacles[0].rotation[:2, :2],
        [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]],
        atol=1e-12,
    )
    np.testing.assert_allclose(spatial.enlarged_obstacles[1].size, [0.14, 0.14, 0.54])
    assert spatial.default_target.shape == (3,)


def test_rrt_plans_in_3d(spatial, rrt_plan):
    """RRT reaches the 3D target within ε; every state is clear of the enlarged boxes."""
    r = rrt_plan
    assert r.status is Status.SUCCESS
    assert np.linalg.norm(r.final_ee - spatial.default_target) < 0.002
    robot = spatial.robot
    for q in r.trajectory.q:
        assert links_clear(robot, spatial.enlarged_obstacles, q)
        assert robot.within_limits(robot.joints_of(q))
    assert r.min_clearance_m > 0.0


def test_rrt_path_carries_zero_momentum_and_moves_the_base(spatial, rrt_plan):
    """The base velocity of the path is the zero-momentum one, and the base does move."""
    robot = spatial.robot
    traj = rrt_plan.trajectory
    for q, v in zip(traj.q[::5], traj.v[::5], strict=True):
        lin, ang = momentum_independent(robot, q, v)
        scale = max(robot.link_momentum_scale(q, v), 1e-9)
        assert np.max(np.abs(lin)) < 1e-10 * max(scale, 1.0)
        assert np.max(np.abs(ang)) < 1e-10 * max(scale, 1.0)
    start, end = traj.base_pose[0], traj.base_pose[-1]
    assert np.linalg.norm(end[:3] - start[:3]) > 1e-4
    com = np.array([robot.center_of_mass(q) for q in traj.q])
    assert np.max(np.abs(com - com[0])) < 1e-8


def test_force_fields_plan_in_3d(spatial):
    """OVF and APF (the 3D fields) reach the spatial scenario's default target."""
    for method in ("ovf", "apf"):
        r = make_planner(method, spatial).plan()
        assert r.status is Status.SUCCESS, (method, r.message)


def test_viewer_scene_in_3d(spatial, rrt_plan):
    """The meshcat scene of a 3D plan animates the satellite with the URDF's box size."""
    scene = build_scene(spatial, rrt_plan.trajectory.time_scaled(2.0), spatial.default_target)
    kinds = [type(c).__name__ for c in scene.commands]
    assert kinds.count("SetAnimation") == 1
    sat = next(
        c
        for c in scene.commands
        if type(c).__name__ == "SetObject" and c.path.lower().endswith("/satellite")
    )
    assert sat.object.geometry.lengths == [0.8, 0.6, 0.5]
