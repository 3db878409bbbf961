"""Any arm on the first run: gains from the arm's inertia, URDF names, the mount checked.

Every serial arm of example-robot-data is mounted from its URDF path (:mod:`arm_scenes`) and
planned with OVF's default options; every success is replayed by the independent oracle
(:mod:`replay_oracle`: its own model, zero-momentum base, real meshes). The torque gain chosen
for an arm is compared with H* computed from the oracle's model.
"""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("coal")

import arm_scenes
import replay_oracle as ro

from ovf_pin import FreeFloatingRobot, Scenario, load_scenario, make_planner
from ovf_pin.errors import ScenarioError
from ovf_pin.mounting import Satellite
from ovf_pin.planners._field import AUTO_RATIO, MAX_SUBSTEPS, FieldOptions
from ovf_pin.planners.base import Status

#: Arms whose scene OVF solves with the defaults (the others end with a reason, not at step 0).
SOLVED = {"ur3", "ur5", "ur10", "so101", "kinova", "xarm7", "panda", "asr_twodof", "finger_edu"}


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("arm_scenes")


def _scene(name: str, folder: Path) -> Path:
    path = folder / f"{name}.toml"
    return path if path.is_file() else arm_scenes.arm_scene(name, folder)


def _oracle_lambda_min(path: Path) -> float:
    """λ_min(H*) at the scene's initial state, from the oracle's own model."""
    desc = ro.read_scenario(path)
    om = ro.OracleModel(desc.mount, collision=False)
    joints = om.to_model_order(desc.joints, om.chain)
    q = np.concatenate([desc.base_pose, joints])
    mass = pin.crba(om.model, om.model.createData(), q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    h_star = mass[6:, 6:] - mass[6:, :6] @ np.linalg.solve(mass[:6, :6], mass[:6, 6:])
    return float(np.linalg.eigvalsh(h_star)[0])


def test_the_paper_gain_stays_where_the_arm_takes_it():
    """g_u unset means the paper's 50 on the planar cases and the bundled UR5 and Panda."""
    assert FieldOptions().g_u is None
    for name in ("case1", "case3", "spatial_demo", "ur5_satellite", "panda_satellite"):
        for method in ("ovf", "apf"):
            assert make_planner(method, load_scenario(name)).options.g_u == 50.0
    assert make_planner("ovf", load_scenario("case1"), g_u=20.0).options.g_u == 20.0


def test_an_unset_gain_scales_with_the_reduced_inertia(scene_dir):
    """On the UR10, 50 is too stiff; the chosen g_u puts g_u t_RK / λ_min(H*) at AUTO_RATIO."""
    path = _scene("ur10", scene_dir)
    lam = _oracle_lambda_min(path)
    planner = make_planner("ovf", load_scenario(path))
    t_rk = planner.options.t_RK
    assert 50.0 * t_rk / lam > MAX_SUBSTEPS  # the paper's gain would be refused
    assert planner.options.g_u == pytest.approx(AUTO_RATIO * lam / t_rk, rel=1e-9)


def test_a_refused_gain_names_the_largest_that_works(scene_dir):
    """g_u = 50 on the UR10 stops at step 0 with the largest g_u that state takes."""
    path = _scene("ur10", scene_dir)
    scenario = load_scenario(path)
    lam = _oracle_lambda_min(path)
    largest = MAX_SUBSTEPS * lam / 1e-3
    refused = make_planner("ovf", scenario, g_u=50.0).plan()
    assert refused.status is Status.DIVERGED and refused.steps == 0
    assert f"takes g_u <= {largest:.4g}" in refused.message
    taken = make_planner("ovf", scenario, g_u=0.99 * largest, k_step=5).plan()
    assert taken.steps > 0


@pytest.mark.parametrize("arm", sorted(arm_scenes.ARM_CASES))
def test_every_serial_arm_plans_with_the_defaults(arm, scene_dir):
    """OVF with default options is not refused at step 0; its successes pass the replay.

    The replay re-integrates the satellite from the joint path at zero momentum in its own
    model and checks the real meshes against the real boxes and the satellite body.
    """
    path = _scene(arm, scene_dir)
    scenario = load_scenario(path)
    result = make_planner("ovf", scenario).plan()
    assert not (result.status is Status.DIVERGED and result.steps == 0), result.message
    if arm in SOLVED:
        assert result.success, result.message
    if not result.success:
        assert result.message
        return
    report = ro.replay(path, result.trajectory, result.target, max_motion=0.005)
    assert report.base_position_error < 1e-5, report.summary()
    assert report.base_rotation_error < 1e-4, report.summary()
    assert report.ee_error < 2e-3 + 1e-9, report.summary()
    assert report.penetrations == (), report.summary()
    assert report.min_distance_obstacles > 0.0 and report.min_distance_satellite > 0.0
    assert report.joint_limit_violation == 0.0


@pytest.mark.parametrize("arm", ["z1", "so100"])
def test_urdfs_that_name_a_joint_like_a_link_mount_in_python(arm):
    """The Z1 (fixed joint = link name) and SO-100 (revolute joint = link name) mount by path.

    The link keeps its name (the end-effector frame), the locked joint is named as in the URDF,
    and the caller's model is not changed.
    """
    case = arm_scenes.ARM_CASES[arm]
    share = arm_scenes.share_dir()
    urdf = share / "example-robot-data" / "robots" / case.urdf
    robot = FreeFloatingRobot.mounted(
        str(urdf),
        satellite=Satellite(case.mass, (case.side,) * 3),
        mount_xyz=(0.0, 0.0, case.side / 2),
        ee_frame=case.ee_frame,
        locked_joints=case.locked,
        package_dirs=[str(share)],
    )
    assert robot.ee_frame == case.ee_frame
    assert robot.model.frames[robot._ee_frame_id].type == pin.FrameType.BODY
    names = [f.name for f in robot.model.frames]
    assert len(names) == len(set(names))
    model = pin.buildModelFromUrdf(str(urdf))
    before = [f.name for f in model.frames]
    assert len(before) > len(set(before))  # the URDF does share a name
    FreeFloatingRobot.mounted(
        model,
        satellite=Satellite(case.mass, (case.side,) * 3),
        ee_frame=case.ee_frame,
        locked_joints=case.locked,
        mount_xyz=(0.0, 0.0, case.side / 2),
        collision="segments",
    )
    assert [f.name for f in model.frames] == before


def test_an_unlocked_gripper_names_the_locked_joints_key(tmp_path):
    """The SO-101 without locked_joints: the error names robot.locked_joints and the line."""
    case = arm_scenes.ARM_CASES["so101"]
    text = arm_scenes.scenario_text(case, np.zeros(5), np.zeros(3), [])
    text = text.replace("locked_joints = { gripper = 0.0 }", "locked_joints = { }")
    path = tmp_path / "so101.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "robot.locked_joints"
    assert "locked_joints = { gripper = 0.0 }" in str(err.value)


# ---------------------------------------------------------------------- the mount
UR5_START = [-0.5, -1.0, 1.8, -2.4, -1.57, 0.0]


def _ur5_scene_text(z: float, extra: str = "") -> str:
    return f"""
name = "ur5_mount"
[satellite]
mass = 150.0
size = [0.8, 0.8, 0.8]
[robot]
arm = "ur5"
mount_xyz = [0.0, 0.0, {z!r}]
{extra}
[initial]
base_position = [0.0, 0.0, 0.0]
base_rpy = [0.0, 0.0, 0.0]
joints = {UR5_START!r}
[target]
default = [0.5, 0.0, 0.6]
"""


def test_a_flush_mount_loads_and_its_contact_is_by_design():
    """The bundled UR5 (base mesh 3 mm below its frame): contact by design, shoulder checked."""
    scenario = load_scenario("ur5_satellite")
    checker = scenario.checker
    assert [name for name, _ in checker.mount_contacts] == ["base_link_0"]
    assert -0.005 < checker.mount_contacts[0][1] <= 0.0
    g = checker.geometry_model
    first = {g.geometryObjects[g.collisionPairs[p].first].name for p in checker.satellite_pairs}
    assert "shoulder_link_0" in first and "base_link_0" not in first


def test_a_mount_buried_by_a_few_mm_is_caught_by_the_checker_and_the_oracle(tmp_path):
    """4 mm into the face: refused at load naming the link; the oracle finds the penetration."""
    path = tmp_path / "buried.toml"
    path.write_text(_ur5_scene_text(0.396), encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "robot.mount_xyz"
    text = str(err.value)
    assert "'base_link'" in text and "mount_xyz = [0.0, 0.0, 0.4" in text
    desc = ro.read_scenario(path)
    om = ro.OracleModel(desc.mount)
    q = np.concatenate([desc.base_pose, om.to_model_order(desc.joints, om.chain)])
    rest = types.SimpleNamespace(
        q=np.concatenate([desc.base_pose, desc.joints])[None, :],
        ee=om.ee(q)[None, :],
        joint_names=om.chain,
    )
    report = ro.replay(desc, rest, desc.target, model=om)
    assert any(
        name.startswith("oracle_satellite") and "base_link_0" in name
        for name, *_ in report.penetrations
    ), report.summary()
    # The suggested mount loads.
    suggested = float(text.split("mount_xyz = [0.0, 0.0, ")[1].split("]")[0])
    path.write_text(_ur5_scene_text(suggested), encoding="utf-8")
    load_scenario(path)


def test_a_mount_at_the_centre_is_refused_as_a_mount():
    """mount_xyz = 0 buries the whole base: the message is about the mount."""
    robot = FreeFloatingRobot.mounted("ur5", satellite=Satellite(150.0, (0.8, 0.8, 0.8)))
    with pytest.raises(ScenarioError) as err:
        Scenario(robot, robot.state([0, 0, 0, 0, 0, 0, 1], UR5_START))
    assert err.value.key == "robot.mount_xyz" and "buries the arm" in str(err.value)


@pytest.mark.parametrize("name", ["ur5_satellite", "panda_satellite"])
def test_checker_and_oracle_check_the_same_satellite_pairs(name):
    """The same arm geometry is checked against the satellite body, and the same touches it."""
    from ovf_pin.scenario import bundled_scenario_path

    scenario = load_scenario(name)
    checker = scenario.checker
    g = checker.geometry_model
    ours = {g.geometryObjects[g.collisionPairs[p].first].name for p in checker.satellite_pairs}
    desc = ro.read_scenario(bundled_scenario_path(name))
    om = ro.OracleModel(desc.mount, desc.boxes)
    q = np.concatenate([desc.base_pose, om.to_model_order(desc.joints, om.chain)])
    by_design = om.mount_contacts(q)
    objs = om.geometry.geometryObjects
    theirs, touching = set(), set()
    for p, cp in enumerate(om.geometry.collisionPairs):
        if om.pair_kind[p] != "satellite":
            continue
        arm_name = objs[cp.second].name
        if by_design[p]:
            touching.add(arm_name)
        elif om.pair_joint[p] >= 2:
            theirs.add(arm_name)
    assert ours == theirs
    assert {n for n, _ in checker.mount_contacts} == touching


def test_radians_that_look_like_degrees_are_refused(tmp_path):
    """mount_rpy = [0, 90, 0] (no _deg): refused, pointing to mount_rpy_deg."""
    path = tmp_path / "rpy.toml"
    path.write_text(_ur5_scene_text(0.4, "mount_rpy = [0.0, 90.0, 0.0]"), encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "robot.mount_rpy" and "mount_rpy_deg" in str(err.value)


def test_rrt_grows_on_an_arm_with_an_unaligned_joint(scene_dir):
    """The TriFinger finger's first joint has an unaligned axis: the RRT's chain reads it."""
    scenario = load_scenario(_scene("finger_edu", scene_dir))
    kinds = {
        scenario.robot.model.joints[j].shortname() for j in range(2, scenario.robot.model.njoints)
    }
    assert "JointModelRevoluteUnaligned" in kinds
    result = make_planner("rrt", scenario, goal_bias=0.1, vertices=3000, seed=0).plan()
    assert result.extras["tree_vertices"] > 1
    if result.success:
        report = ro.replay(_scene("finger_edu", scene_dir), result.trajectory, result.target)
        assert report.penetrations == (), report.summary()
