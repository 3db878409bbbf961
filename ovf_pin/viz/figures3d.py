"""The paper's Figs. 6-11 for a spatial (free-flyer) scenario, with matplotlib's 3D axes.

* ``fig6_paths``: end-effector paths of each method among the boxes, the arm at the start.
* ``fig7_x`` .. ``fig7_z``: the end-effector coordinates over time (retimed to t_f).
* ``fig9_<joint>``: each joint angle over time.
* ``fig10_satellite``: the satellite's position and attitude (roll, pitch, yaw) over time:
  the reaction to the arm's motion at zero momentum.
* ``fig11_snapshots``: the system along the OVF (or first successful) trajectory; the system
  centre of mass stays fixed.

Figs. 4-5 (potential and vector field over the plane) have no 3D counterpart here.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import OvfPinError
from ovf_pin.obstacles import Box
from ovf_pin.planners import make_planner
from ovf_pin.planners.base import PlanResult
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import JOINT_PREFIX
from ovf_pin.viz._mpl import pyplot
from ovf_pin.viz.drawing import COLORS

__all__ = ["draw_box_3d", "make_figures_3d"]

METHOD_STYLE = {"ovf": ("#1f77b4", "-"), "apf": ("#ff7f0e", "--"), "rrt": ("#2ca02c", "-.")}

#: Box faces as corner indices into :meth:`Box.corners` (x fastest, then y, then z).
_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def draw_box_3d(ax: Any, box: Box, **style: Any) -> None:
    """Draw a 3D box as six translucent faces."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    corners = box.corners()
    # Order the corners as (x, y, z) bits of the box frame so the faces index them.
    local = (corners - box.center) @ box.rotation
    bits = (local > 0).astype(int)
    order = np.argsort(bits[:, 0] + 2 * bits[:, 1] + 4 * bits[:, 2])
    c = corners[order]
    faces = [[c[i] for i in face] for face in _FACES]
    ax.add_collection3d(Poly3DCollection(faces, **style))


def _satellite_box(scenario: Scenario, q: np.ndarray) -> Box | None:
    robot = scenario.robot
    sat = getattr(robot, "satellite", None)
    if sat is None:
        return None
    return Box.spatial(q[:3], sat.size, robot.base_rotation(q))


def _appendage_boxes(scenario: Scenario, q: np.ndarray) -> list[Box]:
    """The satellite's appendages in the world frame at configuration q."""
    robot = scenario.robot
    rot, pos = robot.base_rotation(q), np.asarray(q[:3], dtype=float)
    return [
        Box.spatial(rot @ b.center + pos, b.size, rot @ b.rotation, b.name)
        for b in robot.satellite.appendages
    ]


def _scene(ax: Any, scenario: Scenario, q: np.ndarray, alpha: float = 1.0) -> None:
    for box, big in zip(scenario.obstacles, scenario.enlarged_obstacles, strict=True):
        draw_box_3d(ax, big, facecolor=COLORS["safe_zone"], alpha=0.08, edgecolor="none")
        draw_box_3d(ax, box, facecolor=COLORS["obstacle"], alpha=0.5, edgecolor="k", lw=0.3)
    sat = _satellite_box(scenario, q)
    if sat is not None:
        draw_box_3d(
            ax, sat, facecolor=COLORS["satellite"], alpha=0.15 * alpha, edgecolor="k", lw=0.3
        )
        for box in _appendage_boxes(scenario, q):
            draw_box_3d(
                ax, box, facecolor=COLORS["satellite"], alpha=0.5 * alpha, edgecolor="k", lw=0.3
            )
    pts = scenario.robot.points(q)
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=COLORS["arm"], lw=2, ms=2, alpha=alpha)


def _limits(ax: Any, points: np.ndarray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) + 0.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _plan(scenario: Scenario, target: np.ndarray, methods: Sequence[str], vertices: int | None):
    results: dict[str, PlanResult] = {}
    skipped: dict[str, str] = {}
    for m in methods:
        overrides = {"vertices": vertices} if m == "rrt" and vertices else {}
        try:
            results[m] = make_planner(m, scenario, **overrides).plan(target)
        except OvfPinError as exc:  # e.g. a planner that does not handle this scenario
            skipped[m] = str(exc)
    return results, skipped


def make_figures_3d(
    scenario: Scenario,
    out_dir: str | Path,
    target: np.ndarray,
    fmt: str = "png",
    rrt_vertices: int | None = None,
    methods: Sequence[str] = ("ovf", "apf", "rrt"),
    t_f: float = 20.0,
) -> list[Path]:
    """Write the 3D figures for ``scenario`` into ``out_dir``; return the files.

    Args:
        scenario: A free-flyer scenario.
        out_dir: Output directory (created).
        target: P_T (3,) [m], world frame.
        fmt: "png", "svg" or "pdf".
        rrt_vertices: Tree size for RRT.
        methods: Planners to draw; one that rejects the scenario is left out, with its reason
            in the figure's title.
        t_f: Time of motion the trajectories are retimed to [s].
    """
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results, skipped = _plan(scenario, np.asarray(target, float), methods, rrt_vertices)
    written: list[Path] = []

    def save(fig: Any, stem: str) -> None:
        fig.tight_layout()
        path = out / f"{stem}.{fmt}"
        fig.savefig(path, dpi=150)
        plt.close(fig)
        written.append(path)

    q0 = scenario.initial.q
    fig = plt.figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    _scene(ax, scenario, q0)
    cloud = [scenario.robot.points(q0), np.atleast_2d(target)]
    for method, result in results.items():
        if result.trajectory is None:
            continue
        color, ls = METHOD_STYLE.get(method, ("k", "-"))
        ee = result.trajectory.ee
        cloud.append(ee)
        ax.plot(
            ee[:, 0],
            ee[:, 1],
            ee[:, 2],
            ls,
            color=color,
            lw=1.4,
            label=f"{method.upper()} ({result.status.value})",
        )
    ax.plot(*np.asarray(target), "*", color=COLORS["target"], ms=11, label="target")
    cloud += [b.corners() for b in scenario.obstacles]
    _limits(ax, np.vstack(cloud))
    ax.legend(fontsize=7, loc="upper left")
    title = "end-effector paths"
    if skipped:
        title += " (not run: " + ", ".join(skipped) + ")"
    ax.set_title(title, fontsize=9)
    save(fig, "fig6_paths")

    retimed = {
        m: r.trajectory.time_scaled(t_f) for m, r in results.items() if r.trajectory is not None
    }
    columns = [
        ("fig7_x", "ee_x", "x of P_ee [m]"),
        ("fig7_y", "ee_y", "y of P_ee [m]"),
        ("fig7_z", "ee_z", "z of P_ee [m]"),
    ]
    columns += [
        (f"fig9_{name}", JOINT_PREFIX + name, f"θ{k + 1} ({name}) [rad]")
        for k, name in enumerate(scenario.robot.joint_names)
    ]
    for stem, column, label in columns:
        fig, ax = plt.subplots(figsize=(6.5, 3.5))
        for method, traj in retimed.items():
            values = dict(zip(traj.columns(), traj.table().T, strict=True))[column]
            color, ls = METHOD_STYLE.get(method, ("k", "-"))
            ax.plot(traj.t, values, ls, color=color, lw=1.4, label=method.upper())
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        save(fig, stem)

    chosen = next(
        (m for m in ("ovf", "rrt", "apf") if m in results and results[m].success),
        next((m for m in retimed), None),
    )
    if chosen is None:
        return written
    traj = retimed[chosen]
    robot = scenario.robot
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 5.0), sharex=True)
    pos = traj.q[:, :3]
    rpy = np.array([pin.rpy.matrixToRpy(robot.base_rotation(q)) for q in traj.q])
    for k, name in enumerate("xyz"):
        axes[0].plot(traj.t, pos[:, k] - pos[0, k], label=f"{name} - {name}(0)")
        axes[1].plot(traj.t, rpy[:, k], label=("roll", "pitch", "yaw")[k])
    axes[0].set_ylabel("satellite position [m]")
    axes[1].set_ylabel("satellite attitude [rad]")
    axes[1].set_xlabel("t [s]")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    axes[0].set_title(f"satellite reaction along the {chosen.upper()} trajectory", fontsize=9)
    save(fig, "fig10_satellite")

    fig = plt.figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(traj) - 1, 5).round().astype(int)
    for k, i in enumerate(idx):
        _scene(ax, scenario, traj.q[i], alpha=0.25 + 0.75 * k / 4)
    com = np.array([robot.center_of_mass(q) for q in traj.q])
    ax.plot(
        traj.ee[:, 0],
        traj.ee[:, 1],
        traj.ee[:, 2],
        "-",
        color=COLORS["target"],
        lw=0.8,
        label="end-effector path",
    )
    ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], "-k", lw=1.0, label="satellite frame path")
    ax.plot(com[:, 0], com[:, 1], com[:, 2], "x", color="#2ca02c", ms=5, label="system CoM")
    _limits(ax, np.vstack([traj.ee, pos, *(b.corners() for b in scenario.obstacles)]))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{chosen.upper()} trajectory, 5 snapshots", fontsize=9)
    save(fig, "fig11_snapshots")
    return written
