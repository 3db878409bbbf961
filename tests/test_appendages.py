"""Satellite appendages: boxes fixed to the satellite that move with it and that the arm avoids.

The bundled ``ur5_solar_array`` scene has a solar panel on a boom beyond the top face; the
straight line from the hand to the target crosses it. Plans are replayed by the independent
oracle (:mod:`replay_oracle`), which builds the appendages into its own satellite link.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("coal")

import replay_oracle as ro

from ovf_pin import Box, FreeFloatingRobot, Scenario, load_scenario, make_planner
from ovf_pin.errors import ModelError, ScenarioError
from ovf_pin.mounting import Satellite
from ovf_pin.planners.base import Status
from ovf_pin.scenario import bundled_scenario_path

NAME = "ur5_solar_array"


@pytest.fixture(scope="module")
def solar():
    return load_scenario(NAME)


def _quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation of a unit quaternion, written out (no Pinocchio)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_the_scene_puts_the_array_in_the_straight_path(solar):
    """Two appendages, after the (no) world obstacles; the straight line meets the panel."""
    checker = solar.checker
    assert checker.n_world == 0 and len(solar.obstacles) == 0
    assert [b.name for b in solar.field_obstacles] == ["solar_array", "array_boom"]
    ee0 = solar.robot.ee_position(solar.initial.q)
    assert checker.segment_hits(ee0, solar.default_target)[0]


def test_appendages_move_with_the_satellite(solar):
    """At a turned and shifted satellite pose, the panel's geometry is that pose times its own."""
    robot = solar.robot
    checker = solar.checker
    quat = np.array([0.1, -0.2, 0.3, 0.9])
    quat /= np.linalg.norm(quat)
    position = np.array([0.05, -0.02, 0.1])
    q = robot.configuration(np.concatenate([position, quat]), robot.joints_of(solar.initial.q))
    gdata = checker.geometry_data("all")
    pin.computeDistances(robot.model, robot.model.createData(), checker.geometry_model, gdata, q)
    objs = checker.geometry_model.geometryObjects
    (panel,) = [i for i, o in enumerate(objs) if o.name == "appendage_0"]
    local = robot.satellite.appendages[0]
    rot = _quat_matrix(*quat)
    np.testing.assert_allclose(
        gdata.oMg[panel].translation, rot @ local.center + position, atol=1e-12
    )
    np.testing.assert_allclose(gdata.oMg[panel].rotation, rot @ local.rotation, atol=1e-12)


@pytest.mark.parametrize("method", ["ovf", "rrt"])
def test_planners_go_around_the_array_and_the_replay_agrees(solar, method):
    """OVF and the goal-biased RRT reach the target; the oracle finds the array clear."""
    result = make_planner(method, solar).plan()
    assert result.success, result.message
    report = ro.replay(bundled_scenario_path(NAME), result.trajectory, result.target)
    assert report.penetrations == (), report.summary()
    assert report.min_distance_appendages > 0.0, report.summary()
    assert report.base_position_error < 1e-6 and report.base_rotation_error < 1e-5
    assert report.ee_error < 2e-3 + 1e-9


def test_a_path_through_the_array_is_caught_by_both(solar):
    """A plan made without the array crosses it: ovf_pin's checker and the oracle both say so."""
    bare = FreeFloatingRobot.mounted(
        "ur5", satellite=Satellite(150.0, (0.8, 0.8, 0.8)), mount_xyz=(0.0, 0.0, 0.4)
    )
    result = make_planner("ovf", Scenario(bare, solar.initial, (), 0.02)).plan(solar.default_target)
    assert result.success
    clearance = min(solar.checker.min_clearance(q) for q in result.trajectory.q)
    assert clearance < -0.02  # inside the enlarged panel by more than its safe zone
    report = ro.replay(bundled_scenario_path(NAME), result.trajectory, result.target)
    assert report.min_distance_appendages < 0.0
    assert any(n.startswith("oracle_satellite_1") for n, *_ in report.penetrations)


def test_apf_stops_at_the_array_and_names_it(solar):
    """APF runs into the panel's safe zone: a collision naming the appendage."""
    result = make_planner("apf", solar).plan()
    assert result.status is Status.COLLISION
    assert "solar_array" in result.message or "array_boom" in result.message


def test_a_target_inside_an_appendage_is_refused(solar):
    """The panel's centre is no target."""
    result = make_planner("ovf", solar).plan(solar.field_obstacles[0].center)
    assert result.status is Status.TARGET_IN_OBSTACLE and "solar_array" in result.message


def test_the_viewer_draws_the_appendages_on_the_satellite(solar):
    """Each appendage is a child node of the satellite, placed in its frame."""
    from ovf_pin.viz.meshcat_view import ROOT, build_scene

    scene = build_scene(solar)
    objects = {c.path.lower() for c in scene.commands if type(c).__name__ == "SetObject"}
    for k in range(2):
        assert f"/{ROOT}/satellite/appendages/{k}".lower() in objects


def test_an_appendage_overlapping_an_obstacle_is_refused(tmp_path):
    """An obstacle through the panel at the start: the scenario says which pair touches."""
    text = bundled_scenario_path(NAME).read_text(encoding="utf-8")
    text += '\n[[obstacles]]\nname = "rock"\ncenter = [0.56, 0.3, 0.55]\nsize = [0.1, 0.4, 0.1]\n'
    path = tmp_path / "overlap.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert "appendage_0" in str(err.value)


def test_bad_appendages_name_their_key(tmp_path):
    """A missing size and a non-Box appendage are refused with the key or the fix."""
    text = bundled_scenario_path(NAME).read_text(encoding="utf-8")
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("size = [0.25, 0.02, 0.3]", ""), encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "satellite.appendages[0].size"
    with pytest.raises(ModelError, match="not a Box"):
        Satellite(10.0, (1.0, 1.0, 1.0), appendages=([0.0, 0.0, 1.0],))
    box = Box.spatial([0.0, 0.0, 1.0], [0.1, 0.1, 0.1])
    assert Satellite(10.0, (1.0, 1.0, 1.0), appendages=(box,)).to_dict()["appendages"][0][
        "center"
    ] == [0.0, 0.0, 1.0]
