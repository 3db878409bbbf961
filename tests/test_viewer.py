"""The meshcat view: self-contained HTML, rendered in a real headless Chromium."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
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
        _browser(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        f"--user-data-dir={tmp / 'chromium-profile'}",
        f"--window-size={size[0]},{size[1]}",
        "--virtual-time-budget=4000",
        "--hide-scrollbars",
        f"--screenshot={png}",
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
    path = export_html(
        case1, tmp_path / "a.html", case1_plan.trajectory.time_scaled(5.0), case1_plan.target
    )
    text = path.read_text()
    assert len(text) > 500_000  # meshcat's JavaScript is inlined
    assert not re.search(r"""<script[^>]+src\s*=""", text)
    assert not re.search(r"""<link[^>]+href\s*=\s*["']https?:""", text)
    assert not re.search(r"""fetch\(\s*["']https?:""", text)
    for style in re.findall(r"<style>(.*?)</style>", text, flags=re.S):
        assert "@import" not in style and "url(" not in style


def test_scene_animates_every_moving_part(case1, case1_plan):
    """The animation has a track for the satellite, each link, joint and the end effector."""
    traj = case1_plan.trajectory.time_scaled(4.0)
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
        Path(__file__).resolve().parents[1] / "urdf" / "spatial_3dof.urdf",
        "free_flyer",
        ee_frame="tool",
    )
    q = other.configuration([0, 0, 0, 0, 0, 0, 1], [0.0, 0.2, -0.4])
    traj = Trajectory.from_states(
        other,
        np.array([0.0, 1.0]),
        np.stack([q, q]),
        np.zeros((2, other.nv)),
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
    traj = case1_plan.trajectory.time_scaled(3.0).to_csv(tmp_path / "plan.csv")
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
    html = export_html(
        case1, tmp_path / "plan.html", case1_plan.trajectory.time_scaled(2.0), case1_plan.target
    )
    img = _render(html, tmp_path / "plan.png", tmp_path)
    assert img.std() > 0.02


def test_live_meshcat_server_receives_the_scene(case1, case1_plan):
    """`show` starts a meshcat server, serves the viewer page and holds every scene command."""
    import urllib.request

    from ovf_pin.viz.meshcat_view import show

    scene = build_scene(case1, case1_plan.trajectory.time_scaled(1.0), case1_plan.target)
    vis, url = show(case1, case1_plan.trajectory.time_scaled(1.0), case1_plan.target)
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


# ---------------------------------------------------------------------- meshes (mounted arms)
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def ur5():
    """A UR5 from example-robot-data on a 150 kg, 0.8 m satellite (visual meshes loaded)."""
    from ovf_pin.errors import MissingDependencyError
    from ovf_pin.mounting import example_robot_data_dir

    try:
        example_robot_data_dir()
    except MissingDependencyError:
        pytest.skip("example-robot-data is not installed: pip install 'ovf-pin[all]'")
    scenario = load_scenario(DATA / "ur5_satellite.toml")
    assert scenario.robot.visual_model is not None
    return scenario


def _ur5_motion(scenario, n_steps=8):
    """A zero-momentum joint motion of the UR5 (its base turns and moves)."""
    robot = scenario.robot
    q = scenario.initial.q.copy()
    start = robot.joints_of(q)
    goal = start + np.array([0.8, -0.4, 0.6, 0.5, -0.7, 0.9])
    qs = [q]
    for s in np.linspace(0.0, 1.0, n_steps + 1)[1:]:
        q, _ = robot.propagate(q, start + s * (goal - start))
        qs.append(q)
    qs = np.array(qs)
    ee = np.array([robot.ee_position(q) for q in qs])
    t = np.linspace(0.0, 2.0, len(qs))
    return Trajectory.from_states(robot, t, qs, np.zeros((len(qs), robot.nv)), ee)


def _lowered_objects(scene):
    """{path: lowered SetObject command} of a scene."""
    return {c.path.lower(): c.lower() for c in scene.commands if type(c).__name__ == "SetObject"}


def test_mesh_scene_embeds_every_visual_and_the_satellite_box(ur5):
    """Every UR5 visual is embedded with its mesh data, and the satellite is the [satellite] box.

    Each visual is an object holding its mesh file's data (DAE text), no mesh refers to a
    file or URL, the link segments are gone; robot_style="segments" brings them back.
    """
    from ovf_pin.viz.meshcat_view import VISUALS

    scene = build_scene(ur5, None, ur5.default_target)
    objects = _lowered_objects(scene)
    visuals = [o for o in ur5.robot.visual_model.geometryObjects if o.name != "satellite_body"]
    assert len(visuals) == 7
    for vis in visuals:
        node = f"/{ROOT}/{VISUALS}/{vis.name}"
        mine = [lo for path, lo in objects.items() if path == node or path.startswith(node + "/")]
        assert mine, f"no object for {vis.name}"
        data = [lo["object"]["object"].get("data") for lo in mine]
        assert all(d for d in data), f"{vis.name}: a mesh without embedded data"
        text = Path(vis.meshPath).read_text()
        # The file's geometry (its largest float array) is in the embedded DAE pieces.
        arrays = re.findall(r"<float_array[^>]*>([^<]*)</float_array>", text)
        assert max(arrays, key=len)[:2000] in "".join(data)
        for lo in mine:
            obj = lo["object"]["object"]
            assert all(v.startswith("data:") for v in obj.get("resources", {}).values())
    blob = b"".join(scene.packed())
    assert b"package://" not in blob and b"file://" not in blob
    assert not any(p.startswith((f"/{ROOT}/links", f"/{ROOT}/joints")) for p in objects)
    sat = objects[f"/{ROOT}/satellite"]["object"]["geometries"][0]
    np.testing.assert_allclose(
        [sat["width"], sat["height"], sat["depth"]], ur5.robot.satellite.size, atol=1e-12
    )
    # The segment drawing stays available.
    segments = _lowered_objects(build_scene(ur5, None, robot_style="segments"))
    assert f"/{ROOT}/links/0" in segments
    assert not any(p.startswith(f"/{ROOT}/{VISUALS}") for p in segments)


def test_stl_meshes_are_embedded_with_normals(ur5):
    """STL visuals are embedded as binary STL with the file's triangles and unit normals.

    The UR5's collision STL files (used here as visuals) carry zero normals, which three.js
    would light black.
    """
    import struct

    from ovf_pin.viz.meshcat_meshes import visual_parts

    parts = [p for p in visual_parts(ur5.robot.collision_model) if p.source.endswith(".stl")]
    assert len(parts) == 7
    for part in parts:
        (obj,) = part.objects
        stl = obj.lower()["geometries"][0]["data"].data
        raw = Path(part.source).read_bytes()
        count = struct.unpack("<I", stl[80:84])[0]
        assert count == struct.unpack("<I", raw[80:84])[0] and len(stl) == 84 + 50 * count
        rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        ours = np.frombuffer(stl, rec, offset=84)
        theirs = np.frombuffer(raw, rec, offset=84)
        np.testing.assert_array_equal(ours["v"], theirs["v"])
        norms = np.linalg.norm(ours["n"], axis=1)
        assert np.mean(np.abs(norms - 1.0) < 1e-5) > 0.99  # degenerate slivers may be 0


def test_mesh_animation_follows_the_link_poses(ur5):
    """Each visual's animated pose is oMi[parent joint] * placement at every frame.

    The poses are composed here from Pinocchio's forward kinematics; the mesh fixed to the
    satellite keeps its pose in the satellite frame while the satellite moves.
    """
    from ovf_pin.viz.meshcat_view import VISUALS

    robot = ur5.robot
    traj = _ur5_motion(ur5)
    scene = build_scene(ur5, traj, ur5.default_target, fps=4)
    (anim,) = [c for c in scene.commands if type(c).__name__ == "SetAnimation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim.animation.lower()}
    visuals = [
        (gid, o)
        for gid, o in enumerate(robot.visual_model.geometryObjects)
        if o.name != "satellite_body"
    ]
    assert set(tracks) == {f"/{ROOT}/satellite", f"/{ROOT}/end_effector"} | {
        f"/{ROOT}/{VISUALS}/{o.name}" for _, o in visuals
    }
    data = robot.model.createData()
    for frame, i in enumerate(_frames_of(traj, 4)):
        pin.forwardKinematics(robot.model, data, traj.q[i])
        for _, obj in visuals:
            expected = data.oMi[obj.parentJoint] * obj.placement
            keys = {t["name"]: t["keys"] for t in tracks[f"/{ROOT}/{VISUALS}/{obj.name}"]}
            pos = keys[".position"][frame]["value"]
            x, y, z, w = keys[".quaternion"][frame]["value"]
            np.testing.assert_allclose(pos, expected.translation, atol=1e-9)
            rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(rot, expected.rotation, atol=1e-9)
    # base_link is fixed to the satellite: its pose in the satellite frame never changes,
    # while the satellite itself moves.
    base = next(o for _, o in visuals if o.parentJoint == 1)
    poses = {}
    for path in (f"/{ROOT}/satellite", f"/{ROOT}/{VISUALS}/{base.name}"):
        keys = {t["name"]: t["keys"] for t in tracks[path]}
        poses[path] = [
            pin.SE3(pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix(), np.array(p))
            for p, q in zip(
                (k["value"] for k in keys[".position"]),
                (k["value"] for k in keys[".quaternion"]),
                strict=True,
            )
        ]
    sat, mesh = poses.values()
    relative = [(s.inverse() * m).homogeneous for s, m in zip(sat, mesh, strict=True)]
    np.testing.assert_allclose(relative, [relative[0]] * len(relative), atol=1e-9)
    assert np.linalg.norm(sat[-1].translation - sat[0].translation) > 1e-4


def _frames_of(traj, fps):
    from ovf_pin.viz.meshcat_view import _frames

    return _frames(traj, fps)[0]  # (indices, frame rate)


def test_meshes_requested_for_a_robot_without_visual_model(case1):
    """Meshes for a robot without visual model, or an unknown style, are clear errors.

    The planar URDF-root robot keeps its segments with robot_style="auto".
    """
    from ovf_pin.errors import ConfigurationError, ModelError

    with pytest.raises(ModelError, match="no visual model"):
        build_scene(case1, None, robot_style="meshes")
    with pytest.raises(ConfigurationError, match="robot_style"):
        build_scene(case1, None, robot_style="wireframe")
    assert f"/{ROOT}/links/0" in _lowered_objects(build_scene(case1, None))


def test_show_html_of_a_mounted_arm(tmp_path, ur5, capsys):
    """`ovf-pin show <ur5 scenario> --html` embeds the meshes; --segments does not.

    The mesh page is several MB larger and still loads no script from the network.
    """
    meshes, segments = tmp_path / "m.html", tmp_path / "s.html"
    assert main(["show", str(DATA / "ur5_satellite.toml"), "--html", str(meshes)]) == 0
    assert (
        main(["show", str(DATA / "ur5_satellite.toml"), "--segments", "--html", str(segments)]) == 0
    )
    text = meshes.read_text()
    assert meshes.stat().st_size > segments.stat().st_size + 5_000_000
    assert not re.search(r"""<script[^>]+src\s*=""", text)
    assert not re.search(r"""fetch\(\s*["']https?:""", text)


def test_arm_meshes_render_in_headless_chromium(tmp_path, ur5):
    """Rendered in Chromium, the UR5's meshes are drawn where the arm is.

    Hiding the meshes changes thousands of pixels, and those pixels lie where the arm's
    joint-to-joint segments (drawn alone with the same camera) project, covering most of
    them.

    Four static renders share one camera: the mesh scene, the same scene with the meshes
    hidden, the segment drawing of the same state with everything else hidden, and that
    drawing with the segments hidden too.
    """
    from ovf_pin.viz.meshcat_view import VISUALS, SceneCommands

    meshes = build_scene(ur5, None, ur5.default_target)
    no_arm = SceneCommands(list(meshes.commands))
    no_arm.set_property(f"/{ROOT}/{VISUALS}", "visible", False)
    segments = build_scene(ur5, None, ur5.default_target, robot_style="segments")
    for part in ("obstacles", "safe_zones", "satellite", "end_effector", "target", "system_com"):
        segments.set_property(f"/{ROOT}/{part}", "visible", False)
    camera = [
        c
        for c in meshes.commands
        if c.path.lower() in (f"/{ROOT}", "/Cameras/default/rotated/<object>")
        and type(c).__name__ in ("SetTransform", "SetProperty")
    ]
    assert len(camera) == 2
    segments.commands += camera  # the mesh scene's camera (its centre differs a little)
    empty = SceneCommands(list(segments.commands))
    for part in ("links", "joints"):
        empty.set_property(f"/{ROOT}/{part}", "visible", False)
    shots = {}
    for name, scene in (
        ("meshes", meshes),
        ("no_arm", no_arm),
        ("segments", segments),
        ("empty", empty),
    ):
        html = tmp_path / f"{name}.html"
        html.write_text(scene.to_html())
        shots[name] = _render(html, tmp_path / f"{name}.png", tmp_path)
    arm = _mask(shots["meshes"], shots["no_arm"])
    seg = _mask(shots["segments"], shots["empty"])
    assert seg.sum() > 300, "the segment drawing is not visible"
    assert arm.sum() > 3000, f"the arm's meshes changed only {arm.sum()} pixels"
    rows, cols = np.nonzero(seg)
    margin = 40  # [px]: the meshes are wider than the segments
    box = np.zeros_like(seg)
    box[
        max(rows.min() - margin, 0) : rows.max() + margin,
        max(cols.min() - margin, 0) : cols.max() + margin,
    ] = True
    inside = (arm & box).sum() / arm.sum()
    covered = (seg & arm).sum() / seg.sum()
    print(
        f"arm pixels {arm.sum()}, segment pixels {seg.sum()}, "
        f"arm inside the segments' box {inside:.3f}, segments covered {covered:.3f}"
    )
    assert inside > 0.95
    assert covered > 0.5


def _geometry_model(*objects):
    model = pin.GeometryModel()
    for obj in objects:
        model.addGeometryObject(obj)
    return model


def _visual(name, geometry, mesh_path="", scale=(1.0, 1.0, 1.0)):
    obj = pin.GeometryObject(name, 0, 0, pin.SE3.Identity(), geometry)
    obj.meshPath = str(mesh_path)
    obj.meshScale = np.array(scale, dtype=float)
    obj.meshColor = np.array([0.2, 0.4, 0.6, 1.0])
    return obj


def test_primitives_keep_their_sizes_and_axes():
    """Boxes, spheres, cylinders and capsules become meshcat shapes of the same size.

    The cylinder is turned from three.js's y axis onto Coal's z axis; the capsule's extent
    is its radius across and half-length + radius along z.
    """
    import coal

    from ovf_pin.viz.meshcat_meshes import visual_parts

    model = _geometry_model(
        _visual("box", coal.Box(0.1, 0.2, 0.3)),
        _visual("sphere", coal.Sphere(0.05)),
        _visual("cylinder", coal.Cylinder(0.04, 0.5)),
        _visual("capsule", coal.Capsule(0.03, 0.4)),
    )
    parts = {p.name: p.objects[0].lower() for p in visual_parts(model)}
    box = parts["box"]["geometries"][0]
    assert [box["width"], box["height"], box["depth"]] == pytest.approx([0.1, 0.2, 0.3])
    assert parts["sphere"]["geometries"][0]["radius"] == pytest.approx(0.05)
    cyl = parts["cylinder"]
    assert cyl["geometries"][0]["height"] == pytest.approx(0.5)
    matrix = np.array(cyl["object"]["matrix"]).reshape(4, 4).T  # three.js: column-major
    np.testing.assert_allclose(matrix[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)
    verts = np.frombuffer(
        parts["capsule"]["geometries"][0]["data"]["attributes"]["position"]["array"].data,
        dtype=np.float32,
    ).reshape(-1, 3)
    np.testing.assert_allclose(np.abs(verts[:, 2]).max(), 0.2 + 0.03, rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(verts[:, :2], axis=1).max(), 0.03, rtol=1e-6)


def test_obj_meshes_keep_their_material_library_and_scale(tmp_path):
    """An OBJ with an mtllib keeps that library; others get the URDF colour.

    The library's texture travels as a data URL; an OBJ without a library, or one the URDF
    colours, is drawn in the URDF colour; meshScale is in the object's own matrix.
    """
    import coal

    from ovf_pin.viz.meshcat_meshes import visual_parts

    obj_text = "mtllib part.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n"
    (tmp_path / "part.obj").write_text(obj_text)
    (tmp_path / "part.mtl").write_text("newmtl red\nKd 1 0 0\nmap_Kd skin.png\n")
    (tmp_path / "skin.png").write_bytes(b"\x89PNG fake")
    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    tri = coal.Box(1.0, 1.0, 1.0)  # the geometry Coal loaded does not matter here
    coloured = _visual("coloured", tri, tmp_path / "part.obj")
    coloured.overrideMaterial = True
    model = _geometry_model(
        _visual("own", tri, tmp_path / "part.obj", scale=(0.001, 0.002, 0.003)),
        _visual("plain", tri, tmp_path / "plain.obj"),
        coloured,
    )
    parts = {p.name: p.objects[0].lower() for p in visual_parts(model)}
    own = parts["own"]["object"]
    assert own["type"] == "_meshfile_object" and own["data"] == obj_text
    assert "Kd 1 0 0" in own["mtl_library"]
    assert own["resources"]["skin.png"].startswith("data:image/png;base64,")
    np.testing.assert_allclose(
        np.array(own["matrix"]).reshape(4, 4).T, np.diag([0.001, 0.002, 0.003, 1.0])
    )
    for name in ("plain", "coloured"):
        lowered = parts[name]
        assert lowered["geometries"][0]["type"] == "_meshfile_geometry"
        assert lowered["materials"][0]["color"] == 0x336699


def test_missing_mesh_file_is_a_clear_error(tmp_path):
    """A visual whose mesh file is missing raises ModelError naming the visual and file."""
    import coal

    from ovf_pin.errors import ModelError
    from ovf_pin.viz.meshcat_meshes import visual_parts

    for suffix in (".stl", ".dae"):
        model = _geometry_model(_visual("arm_link", coal.Box(1, 1, 1), tmp_path / f"x{suffix}"))
        with pytest.raises(ModelError, match=r"visual 'arm_link'.*x\.(stl|dae)"):
            visual_parts(model)


def test_multi_material_dae_is_split_per_instance(ur5):
    """A DAE whose meshes have several materials is split into one DAE per instance.

    Each piece keeps its node transforms, one instance_geometry and only that geometry;
    together they hold every instance once. A DAE without such meshes comes back whole.
    """
    import xml.etree.ElementTree as ET

    from ovf_pin.viz.meshcat_meshes import _dae_pieces

    folder = Path(ur5.robot.visual_model.geometryObjects[1].meshPath).parent
    text = (folder / "shoulder.dae").read_text()
    ns = "{http://www.collada.org/2005/11/COLLADASchema}"
    root = ET.fromstring(text)
    instances = [
        (node.find(f"{ns}matrix").text, inst.get("url"))
        for node in root.iter(f"{ns}node")
        for inst in node.findall(f"{ns}instance_geometry")
    ]
    pieces = _dae_pieces(text)
    assert len(pieces) == len(instances) == 2
    found = []
    for piece in pieces:
        proot = ET.fromstring(piece)
        assert proot.tag == f"{ns}COLLADA"  # the default namespace is kept
        (inst,) = list(proot.iter(f"{ns}instance_geometry"))
        (node,) = [
            n for n in proot.iter(f"{ns}node") if n.find(f"{ns}instance_geometry") is not None
        ]
        (geom,) = list(proot.iter(f"{ns}geometry"))
        assert geom.get("id") == inst.get("url")[1:]
        found.append((node.find(f"{ns}matrix").text, inst.get("url")))
    assert sorted(found) == sorted(instances)
    whole = (folder / "base.dae").read_text()
    assert _dae_pieces(whole) == [whole]
