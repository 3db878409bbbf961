"""Tests of :mod:`ovf_pin.scenario`: the bundled scenarios, the TOML loader and its errors.

Expected values come from Rybus (2022), Sections 4.3-4.4 (obstacle centres, sizes, angles,
safe zone, target grid, target P_T) and from a closed-form planar forward kinematics written
here (satellite frame at the origin, arm mount at [0.4, 0] m, two links of 0.6 m, Table 1).
Broken scenario files are copies of ``scenarios/case1.toml`` with one edit each.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from ovf_pin import Box, FreeFloatingRobot, State
from ovf_pin.errors import OvfPinError, ScenarioError
from ovf_pin.planners import make_planner
from ovf_pin.scenario import BUNDLED_SCENARIOS, Scenario, TargetGrid, load_scenario

#: The paper's scenarios among the bundled ones.
PAPER_CASES = ("case1", "case2", "case3")

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
URDF = REPO / "urdf" / "planar_2dof.urdf"

SAFE_ZONE = 0.04  # z_Γ [m], Sections 4.3 and 4.4

# Section 4.3 (case 1) and 4.4 (cases 2, 3): (centre [m], w [m], h [m], α [deg]).
PAPER_OBSTACLES = {
    "case1": [
        ((0.9, -0.215), 0.06, 0.21, 0.0),
        ((1.105, 0.0), 0.13, 0.13, 10.0),
        ((1.3, 0.3), 0.21, 0.11, -45.0),
    ],
    "case2": [
        ((0.95, 0.15), 0.16, 0.06, -45.0),
        ((0.95, -0.15), 0.16, 0.06, 45.0),
    ],
    "case3": [
        ((0.8, -0.215), 0.06, 0.21, -30.0),
        ((1.0, -0.215), 0.06, 0.21, 30.0),
        ((1.2, -0.215), 0.06, 0.21, -30.0),
        ((1.35, 0.4), 0.06, 0.21, 90.0),
        ((1.35, 0.2), 0.06, 0.21, 90.0),
        ((1.35, 0.0), 0.06, 0.21, 90.0),
    ],
}

THETA_A = (0.982, -2.608)  # puts the end effector at [0.700, -0.100] m
THETA_B = (1.14, -2.28)  # puts the end effector at [0.901, 0.000] m


# ---------------------------------------------------------------------------- reference code
def planar_fk(theta, base=(0.0, 0.0, 0.0), mount=(0.4, 0.0), lengths=(0.6, 0.6)) -> np.ndarray:
    """End-effector position of the planar 2-link arm on a satellite at ``base`` (x, y, yaw)."""
    x, y, yaw = base
    c, s = math.cos(yaw), math.sin(yaw)
    px = mount[0]
    py = mount[1]
    angle = 0.0
    for th, length in zip(theta, lengths, strict=True):
        angle += th
        px += length * math.cos(angle)
        py += length * math.sin(angle)
    return np.array([x + c * px - s * py, y + s * px + c * py])


def case1_text() -> str:
    """``case1.toml`` with its URDF path made absolute, so the copy loads from anywhere."""
    text = (SCENARIOS / "case1.toml").read_text(encoding="utf-8")
    old = 'urdf = "../urdf/planar_2dof.urdf"'
    assert old in text
    return text.replace(old, f"urdf = '{URDF}'")


def write_variant(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """Write ``case1.toml`` with the first ``old`` replaced by ``new`` to ``tmp_path/name``."""
    text = case1_text()
    assert old in text, f"test setup: {old!r} not in case1.toml"
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def assert_scenario_error(path: Path, key: str | None) -> ScenarioError:
    """Load ``path``; check a ScenarioError that names the file and ``key``."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert path.name in message
    if key is not None:
        assert f"'{key}'" in message
        assert info.value.key == key
    return info.value


# ---------------------------------------------------------------------------- bundled files
@pytest.fixture(scope="module")
def bundled() -> dict[str, Scenario]:
    return {name: load_scenario(SCENARIOS / f"{name}.toml") for name in PAPER_CASES}


@pytest.mark.parametrize("case", sorted(PAPER_OBSTACLES))
def test_bundled_obstacles_match_paper(bundled, case):
    """Obstacle centres, sizes and angles [rad] equal the paper's Section 4.3/4.4 values."""
    sc = bundled[case]
    expected = PAPER_OBSTACLES[case]
    assert len(sc.obstacles) == len(expected)
    for box, (center, w, h, alpha_deg) in zip(sc.obstacles, expected, strict=True):
        alpha = alpha_deg * math.pi / 180.0
        np.testing.assert_allclose(box.center, center, rtol=0, atol=1e-12)
        np.testing.assert_allclose(box.size, [w, h], rtol=0, atol=1e-12)
        assert box.angle == pytest.approx(alpha, abs=1e-12)
        rot = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
        np.testing.assert_allclose(box.rotation, rot, rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", sorted(PAPER_OBSTACLES))
def test_bundled_safe_zone_enlarges_each_side(bundled, case):
    """Safe zone is z_Γ = 0.04 m and each enlarged side length is the real one + 0.04 m."""
    sc = bundled[case]
    assert sc.safe_zone == pytest.approx(SAFE_ZONE, abs=1e-15)
    assert len(sc.enlarged_obstacles) == len(sc.obstacles)
    for real, big in zip(sc.obstacles, sc.enlarged_obstacles, strict=True):
        np.testing.assert_allclose(big.size, real.size + SAFE_ZONE, rtol=0, atol=1e-12)
        np.testing.assert_allclose(big.center, real.center, rtol=0, atol=0)
        np.testing.assert_allclose(big.rotation, real.rotation, rtol=0, atol=0)


@pytest.mark.parametrize("case", sorted(PAPER_OBSTACLES))
def test_bundled_grid_is_papers_target_set(bundled, case):
    """Grid Π_T: 64 x 64 = 4096 points over [0.7, 1.6] x [-0.4, 0.5] m, x varying fastest."""
    grid = bundled[case].grid
    assert isinstance(grid, TargetGrid)
    assert grid.shape == (64, 64)
    assert grid.size == 4096
    np.testing.assert_allclose(grid.lower, [0.7, -0.4], rtol=0, atol=1e-15)
    np.testing.assert_allclose(grid.upper, [1.6, 0.5], rtol=0, atol=1e-15)
    pts = grid.points()
    assert pts.shape == (4096, 2)
    # Independent construction: rows y0 x0, y0 x1, ..., y0 x63, y1 x0, ...
    xs = [0.7 + (1.6 - 0.7) * i / 63 for i in range(64)]
    ys = [-0.4 + (0.5 + 0.4) * j / 63 for j in range(64)]
    expected = np.array([[x, y] for y in ys for x in xs])
    np.testing.assert_allclose(pts, expected, rtol=0, atol=1e-12)
    for corner in ([0.7, -0.4], [1.6, -0.4], [1.6, 0.5], [0.7, 0.5]):
        assert np.min(np.linalg.norm(pts - corner, axis=1)) < 1e-12
    assert np.all(pts[:64, 1] == pts[0, 1])  # first 64 rows share y: x varies fastest
    assert pts[1, 0] > pts[0, 0]


def test_case1_default_target(bundled):
    """Case 1's default target is the paper's P_T = [1, -0.25] m (Section 4.3)."""
    np.testing.assert_allclose(bundled["case1"].default_target, [1.0, -0.25], rtol=0, atol=0)


# ---------------------------------------------------------------------------- initial states
def test_own_fk_pairs_joint_angles_with_ee_positions():
    """Closed-form FK: θ=(0.982,-2.608) gives [0.700,-0.100] m, θ=(1.14,-2.28) [0.901,0.000] m."""
    np.testing.assert_allclose(np.round(planar_fk(THETA_A), 3), [0.700, -0.100], atol=1e-12)
    np.testing.assert_allclose(np.round(planar_fk(THETA_B), 3), [0.901, 0.000], atol=1e-12)
    # The paper's text pairs them the other way: neither matches the other's position.
    assert np.linalg.norm(planar_fk(THETA_B) - [0.7, -0.1]) > 0.1
    assert np.linalg.norm(planar_fk(THETA_A) - [0.9, 0.0]) > 0.1


@pytest.mark.parametrize(
    ("case", "theta", "ee0"),
    [
        ("case1", THETA_A, (0.7, -0.1)),
        ("case2", THETA_B, (0.9, 0.0)),
        ("case3", THETA_A, (0.7, -0.1)),
    ],
)
def test_initial_state_pairing(bundled, case, theta, ee0):
    """Cases 1, 3 start with the end effector at [0.7, -0.1] m, case 2 at [0.9, 0] m, at rest."""
    sc = bundled[case]
    robot = sc.robot
    base, joints = robot.split(sc.initial.q)
    np.testing.assert_allclose(base, [0.0, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(joints, theta, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sc.initial.v, 0.0, rtol=0, atol=0)  # q_v(t=0) = 0
    assert np.linalg.norm(robot.ee_position(sc.initial.q) - ee0) < 2e-3
    assert np.linalg.norm(planar_fk(joints, base) - ee0) < 2e-3


@pytest.mark.parametrize("case", PAPER_CASES)
def test_scenario_files_document_the_pairing(case):
    """Each scenario file's comments explain that the paper pairs the initial states wrongly."""
    text = (SCENARIOS / f"{case}.toml").read_text(encoding="utf-8")
    comments = "\n".join(line for line in text.splitlines() if line.lstrip().startswith("#"))
    flat = " ".join(comments.replace("#", " ").split())
    assert re.search(r"wrong way round|note in case1\.toml", flat), case
    assert "0.982" in flat
    assert "1.14" in flat
    if case == "case3":  # refers to the note and says what the paper's theta really gives
        assert "case1.toml" in flat
        assert "0.901" in flat


# ---------------------------------------------------------------------------- loading by name
def test_load_by_bundled_name(bundled):
    """``load_scenario("case1")`` finds the bundled file and loads the same obstacles."""
    sc = load_scenario("case1")
    assert sc.name == "case1"
    assert sc.path is not None and sc.path.name == "case1.toml"
    for a, b in zip(sc.obstacles, bundled["case1"].obstacles, strict=True):
        np.testing.assert_array_equal(a.center, b.center)
        np.testing.assert_array_equal(a.size, b.size)


def test_missing_path_lists_bundled_names(tmp_path):
    """A missing scenario path raises ScenarioError naming the path and the bundled scenarios."""
    missing = tmp_path / "no_such_scenario.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(missing)
    message = str(info.value)
    assert "no_such_scenario.toml" in message
    for name in BUNDLED_SCENARIOS:
        assert name in message
    with pytest.raises(ScenarioError, match="case1"):
        load_scenario("case4")


# ---------------------------------------------------------------------------- loader errors
def test_unchanged_copy_loads(tmp_path):
    """The test's copy of case1.toml (absolute URDF path) loads: the error tests start valid."""
    path = write_variant(tmp_path, "copy.toml", "name = ", "name = ")
    sc = load_scenario(path)
    assert len(sc.obstacles) == 3
    assert sc.path == path.resolve()


# (file name, text to replace, replacement, expected key)
BROKEN = [
    ("unknown_top.toml", 'name = "case1"', 'name = "case1"\ncolour = "red"', "colour"),
    (
        "unknown_obstacle_key.toml",
        "angle_deg = 0.0",
        "angle_deg = 0.0\ndepth = 0.1",
        "obstacles[0].depth",
    ),
    (
        "center3.toml",
        "center = [0.9, -0.215]",
        "center = [0.9, -0.215, 0.0]",
        "obstacles[0].center",
    ),
    (
        "joints3.toml",
        "joints = [0.982, -2.608]",
        "joints = [0.982, -2.608, 0.0]",
        "initial.joints",
    ),
    ("width0.toml", "width = 0.06", "width = 0.0", "obstacles[0].width"),
    ("width_neg.toml", "width = 0.06", "width = -0.06", "obstacles[0].width"),
    ("height0.toml", "height = 0.21", "height = 0", "obstacles[0].height"),
    ("height_neg.toml", "height = 0.21", "height = -0.21", "obstacles[0].height"),
    ("no_urdf.toml", f"urdf = '{URDF}'", "urdf = 'does_not_exist.urdf'", "robot.urdf"),
    ("bad_frame.toml", 'ee_frame = "end_effector"', 'ee_frame = "gripper"', "robot.ee_frame"),
    (
        # an obstacle centred on link 1 (midpoint of [0.4, 0] -> [0.733, 0.499] m)
        "collision.toml",
        "[target]",
        '[[obstacles]]\nname = "on_arm"\ncenter = [0.567, 0.249]\nwidth = 0.05\n'
        "height = 0.05\n\n[target]",
        "initial",
    ),
    ("limits.toml", "joints = [0.982, -2.608]", "joints = [2.7, -2.608]", "initial.joints"),
    (
        "limits_deg.toml",
        "joints = [0.982, -2.608]",
        "joints_deg = [160.0, -30.0]",  # 160 deg > 150 deg limit of joint 1
        "initial.joints",
    ),
    ("negative_safe_zone.toml", "safe_zone = 0.04", "safe_zone = -0.01", "safe_zone"),
    ("both_angles.toml", "angle_deg = 0.0", "angle_deg = 0.0\nangle = 0.0", "obstacles[0].angle"),
    ("grid_reversed.toml", "x = [0.7, 1.6]", "x = [1.6, 0.7]", "grid.x"),
    ("grid_empty.toml", "y = [-0.4, 0.5]", "y = [0.5, 0.5]", "grid.y"),
    ("grid_n0.toml", "n = 64", "n = 0", "grid.n"),
    ("grid_nneg.toml", "n = 64", "n = -3", "grid.n"),
    ("planner_table.toml", "n = 64", "n = 64\n\n[planner]\novf = 3", "planner.ovf"),
    (
        "target3.toml",
        "default = [1.0, -0.25]",
        "default = [1.0, -0.25, 0.0]",
        "target.default",
    ),
]


@pytest.mark.parametrize(
    ("name", "old", "new", "key"), BROKEN, ids=[b[0].removesuffix(".toml") for b in BROKEN]
)
def test_broken_file_names_file_and_key(tmp_path, name, old, new, key):
    """Each broken file raises ScenarioError whose message names the file and offending key."""
    err = assert_scenario_error(write_variant(tmp_path, name, old, new), key)
    message = str(err)
    last = key.rsplit(".", 1)[-1]
    if key == "colour":
        assert "colour" in message
    if name == "unknown_obstacle_key.toml":
        assert "depth" in message
    if name == "collision.toml":
        assert "collision" in message and "on_arm" in message
    if name == "planner_table.toml":
        assert "table of option overrides" in message
    assert last.split("[")[0] in message


# (file name, the [planner.*] table added, expected key, words of the message)
BROKEN_PLANNER_TABLES = [
    ("planner_option.toml", "[planner.ovf]\nnosuch = 1", "planner.ovf", ["nosuch"]),
    ("planner_type.toml", '[planner.ovf]\nk_step = "many"', "planner.ovf", ["k_step"]),
    ("planner_name.toml", "[planner.xyz]\nk_step = 5", "planner.xyz", ["xyz", "ovf", "rrt"]),
    ("planner_rrt.toml", '[planner.rrt]\nvertices = "x"', "planner.rrt", ["vertices"]),
]


@pytest.mark.parametrize(
    ("name", "table", "key", "words"),
    BROKEN_PLANNER_TABLES,
    ids=[b[0].removesuffix(".toml") for b in BROKEN_PLANNER_TABLES],
)
def test_broken_planner_table_names_file_and_key_when_a_planner_is_made(
    tmp_path, name, table, key, words
):
    """A bad [planner.*] table loads; making any planner raises ScenarioError naming file, key."""
    path = write_variant(tmp_path, name, "n = 64", f"n = 64\n\n{table}")
    sc = load_scenario(path)
    for method in ("ovf", "apf"):
        with pytest.raises(ScenarioError) as info:
            make_planner(method, sc)
        message = str(info.value)
        assert path.name in message and f"'{key}'" in message and info.value.key == key
        assert all(w in message for w in words)


def test_invalid_toml_syntax(tmp_path):
    """A TOML syntax error raises ScenarioError naming the file and the line."""
    path = write_variant(tmp_path, "syntax.toml", "safe_zone = 0.04", "safe_zone = ")
    err = assert_scenario_error(path, None)
    assert "TOML" in str(err)
    line = next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if "safe_zone" in ln)
    assert f"line {line}" in str(err)


def test_non_number_safe_zone_key_has_no_leading_dot(tmp_path):
    """A non-numeric top-level safe_zone names the key 'safe_zone' (as a negative one does)."""
    path = write_variant(tmp_path, "safe_zone_str.toml", "safe_zone = 0.04", 'safe_zone = "wide"')
    assert_scenario_error(path, "safe_zone")


def test_non_string_ee_frame_is_scenario_error(tmp_path):
    """A non-string ee_frame gives a ScenarioError for robot.ee_frame, not a Pinocchio error."""
    path = write_variant(tmp_path, "frame_int.toml", 'ee_frame = "end_effector"', "ee_frame = 5")
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert "robot.ee_frame" in str(exc)
        assert path.name in str(exc)
    except Exception as exc:  # the point of the test is which exception escapes
        pytest.fail(f"raised {type(exc).__name__} instead of ScenarioError: {exc}")
    else:
        pytest.fail("a non-string ee_frame was accepted")


def test_joints_deg_converted_to_radians(tmp_path):
    """``joints_deg`` is accepted and converted: the state holds the same angles in radians."""
    deg = [math.degrees(THETA_A[0]), math.degrees(THETA_A[1])]
    path = write_variant(
        tmp_path,
        "deg.toml",
        "joints = [0.982, -2.608]",
        f"joints_deg = [{deg[0]!r}, {deg[1]!r}]",
    )
    sc = load_scenario(path)
    np.testing.assert_allclose(sc.robot.joints_of(sc.initial.q), THETA_A, rtol=0, atol=1e-12)
    assert np.linalg.norm(sc.robot.ee_position(sc.initial.q) - [0.7, -0.1]) < 2e-3


def test_joints_and_joints_deg_both_rejected(tmp_path):
    """Giving both ``joints`` and ``joints_deg`` raises ScenarioError for initial.joints."""
    path = write_variant(
        tmp_path,
        "both_joints.toml",
        "joints = [0.982, -2.608]",
        "joints = [0.982, -2.608]\njoints_deg = [56.0, -149.0]",
    )
    assert_scenario_error(path, "initial.joints")


def test_angle_in_radians_accepted(tmp_path):
    """An obstacle ``angle`` (no _deg) is taken in radians."""
    path = write_variant(tmp_path, "rad.toml", "angle_deg = 10.0", "angle = 0.5")
    sc = load_scenario(path)
    assert sc.obstacles[1].angle == pytest.approx(0.5, abs=1e-12)


def test_planner_overrides_reach_planner(tmp_path):
    """``[planner.ovf] k_step = 5`` in the file sets the planner's option; kwargs win over it."""
    path = write_variant(tmp_path, "override.toml", "n = 64", "n = 64\n\n[planner.ovf]\nk_step = 5")
    sc = load_scenario(path)
    assert sc.options_for("ovf") == {"k_step": 5}
    assert make_planner("ovf", sc).options.k_step == 5
    assert make_planner("ovf", sc, k_step=7).options.k_step == 7
    # The bundled case 1 has no override: the paper's k_step = 2000 applies.
    assert make_planner("ovf", load_scenario("case1")).options.k_step == 2000


# ---------------------------------------------------------------------------- programmatic
@pytest.fixture(scope="module")
def robot() -> FreeFloatingRobot:
    return FreeFloatingRobot(URDF, "planar", ee_frame="end_effector")


def near_link1_box(offset: float, half: float) -> Box:
    """A square of half side ``half`` beside link 1 at θ_A, its near face ``offset - half`` away.

    Link 1 runs from the mount [0.4, 0] m at angle θ_1; the square is centred ``offset`` from
    the link's midpoint along the link normal and turned with the link.
    """
    th1 = THETA_A[0]
    u = np.array([math.cos(th1), math.sin(th1)])
    n = np.array([-u[1], u[0]])  # away from link 2, which lies at x >= 0.7 m
    mid = np.array([0.4, 0.0]) + 0.3 * u
    return Box.planar(mid + offset * n, 2 * half, 2 * half, th1, "beside_link1")


def test_programmatic_scenario_in_collision_raises(robot):
    """A Scenario whose initial arm touches an (enlarged) obstacle raises ScenarioError."""
    state = robot.state([0.0, 0.0, 0.0], THETA_A)
    box = near_link1_box(offset=0.025, half=0.01)  # 0.015 m clearance to the real box
    sc = Scenario(robot=robot, initial=state, obstacles=[box], safe_zone=0.0)
    assert sc.checker.min_clearance(state.q) == pytest.approx(0.015, abs=1e-6)
    Scenario(robot=robot, initial=state, obstacles=[box], safe_zone=0.02)  # face at 0.005 m
    with pytest.raises(ScenarioError, match="collision"):
        Scenario(robot=robot, initial=state, obstacles=[box], safe_zone=0.04)  # face at -0.005
    with pytest.raises(ScenarioError, match="collision"):
        Scenario(robot=robot, initial=state, obstacles=[near_link1_box(0.0, 0.02)])


def test_programmatic_scenario_outside_limits_raises(robot):
    """A Scenario whose initial joints are outside the limits raises ScenarioError."""
    q = np.array([0.0, 0.0, 1.0, 0.0, 2.7, -2.608])  # θ_1 = 2.7 rad > 150 deg
    with pytest.raises(ScenarioError) as info:
        Scenario(robot=robot, initial=State(q, np.zeros(5)))
    assert info.value.key == "initial.joints"


def test_programmatic_negative_safe_zone_raises(robot):
    """A negative safe zone given in code raises ScenarioError."""
    with pytest.raises(ScenarioError):
        Scenario(robot=robot, initial=robot.state([0, 0, 0], THETA_A), safe_zone=-0.01)


def test_target_grid_validation():
    """TargetGrid rejects max <= min and zero points per axis."""
    with pytest.raises(OvfPinError):
        TargetGrid(np.array([0.7, -0.4]), np.array([0.7, 0.5]), (4, 4))
    with pytest.raises(OvfPinError):
        TargetGrid(np.array([0.7, -0.4]), np.array([1.6, 0.5]), (0, 4))
    one = TargetGrid(np.array([0.7, -0.4]), np.array([1.6, 0.5]), (1, 2))
    np.testing.assert_allclose(one.points(), [[0.7, -0.4], [0.7, 0.5]], atol=0)


@pytest.mark.parametrize("rot", [(0.0, 0.0), (2.0, 0.0)])
def test_non_unit_base_orientation_refused(bundled, rot):
    """A planar base orientation (cos ψ, sin ψ) of norm 0 or 2 in a State is refused.

    robot.state builds it from a yaw (always unit); a State built by hand is checked by the
    Scenario, which names the key to fix.
    """
    sc = bundled["case1"]
    q = np.array(sc.initial.q)
    q[2:4] = rot
    with pytest.raises(ScenarioError, match="unit vector") as info:
        Scenario(robot=sc.robot, initial=State(q, sc.initial.v), obstacles=sc.obstacles)
    assert info.value.key == "initial.base_pose"


def _many_boxes_text(n: int) -> str:
    """case 1 with n small boxes far from the arm (a 100-wide lattice from x = 3 m)."""
    text = case1_text()
    head = text[: text.index("[[obstacles]]")]
    boxes = "".join(
        f"[[obstacles]]\ncenter = [{3.0 + (i % 100) * 0.5}, {-25.0 + (i // 100) * 0.5}]\n"
        "width = 0.1\nheight = 0.1\n"
        for i in range(n)
    )
    return head + boxes


def test_ten_thousand_obstacles_go_in_one_compiled_step(tmp_path, monkeypatch):
    """10 000 boxes load through the one-step append; the checker holds every box.

    One-by-one ``addGeometryObject`` copies the pair map per object (3 000 took 32 s); the
    load time itself is measured in ``benchmarks/``, not here.
    """
    from ovf_pin import _native
    from ovf_pin.geometry import scene

    native = _native.load()
    if native is None:  # the one-step append needs the compiled batch
        pytest.skip("the compiled batch is not available (no C++ compiler or OVF_PIN_NATIVE=0)")
    appended: list[int] = []

    class Counting:
        def __getattr__(self, name):
            return getattr(native, name)

        def append_geometry_objects(self, gmodel, objects):
            appended.append(len(objects))
            return native.append_geometry_objects(gmodel, objects)

    monkeypatch.setattr(_native, "load", lambda: Counting())
    path = tmp_path / "many.toml"
    path.write_text(_many_boxes_text(10_000), encoding="utf-8")
    sc = load_scenario(path)
    assert appended == [10_000]
    assert len(sc.obstacles) == 10_000
    assert sc.checker.geometry_model.ngeoms == 10_000 + sc.robot.n_joints
    assert scene.BULK_OBJECTS <= 10_000


def test_bulk_obstacles_give_the_same_checker(monkeypatch):
    """Adding 300 obstacles in one compiled step gives the checker one-by-one adds give."""
    from ovf_pin import _native
    from ovf_pin.geometry import scene
    from ovf_pin.scenario import _scenario_from_text

    if _native.load() is None:
        pytest.skip("the compiled batch is not available")
    text = _many_boxes_text(300)
    bulk = _scenario_from_text(text, REPO / "scenarios" / "many.toml")
    monkeypatch.setattr(scene, "BULK_OBJECTS", 10**9)
    single = _scenario_from_text(text, REPO / "scenarios" / "many.toml")
    a, b = bulk.checker.geometry_model, single.checker.geometry_model
    assert a.ngeoms == b.ngeoms == 302
    np.testing.assert_array_equal(a.collisionPairMapping, b.collisionPairMapping)
    assert [o.name for o in a.geometryObjects] == [o.name for o in b.geometryObjects]
    assert [(p.first, p.second) for p in a.collisionPairs] == [
        (p.first, p.second) for p in b.collisionPairs
    ]
    q = bulk.initial.q
    np.testing.assert_array_equal(bulk.checker.distances(q), single.checker.distances(q))


def test_at_rest_from_another_state_shares_the_geometry():
    """at_rest_from(q): that configuration at rest, the same checker and obstacles."""
    case1 = load_scenario("case1")
    start = np.array(case1.initial.q, dtype=float)
    q = start.copy()
    q[case1.robot.nbq] += 0.1
    moved = case1.at_rest_from(q)
    assert np.array_equal(moved.initial.q, q) and not np.any(moved.initial.v)
    assert moved.checker is case1.checker and moved.obstacles == case1.obstacles
    assert np.array_equal(case1.initial.q, start)  # the original keeps its start
