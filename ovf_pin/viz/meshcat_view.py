"""The browser view: a meshcat scene of a scenario and an animated trajectory.

The scene (satellite body, links, joints, real obstacles, translucent safe zones, target,
end-effector trace, satellite CoM trace, the fixed system CoM) is built once as a list of
meshcat commands. :func:`show` sends it to a live meshcat server and returns its URL;
:func:`export_html` packs it into one self-contained HTML file (meshcat's JavaScript inlined,
the scene as base64 data), which opens offline in any browser and plays the animation with
meshcat's animation controls.

meshcat 0.3.2 quirk: Pinocchio's ``setCameraPosition`` fails with it; the camera is set
through the viewer path ``/Cameras/default/rotated/<object>``.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin._atomic import write_text_atomic
from ovf_pin.errors import ConfigurationError, MissingDependencyError, ModelError
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import Trajectory
from ovf_pin.viz.drawing import satellite_size

__all__ = ["SceneCommands", "build_scene", "export_html", "show"]

ROOT = "ovf_pin"
#: Visual sizes [m].
PLANAR_THICKNESS = 0.05
LINK_RADIUS = 0.012
#: Group of the robot's visual meshes in the scene.
VISUALS = "visuals"


def _meshcat() -> tuple[Any, Any, Any, Any]:
    try:
        import meshcat
        import meshcat.animation as anim
        import meshcat.commands as cmd
        import meshcat.geometry as geom
    except ImportError:
        raise MissingDependencyError("the viewer needs meshcat: pip install meshcat") from None
    return meshcat, geom, cmd, anim


@dataclass
class SceneCommands:
    """meshcat commands in the order they are to be applied."""

    commands: list[Any] = field(default_factory=list)

    def _path(self, path: str) -> Any:
        from meshcat.path import Path as McPath

        return McPath(tuple(p for p in path.split("/") if p))

    def set_object(self, path: str, geometry: Any, material: Any = None) -> None:
        """Add an object at ``path``."""
        _, _, cmd, _ = _meshcat()
        self.commands.append(cmd.SetObject(geometry, material, self._path(path)))

    def set_transform(self, path: str, matrix: np.ndarray) -> None:
        """Place ``path`` with a 4 x 4 homogeneous matrix (world frame)."""
        _, _, cmd, _ = _meshcat()
        self.commands.append(cmd.SetTransform(np.asarray(matrix, float), self._path(path)))

    def set_property(self, path: str, key: str, value: Any) -> None:
        """Set a property (e.g. ``visible``, ``position``) of ``path``."""
        _, _, cmd, _ = _meshcat()
        self.commands.append(cmd.SetProperty(key, value, self._path(path)))

    def set_animation(self, animation: Any, play: bool = True, repetitions: int = 1) -> None:
        """Attach an animation (played with the viewer's animation controls)."""
        _, _, cmd, _ = _meshcat()
        self.commands.append(cmd.SetAnimation(animation, play=play, repetitions=repetitions))

    def packed(self) -> list[bytes]:
        """The commands as meshcat's msgpack blobs."""
        import umsgpack

        return [umsgpack.packb(c.lower()) for c in self.commands]

    def to_html(self, title: str = "ovf_pin") -> str:
        """A self-contained HTML page: meshcat's JavaScript inlined, no network access needed."""
        meshcat, _, _, _ = _meshcat()
        js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
            encoding="utf-8"
        )
        blobs = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in self.packed())
        # Commands are decoded from base64 in order (no fetch(): works from file:// too).
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var ovfPinCommands = [
{blobs}
];
for (var i = 0; i < ovfPinCommands.length; i++) {{
  var raw = atob(ovfPinCommands[i]);
  var bytes = new Uint8Array(raw.length);
  for (var k = 0; k < raw.length; k++) {{ bytes[k] = raw.charCodeAt(k); }}
  viewer.handle_command_bytearray(bytes);
}}
window.ovfPinReady = true;
</script>
</body>
</html>
"""

    def send(self, visualizer: Any) -> None:
        """Apply every command to a live ``meshcat.Visualizer``."""
        for c in self.commands:
            visualizer.window.send(c)


# ---------------------------------------------------------------------- geometry helpers
def _pose(position: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = position
    if rotation is not None:
        t[:3, :3] = rotation
    return t


def _to3(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, float)
    return np.array([p[0], p[1], 0.0]) if p.shape[0] == 2 else p


def _link_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A meshcat cylinder (axis y, centred) spanning a -> b (3-vectors)."""
    d = b - a
    length = float(np.linalg.norm(d))
    rot = np.eye(3)
    if length > 1e-12:
        y = d / length
        helper = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x = np.cross(y, helper)
        x /= np.linalg.norm(x)
        z = np.cross(x, y)
        rot = np.column_stack([x, y, z])
    return _pose(0.5 * (a + b), rot)


def _box_geometry(
    geom: Any, box: Any, thickness: float = PLANAR_THICKNESS
) -> tuple[Any, np.ndarray]:
    if box.dim == 2:
        size = [box.size[0], box.size[1], thickness]
        rot = np.eye(3)
        rot[:2, :2] = box.rotation
        return geom.Box(size), _pose(_to3(box.center), rot)
    return geom.Box(list(box.size)), _pose(box.center, box.rotation)


#: Most animation frames in a scene: a long t_f lowers the frame rate instead (30 fps for 10 s
#: is 301 frames; a 1e9 s trajectory at 30 fps would need 3e10 frames, hundreds of GiB).
MAX_FRAMES = 6000


def _frames(traj: Trajectory, fps: float) -> tuple[list[int], float]:
    """Indices of the trajectory states shown at each animation frame (nearest in time).

    Returns:
        (indices, frame rate [1/s]): ``fps`` unless the animation would need more than
        :data:`MAX_FRAMES` frames; then MAX_FRAMES frames over t_f, at a lower rate.
    """
    wanted = traj.duration * float(fps) + 1.0  # float: no overflow for a huge t_f
    n_frames = int(min(max(2.0, round(wanted)), MAX_FRAMES))
    rate = float(fps) if wanted <= MAX_FRAMES else (n_frames - 1) / traj.duration
    times = np.linspace(0.0, traj.duration, n_frames)
    idx = np.searchsorted(traj.t, times).clip(0, len(traj) - 1)
    return idx.tolist(), rate


# ---------------------------------------------------------------------- the scene
def build_scene(
    scenario: Scenario,
    trajectory: Trajectory | None = None,
    target: np.ndarray | None = None,
    fps: int = 30,
    robot_style: str = "auto",
) -> SceneCommands:
    """The meshcat scene of a scenario, animated along ``trajectory`` if given.

    Args:
        scenario: Robot, obstacles and safe zones; the initial state is shown without a
            trajectory.
        trajectory: A trajectory of this scenario's robot (retime it first: one animation
            second per trajectory second).
        target: P_T (dim,) [m] drawn as a red sphere.
        fps: Animation frame rate [1/s].
        robot_style: ``"meshes"`` (the URDF's visual geometry, embedded), ``"segments"``
            (links as cylinders between the joints) or ``"auto"`` (meshes when the robot
            has a visual model, e.g. a mounted arm, else segments).

    Raises:
        ModelError: ``robot_style="meshes"`` for a robot without a visual model, or a mesh
            file that cannot be read.
    """
    _, geom, _, anim_mod = _meshcat()
    robot = scenario.robot
    if trajectory is not None:
        trajectory.check_robot(robot)
    sc = SceneCommands()
    grey = geom.MeshLambertMaterial(color=0x8C8C8C)
    dark = geom.MeshLambertMaterial(color=0x3A3A3A)
    zone = geom.MeshLambertMaterial(color=0xF0A030, opacity=0.3, transparent=True)
    arm = geom.MeshLambertMaterial(color=0x1F77B4)
    joint = geom.MeshLambertMaterial(color=0x0B3C5D)
    for i, (box, big) in enumerate(
        zip(scenario.obstacles, scenario.enlarged_obstacles, strict=True)
    ):
        g, t = _box_geometry(geom, box)
        sc.set_object(f"/{ROOT}/obstacles/{i}", g, dark)
        sc.set_transform(f"/{ROOT}/obstacles/{i}", t)
        g, t = _box_geometry(geom, big, 0.6 * PLANAR_THICKNESS)  # thinner: no z-fighting
        sc.set_object(f"/{ROOT}/safe_zones/{i}", g, zone)
        sc.set_transform(f"/{ROOT}/safe_zones/{i}", t)
    sc.set_object(f"/{ROOT}/satellite", geom.Box(satellite_size(robot).tolist()), grey)
    satellite = getattr(robot, "satellite", None)
    panel = geom.MeshLambertMaterial(color=0x2B4C7E)
    for k, box in enumerate(satellite.appendages if satellite is not None else ()):
        # A child of the satellite node: its transform (satellite frame) moves with it.
        g, t = _box_geometry(geom, box)
        sc.set_object(f"/{ROOT}/satellite/appendages/{k}", g, panel)
        sc.set_transform(f"/{ROOT}/satellite/appendages/{k}", t)
    parts = _visual_parts(robot, robot_style)
    if parts is not None:
        for part in parts:
            node = f"/{ROOT}/{VISUALS}/{part.name}"
            for i, obj in enumerate(part.objects):
                sc.set_object(node if len(part.objects) == 1 else f"{node}/{i}", obj)
    for k, length in enumerate(robot.link_lengths if parts is None else ()):
        sc.set_object(
            f"/{ROOT}/links/{k}", geom.Cylinder(max(float(length), 1e-3), LINK_RADIUS), arm
        )
        sc.set_object(f"/{ROOT}/joints/{k}", geom.Sphere(1.6 * LINK_RADIUS), joint)
    sc.set_object(f"/{ROOT}/end_effector", geom.Sphere(1.4 * LINK_RADIUS), joint)
    if target is not None:
        sc.set_object(
            f"/{ROOT}/target", geom.Sphere(0.012), geom.MeshLambertMaterial(color=0xD62728)
        )
        sc.set_transform(f"/{ROOT}/target", _pose(_to3(target)))
    com = robot.center_of_mass(scenario.initial.q)
    sc.set_object(
        f"/{ROOT}/system_com", geom.Sphere(0.01), geom.MeshLambertMaterial(color=0x2CA02C)
    )
    sc.set_transform(f"/{ROOT}/system_com", _pose(com))

    states = [scenario.initial.q] if trajectory is None else list(trajectory.q)
    place = _placements(scenario, states)
    if parts is not None:
        place = _mesh_placements(robot, parts, states, place)
    if trajectory is not None:
        ee = np.array([_to3(p) for p in trajectory.ee]).T
        sat = np.array([_to3(robot.split(q)[0][: robot.dim]) for q in trajectory.q]).T
        sc.set_object(
            f"/{ROOT}/ee_trace",
            geom.Line(geom.PointsGeometry(ee), geom.LineBasicMaterial(color=0xD62728)),
        )
        sc.set_object(
            f"/{ROOT}/satellite_com_trace",
            geom.Line(geom.PointsGeometry(sat), geom.LineBasicMaterial(color=0x555555)),
        )
    for path, matrices in place.items():
        sc.set_transform(path, matrices[0])
    if trajectory is not None and len(trajectory) > 1:
        frames, rate = _frames(trajectory, fps)
        animation = anim_mod.Animation(default_framerate=rate)
        for frame, i in enumerate(frames):
            for path, matrices in place.items():
                frame_vis = anim_mod.AnimationFrameVisualizer(animation, sc._path(path), frame)
                frame_vis.set_transform(matrices[i])
        sc.set_animation(animation, play=True, repetitions=1)
    _camera(sc, scenario, place)
    return sc


def _visual_parts(robot: Any, robot_style: str) -> list[Any] | None:
    """The robot's visual parts for ``robot_style``, or None to draw segments."""
    styles = ("auto", "meshes", "segments")
    if robot_style not in styles:
        raise ConfigurationError(f"robot_style must be one of {styles}, got {robot_style!r}")
    if robot_style == "segments":
        return None
    visual_model = robot.visual_model
    if visual_model is None:
        if robot_style == "meshes":
            raise ModelError(
                f"{robot.urdf_path}: this robot has no visual model to draw as meshes "
                "(a URDF-root robot); use robot_style='segments' (or 'auto')"
            )
        return None
    from ovf_pin.viz.meshcat_meshes import visual_parts

    return visual_parts(visual_model)


def _mesh_placements(
    robot: Any, parts: list[Any], states: list[np.ndarray], place: dict[str, list[np.ndarray]]
) -> dict[str, list[np.ndarray]]:
    """``place`` with the link segments replaced by the visual parts' world poses."""
    from ovf_pin.viz.meshcat_meshes import visual_placements

    out = {
        path: mats
        for path, mats in place.items()
        if not path.startswith((f"/{ROOT}/links/", f"/{ROOT}/joints/"))
    }
    poses = visual_placements(robot.model, robot.visual_model, parts, states)
    for part, mats in zip(parts, poses, strict=True):
        out[f"/{ROOT}/{VISUALS}/{part.name}"] = mats
    return out


def _placements(scenario: Scenario, states: list[np.ndarray]) -> dict[str, list[np.ndarray]]:
    """World transforms of the moving parts, per state."""
    robot = scenario.robot
    n = robot.n_joints
    out: dict[str, list[np.ndarray]] = {f"/{ROOT}/satellite": []}
    for k in range(n):
        out[f"/{ROOT}/links/{k}"] = []
        out[f"/{ROOT}/joints/{k}"] = []
    out[f"/{ROOT}/end_effector"] = []
    for q in states:
        pose, _ = robot.split(q)
        rot = robot.base_rotation(q)
        base_pos = _to3(pose[: robot.dim]) if robot.dim == 2 else pose[:3]
        out[f"/{ROOT}/satellite"].append(_pose(base_pos, rot))
        pts = [_to3(p) for p in robot.points(q)]
        for k in range(n):
            out[f"/{ROOT}/links/{k}"].append(_link_transform(pts[k], pts[k + 1]))
            out[f"/{ROOT}/joints/{k}"].append(_pose(pts[k]))
        out[f"/{ROOT}/end_effector"].append(_pose(pts[-1]))
    return out


def _camera(sc: SceneCommands, scenario: Scenario, place: dict[str, list[np.ndarray]]) -> None:
    """Look at the scene from above (planar) or from an oblique view (3D).

    meshcat's orbit controls always aim at the world origin, whatever the transform of
    ``/Cameras/default``; so the ``/ovf_pin`` subtree is shifted to put the middle of the
    scene at the origin (the shift is the transform of ``/ovf_pin``; positions inside it
    are world coordinates).
    """
    pts = [m[:3, 3] for mats in place.values() for m in mats[:1]]
    pts += [_to3(b.center) for b in scenario.obstacles]
    pts_arr = np.array(pts)
    center = 0.5 * (pts_arr.min(axis=0) + pts_arr.max(axis=0))
    span = float(np.max(np.ptp(pts_arr, axis=0))) + 0.5
    sc.set_transform(f"/{ROOT}", _pose(-center))
    # The camera frame is three.js's (y up = world z): (0, h, e) looks down from above the
    # origin, tilted a little towards -y so that world x points right and y up on screen.
    if scenario.robot.dim == 2:
        position = [0.0, 0.75 * span, 0.05 * span]
    else:
        position = [0.8 * span, 0.8 * span, 0.8 * span]
    sc.set_property("/Cameras/default/rotated/<object>", "position", position)
    sc.set_property("/Grid", "visible", scenario.robot.dim == 3)
    sc.set_property("/Axes", "visible", False)


def export_html(
    scenario: Scenario,
    path: str | Path,
    trajectory: Trajectory | None = None,
    target: np.ndarray | None = None,
    fps: int = 30,
    robot_style: str = "auto",
) -> Path:
    """Write the scene as one self-contained HTML file that plays the animation offline.

    Arguments as :func:`build_scene`; mesh files are embedded in the page.
    """
    path = Path(path)
    scene = build_scene(scenario, trajectory, target, fps, robot_style)
    write_text_atomic(path, scene.to_html(title=f"ovf_pin: {scenario.name}"))
    return path


def show(
    scenario: Scenario,
    trajectory: Trajectory | None = None,
    target: np.ndarray | None = None,
    fps: int = 30,
    zmq_url: str | None = None,
    robot_style: str = "auto",
) -> tuple[Any, str]:
    """Send the scene to a meshcat server (started here unless ``zmq_url``); return its URL.

    Arguments as :func:`build_scene`.
    """
    meshcat, _, _, _ = _meshcat()
    scene = build_scene(scenario, trajectory, target, fps, robot_style)  # errors before a server
    vis = meshcat.Visualizer(zmq_url=zmq_url)
    vis.delete()
    scene.send(vis)
    return vis, vis.url()
