"""The meshcat view: self-contained HTML, rendered in a real headless Chromium."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ovf_pin import FreeFloatingRobot, load_scenario, make_planner
from ovf_pin.cli import main
from ovf_pin.errors import TrajectoryError
from ovf_pin.trajectory import Trajectory
from ovf_pin.viz.meshcat_view import ROOT, build_scene, export_html

#: CI sets this so that a missing browser fails the test instead of skipping it.
REQUIRE_BROWSER = os.environ.get("OVF_PIN_REQUIRE_BROWSER") == "1"


def _browser() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    if REQUIRE_BROWSER:
        pytest.fail("no Chromium found but OVF_PIN_REQUIRE_BROWSER=1 (apt-get install chromium)")
    pytest.skip("no Chromium on this machine: apt-get install chromium to run the render test")


def _render(html: Path, png: Path, tmp: Path, size=(800, 600)) -> np.ndarray:
    """Screenshot of ``html`` in headless Chromium (software WebGL, no network)."""
    cmd = [
        _browser(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        f"--user-data-dir={tmp / 'chromium-profile'}", f"--window-size={size[0]},{size[1]}",
        "--virtual-time-budget=4000", "--hide-scrollbars", f"--screenshot={png}",
        html.resolve().as_uri(),
    ]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    assert png.exists() and png.stat().st_size > 0, "Chromium wrote no screenshot"
    import matplotlib.image as mpimg

    return mpimg.imread(png)[..., :3].astype(float)


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


@pytest.fixture(scope="module")
def case1_plan(case1):
    return make_planner("ovf", case1).plan()


def test_html_is_self_contained(tmp_path, case1, case1_plan):
    """The exported HTML loads no script, style or data from the network."""
    path = export_html(case1, tmp_path / "a.html", case1_plan.trajectory.retimed(5.0),
                       case1_plan.target)
    text = path.read_text()
    assert len(text) > 500_000  # meshcat's JavaScript is inlined
    assert not re.search(r"""<script[^>]+src\s*=""", text)
    assert not re.search(r"""<link[^>]+href\s*=\s*["']https?:""", text)
    assert not re.search(r"""fetch\(\s*["']https?:""", text)
    for style in re.findall(r"<style>(.*?)</style>", text, flags=re.S):
        assert "@import" not in style and "url(" not in style


def test_scene_animates_every_moving_part(case1, case1_plan):
    """The animation has a track for the satellite, each link, joint and the end effector."""
    traj = case1_plan.trajectory.retimed(4.0)
    scene = build_scene(case1, traj, case1_plan.target, fps=25)
    anims = [c for c in scene.commands if type(c).__name__ == "SetAnimation"]
    assert len(anims) == 1
    lowered = anims[0].animation.lower()
    paths = {a["path"] for a in lowered}
    n = case1.robot.n_joints
    expected = {f"/{ROOT}/satellite", f"/{ROOT}/end_effector"}
    expected |= {f"/{ROOT}/links/{k}" for k in range(n)} | {f"/{ROOT}/joints/{k}" for k in range(n)}
    assert paths == expected
    # 4 s at 25 fps: 101 key frames; the last satellite key is the final base pose.
    sat = next(a for a in lowered if a["path"] == f"/{ROOT}/satellite")["clip"]["tracks"]
    pos = next(t for t in sat if t["name"] == ".position")["keys"]
    assert len(pos) == 101
    final_base = case1_plan.final_base
    np.testing.assert_allclose(pos[-1]["value"][:2], final_base[:2], atol=1e-12)


def test_trajectory_of_other_robot_rejected(case1, tmp_path):
    """A trajectory of another robot is rejected with a clear error (API and CLI)."""
    other = FreeFloatingRobot(
        Path(__file__).resolve().parents[1] / "urdf" / "spatial_3dof.urdf", "free_flyer",
        ee_frame="tool",
    )
    q = other.configuration([0, 0, 0, 0, 0, 0, 1], [0.0, 0.2, -0.4])
    traj = Trajectory.from_states(
        other, np.array([0.0, 1.0]), np.stack([q, q]), np.zeros((2, other.nv)),
        np.stack([other.ee_position(q)] * 2),
    )
    with pytest.raises(TrajectoryError, match="does not match"):
        build_scene(case1, traj)
    path = traj.to_npz(tmp_path / "other.npz")
    assert main(["show", "case1", "--traj", str(path), "--html", str(tmp_path / "x.html")]) == 2


def test_show_static_scene_and_trajectory_file(tmp_path, case1_plan, capsys):
    """`show` without a trajectory writes a static scene; with --traj it animates the file."""
    static = tmp_path / "static.html"
    assert main(["show", "case2", "--html", str(static)]) == 0
    assert "ovfPinCommands" in static.read_text()
    traj = case1_plan.trajectory.retimed(3.0).to_csv(tmp_path / "plan.csv")
    animated = tmp_path / "anim.html"
    assert main(["show", "case1", "--traj", str(traj), "--html", str(animated)]) == 0
    assert animated.stat().st_size > static.stat().st_size


def _mask(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b).sum(axis=2) > 0.15


def test_render_in_headless_chromium(tmp_path, case1, case1_plan):
    """Rendered in Chromium: not blank, and the robot's pixels are where the scene puts them.

    Three static renders with the same camera: the full scene, the scene without the robot
    (satellite, links, joints hidden) and an empty scene. The robot's pixels (full vs.
    without robot) must exist and lie to the left of the obstacles' pixels (without robot vs.
    empty), as the satellite and the arm (x < 0.75 m) are left of the obstacles (x > 0.85 m)
    in the world and the camera looks down with world x to the right.
    """
    robot_parts = ("satellite", "links", "joints", "end_effector")
    full = build_scene(case1, None, case1_plan.target)
    no_robot = build_scene(case1, None, case1_plan.target)
    for part in robot_parts:
        no_robot.set_property(f"/{ROOT}/{part}", "visible", False)
    empty = build_scene(case1, None, case1_plan.target)
    empty.set_property(f"/{ROOT}", "visible", False)
    shots = {}
    for name, scene in (("full", full), ("no_robot", no_robot), ("empty", empty)):
        html = tmp_path / f"{name}.html"
        html.write_text(scene.to_html())
        shots[name] = _render(html, tmp_path / f"{name}.png", tmp_path)
    img = shots["full"]
    assert img.std() > 0.02  # not a blank page
    robot = _mask(shots["full"], shots["no_robot"])
    obstacles = _mask(shots["no_robot"], shots["empty"])
    assert robot.sum() > 500, "the robot is not visible"
    assert obstacles.sum() > 500, "the obstacles are not visible"
    robot_x = np.nonzero(robot)[1]
    obstacle_x = np.nonzero(obstacles)[1]
    assert np.median(robot_x) < np.median(obstacle_x)
    assert np.percentile(robot_x, 10) < np.percentile(obstacle_x, 10)


def test_animated_plan_renders(tmp_path, case1, case1_plan):
    """The exported case-1 plan (with its animation) renders a non-blank scene."""
    html = export_html(case1, tmp_path / "plan.html", case1_plan.trajectory.retimed(2.0),
                       case1_plan.target)
    img = _render(html, tmp_path / "plan.png", tmp_path)
    assert img.std() > 0.02


def test_live_meshcat_server_receives_the_scene(case1, case1_plan):
    """`show` starts a meshcat server, serves the viewer page and holds every scene command."""
    import urllib.request

    from ovf_pin.viz.meshcat_view import show

    scene = build_scene(case1, case1_plan.trajectory.retimed(1.0), case1_plan.target)
    vis, url = show(case1, case1_plan.trajectory.retimed(1.0), case1_plan.target)
    try:
        assert url.startswith("http://")
        page = urllib.request.urlopen(url, timeout=20).read().decode()
        assert "MeshCat" in page or "meshcat" in page
        # The server's own static export replays its scene tree: one command per stored
        # object, property, transform and the animation, at least one per scene object.
        static = vis.static_html()
        n_objects = sum(type(c).__name__ == "SetObject" for c in scene.commands)
        assert static.count("handle_command_bytearray(new Uint8Array") >= n_objects
    finally:
        vis.window.server_proc.kill()
        vis.window.server_proc.wait(timeout=20)
