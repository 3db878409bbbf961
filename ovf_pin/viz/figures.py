"""The paper's figures for a scenario (Rybus 2022, Figs. 4-11), with matplotlib.

* Fig. 4: the FIRAS potential of the obstacles, Σ_i U_i (eq. 25), truncated above 5.
* Fig. 5: the obstacle vector field for a γ set: the direction of Σ_i (F_R)_i (eqs. 27-31)
  at each point of the plane taken as the arm's closest point and as the end effector.
* Fig. 6: end-effector paths of OVF, APF and RRT on the XY plane.
* Figs. 7-10: x, y of the end effector and the joint angles over time (retimed to t_f).
* Fig. 11: snapshots of the system along the OVF trajectory, the satellite moving and
  turning, the system centre of mass fixed.

The map of Fig. 12 comes with ``ovf-pin map``. Figures are PNG by default, SVG or PDF on request.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin._atomic import atomic_path
from ovf_pin.planners import make_planner
from ovf_pin.planners.base import PlanResult
from ovf_pin.planners.ovf import (
    OVFOptions,
    firas,
    gamma_set,
    perpendicular,
    repulsive_direction,
    repulsive_gain,
)
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import JOINT_PREFIX
from ovf_pin.viz._mpl import pyplot
from ovf_pin.viz.drawing import COLORS, draw_obstacles, draw_system

__all__ = ["PlannedPaths", "make_figures", "plan_all"]

METHOD_STYLE = {"ovf": ("#1f77b4", "-"), "apf": ("#ff7f0e", "--"), "rrt": ("#2ca02c", "-.")}


@dataclass
class PlannedPaths:
    """The plans drawn in Figs. 6-11: one result per method (or ``None`` if not run)."""

    target: np.ndarray
    results: dict[str, PlanResult]
    t_f: float


def plan_all(
    scenario: Scenario,
    target: np.ndarray,
    methods: Sequence[str] = ("ovf", "apf", "rrt"),
    rrt_vertices: int | None = None,
) -> PlannedPaths:
    """Plan with each method (RRT with ``rrt_vertices`` if given)."""
    results = {}
    for m in methods:
        overrides = {"vertices": rrt_vertices} if m == "rrt" and rrt_vertices is not None else {}
        results[m] = make_planner(m, scenario, **overrides).plan(target)
    return PlannedPaths(np.asarray(target, float), results, OVFOptions().t_f)


def _area(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    if scenario.grid is not None:
        return scenario.grid.lower - 0.1, scenario.grid.upper + 0.1
    pts = np.array([b.center for b in scenario.obstacles] or [[1.0, 0.0]])
    return pts.min(axis=0) - 0.4, pts.max(axis=0) + 0.4


def _frame(ax: Any, scenario: Scenario, lo: np.ndarray, hi: np.ndarray) -> None:
    draw_obstacles(ax, scenario)
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def fig_potential(ax: Any, scenario: Scenario, cap: float = 5.0, n: int = 200) -> None:
    """Fig. 4: Σ_i U_i (FIRAS, eq. 25) around the enlarged obstacles, truncated at ``cap``."""
    o = OVFOptions.from_mapping(scenario.options_for("ovf"))
    lo, hi = _area(scenario)
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    field = np.zeros((n, n))
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            total = 0.0
            for box in scenario.enlarged_obstacles:
                d, _ = box.distance_to(np.array([x, y]))
                total += firas(d, o.g_P, o.d_0) if d > 0.0 else cap
            field[j, i] = min(total, cap)
    mesh = ax.pcolormesh(xs, ys, field, shading="auto", cmap="viridis", vmin=0.0, vmax=cap)
    ax.figure.colorbar(mesh, ax=ax, label="U (truncated above 5)")
    _frame(ax, scenario, lo, hi)
    ax.set_title("Fig. 4: FIRAS potential of the obstacles", fontsize=9)


def fig_vector_field(
    ax: Any, scenario: Scenario, gammas: Sequence[int], target: np.ndarray, n: int = 28
) -> None:
    """Fig. 5: direction of Σ_i (F_R)_i (eqs. 27-31) for a γ set, on a grid of points."""
    o = OVFOptions.from_mapping(scenario.options_for("ovf"))
    lo, hi = _area(scenario)
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    px, py, ux, uy = [], [], [], []
    for y in ys:
        for x in xs:
            p = np.array([x, y])
            dist = float(np.linalg.norm(target - p))
            fx = fy = 0.0
            inside = False
            for box, gamma in zip(scenario.enlarged_obstacles, gammas, strict=True):
                d, p_d = box.distance_to(p)
                if d <= 0.0:
                    inside = True
                    break
                u = firas(d, o.g_P, o.d_0)
                eta = tuple((p - p_d) / d)
                blocks = box.intersects_segment(p, target)
                vx, vy = repulsive_direction(
                    eta, perpendicular(eta, gamma), d, blocks, o.g_h, o.g_w, o.d_v
                )
                scale = repulsive_gain(dist, o.g_R1, o.g_R2, o.g_R3) * u
                fx += scale * vx
                fy += scale * vy
            norm = math.hypot(fx, fy)
            if inside or norm == 0.0:
                continue
            px.append(x)
            py.append(y)
            ux.append(fx / norm)
            uy.append(fy / norm)
    ax.quiver(
        px,
        py,
        ux,
        uy,
        angles="xy",
        scale_units="xy",
        scale=1.0 / (0.8 * (xs[1] - xs[0])),
        width=0.002,
        color="#333333",
    )
    ax.plot(*target, "*", color=COLORS["target"], ms=10, label="target")
    _frame(ax, scenario, lo, hi)
    ax.set_title(f"Fig. 5: obstacle vector field, γ = {tuple(gammas)}", fontsize=9)


def _label(method: str, result: PlanResult) -> str:
    return f"{method.upper()} ({result.status.value})"


def fig_paths(ax: Any, scenario: Scenario, paths: PlannedPaths) -> None:
    """Fig. 6: end-effector paths on the XY plane."""
    lo, hi = _area(scenario)
    draw_system(ax, scenario, scenario.initial.q, alpha=0.5)
    for method, result in paths.results.items():
        if result.trajectory is None:
            continue
        color, ls = METHOD_STYLE.get(method, ("k", "-"))
        ee = result.trajectory.ee
        ax.plot(ee[:, 0], ee[:, 1], ls, color=color, lw=1.4, label=_label(method, result))
    ax.plot(*paths.target, "*", color=COLORS["target"], ms=11, label="target")
    _frame(ax, scenario, np.minimum(lo, [0.3, lo[1]]), hi)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("Fig. 6: end-effector paths", fontsize=9)


def fig_time(ax: Any, paths: PlannedPaths, column: str, label: str) -> None:
    """Figs. 7-10: one quantity over time for each method, trajectories retimed to t_f.

    ``column`` is a name of :meth:`Trajectory.columns` (a joint: ``joint:<name>``).
    """
    for method, result in paths.results.items():
        if result.trajectory is None:
            continue
        traj = result.trajectory.time_scaled(paths.t_f)
        values = dict(zip(traj.columns(), traj.table().T, strict=True))[column]
        color, ls = METHOD_STYLE.get(method, ("k", "-"))
        ax.plot(traj.t, values, ls, color=color, lw=1.4, label=_label(method, result))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def fig_attitude(ax: Any, paths: PlannedPaths) -> None:
    """The satellite's rotation from its start [deg] over time, for each method."""
    for method, result in paths.results.items():
        if result.trajectory is None:
            continue
        traj = result.trajectory
        t = traj.t * (paths.t_f / traj.duration) if traj.duration > 0 else traj.t
        color, ls = METHOD_STYLE.get(method, ("k", "-"))
        label = _label(method, result)
        ax.plot(t, np.degrees(traj.attitude_change()), ls, color=color, lw=1.4, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("satellite rotation from its start [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def fig_snapshots(ax: Any, scenario: Scenario, result: PlanResult, count: int = 6) -> None:
    """Fig. 11: the system along the OVF trajectory; the satellite moves, the CoM does not."""
    robot = scenario.robot
    traj = result.trajectory
    idx = np.linspace(0, len(traj) - 1, count).round().astype(int)
    for k, i in enumerate(idx):
        draw_system(ax, scenario, traj.q[i], alpha=0.25 + 0.75 * k / max(count - 1, 1))
    base = np.array([robot.split(q)[0][:2] for q in traj.q])
    com = np.array([robot.center_of_mass(q)[:2] for q in traj.q])
    ax.plot(base[:, 0], base[:, 1], "-", color="k", lw=1.0, label="satellite CoM path")
    ax.plot(com[:, 0], com[:, 1], "x", color="#2ca02c", ms=6, label="system CoM (fixed)")
    ax.plot(
        traj.ee[:, 0], traj.ee[:, 1], "-", color=COLORS["target"], lw=0.8, label="end-effector path"
    )
    lo, hi = _area(scenario)
    _frame(ax, scenario, np.array([-0.35, lo[1]]), hi)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"Fig. 11: OVF trajectory ({result.status.value}), {count} snapshots", fontsize=9)


def make_figures(
    scenario: Scenario,
    out_dir: str | Path,
    target: np.ndarray | None = None,
    fmt: str = "png",
    rrt_vertices: int | None = None,
    methods: Sequence[str] = ("ovf", "apf", "rrt"),
) -> list[Path]:
    """Write Figs. 4-11 for a planar scenario into ``out_dir``; return the files.

    A spatial scenario gets the 3D counterparts of Figs. 6-11
    (:func:`ovf_pin.viz.figures3d.make_figures_3d`).

    Args:
        scenario: A planar scenario.
        out_dir: Output directory (created).
        target: P_T [m]; the scenario's default if omitted.
        fmt: "png", "svg" or "pdf".
        rrt_vertices: Tree size for the RRT plan (default: the planner's, 100 000).
        methods: Planners whose paths are drawn.
    """
    from ovf_pin.errors import OvfPinError

    if fmt not in ("png", "svg", "pdf"):
        raise OvfPinError(f"figure format must be png, svg or pdf, got {fmt!r}")
    if target is None:
        if scenario.default_target is None:
            raise OvfPinError(f"scenario {scenario.name!r} has no default target; give one")
        target = scenario.default_target
    target = np.asarray(target, dtype=float)
    if scenario.robot.dim != 2:
        from ovf_pin.viz.figures3d import make_figures_3d

        return make_figures_3d(scenario, out_dir, target, fmt, rrt_vertices, methods)
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = plan_all(scenario, target, methods, rrt_vertices)
    written: list[Path] = []

    def save(fig: Any, stem: str) -> None:
        fig.tight_layout()
        path = out / f"{stem}.{fmt}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=150, format=fmt)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    fig_potential(ax, scenario)
    save(fig, "fig4_potential")

    ovf = paths.results.get("ovf")
    gamma = ovf.extras.get("gamma") if ovf is not None else None
    gamma = tuple(gamma) if gamma else gamma_set(1, len(scenario.field_obstacles))
    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    fig_vector_field(ax, scenario, gamma, target)
    save(fig, "fig5_vector_field")

    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    fig_paths(ax, scenario, paths)
    save(fig, "fig6_paths")

    for stem, column, label in (
        ("fig7_x", "ee_x", "x of P_ee [m]"),
        ("fig8_y", "ee_y", "y of P_ee [m]"),
    ):
        fig, ax = plt.subplots(figsize=(6.5, 3.5))
        fig_time(ax, paths, column, label)
        ax.set_title(f"{stem.split('_')[0].replace('fig', 'Fig. ')}: {label}", fontsize=9)
        save(fig, stem)
    for k, name in enumerate(scenario.robot.joint_names):
        fig, ax = plt.subplots(figsize=(6.5, 3.5))
        fig_time(ax, paths, JOINT_PREFIX + name, f"θ{k + 1} ({name}) [rad]")
        ax.set_title(f"Fig. {9 + k}: joint {k + 1}", fontsize=9)
        save(fig, f"fig{9 + k}_{name}")

    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    fig_attitude(ax, paths)
    ax.set_title("The satellite's attitude change", fontsize=9)
    save(fig, "satellite_attitude")

    if ovf is not None and ovf.trajectory is not None:
        fig, ax = plt.subplots(figsize=(7.0, 5.0))
        fig_snapshots(ax, scenario, ovf)
        save(fig, "fig11_snapshots")
    return written
