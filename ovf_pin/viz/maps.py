"""Effectiveness maps in the style of Fig. 12: solved, failed by status, inside obstacles."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ovf_pin._atomic import atomic_path
from ovf_pin.scenario import Scenario
from ovf_pin.viz._mpl import pyplot
from ovf_pin.viz.drawing import draw_obstacles, draw_system

__all__ = ["STATUS_STYLE", "box_section", "draw_map", "plot_map", "plot_map_slices"]

#: Marker colour and label of each status.
STATUS_STYLE = {
    "success": ("#2ca02c", "solved"),
    "collision": ("#d62728", "collision"),
    "joint_limit": ("#ff7f0e", "joint limit"),
    "max_steps": ("#9467bd", "max steps"),
    "local_minimum": ("#e377c2", "local minimum"),
    "diverged": ("#8c564b", "diverged"),
    "no_vertex": ("#bcbd22", "no vertex near"),
    "unreachable": ("#17becf", "out of reach"),
    "target_in_obstacle": ("#c7c7c7", "in obstacle / safe zone"),
}


def _grid_shape(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The x and y axes if ``points`` is a full grid with x varying fastest, else None."""
    xs, ys = np.unique(points[:, 0]), np.unique(points[:, 1])
    if len(xs) * len(ys) != len(points):
        return None
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return (xs, ys) if np.allclose(grid, points) else None


def _edges(axis: np.ndarray) -> np.ndarray:
    if len(axis) == 1:
        return np.array([axis[0] - 0.025, axis[0] + 0.025])
    mid = 0.5 * (axis[1:] + axis[:-1])
    return np.concatenate([[2 * axis[0] - mid[0]], mid, [2 * axis[-1] - mid[-1]]])


def draw_map(
    ax: Any,
    scenario: Scenario,
    points: np.ndarray,
    statuses: Sequence[str],
    *,
    legend: bool = True,
    title: str | None = None,
    show_satellite: bool = True,
) -> list[Any]:
    """Draw one map into ``ax``; return legend handles (one per status present)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    statuses = np.asarray(statuses)
    names = list(STATUS_STYLE)
    codes = np.array([names.index(st) if st in STATUS_STYLE else -1 for st in statuses])
    cmap = ListedColormap([c for c, _ in STATUS_STYLE.values()])
    axes = _grid_shape(points)
    if axes is not None:
        xs, ys = axes
        values = np.ma.masked_less(codes.reshape(len(ys), len(xs)).astype(float), 0)
        ax.pcolormesh(
            _edges(xs), _edges(ys), values, cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5, zorder=1
        )
    else:  # scattered targets
        ax.scatter(
            points[:, 0],
            points[:, 1],
            c=codes,
            cmap=cmap,
            vmin=-0.5,
            vmax=len(names) - 0.5,
            s=12,
            marker="s",
            zorder=2,
        )
    draw_obstacles(ax, scenario, labels=False)
    draw_system(ax, scenario, scenario.initial.q, alpha=0.6)
    lo, hi = points.min(axis=0), points.max(axis=0)
    ax.set_aspect("equal")
    x0 = min(lo[0], -0.3) if show_satellite else lo[0] - 0.35
    ax.set_xlim(x0 - 0.05, hi[0] + 0.05)
    ax.set_ylim(lo[1] - 0.05, hi[1] + 0.05)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=9)
    handles = [
        Patch(color=color, label=f"{label} ({int((statuses == st).sum())})")
        for st, (color, label) in STATUS_STYLE.items()
        if np.any(statuses == st)
    ]
    if legend:
        ax.legend(
            handles=handles,
            fontsize=6,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            framealpha=0.85,
        )
    return handles


def plot_map(
    scenario: Scenario,
    points: np.ndarray,
    statuses: Sequence[str],
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Write a map to ``path`` (PNG, or SVG/PDF by suffix), written atomically.

    A planar map is one panel (:func:`draw_map`); a 3D map is Fig. 12-style panels, one per z
    level of the targets (x-y views): each shows the statuses of the targets at that z, the
    cross-sections of the real obstacles (filled) and of their safe zones (dashed) by that
    plane, and the satellite body's section at the initial state.

    Args:
        scenario: The scenario mapped.
        points: The targets (N, 2) or (N, 3) [m], world frame.
        statuses: The status of each target (N,).
        path: The file to write.
        title: The figure's title.
    """
    plt = pyplot()
    points = np.asarray(points, dtype=float)
    if points.shape[1] == 2:
        fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=150)
        draw_map(ax, scenario, points, statuses, title=title)
        fig.tight_layout()
    else:
        fig = _slices_figure(plt, scenario, points, statuses, title)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".").lower() or "png")
    plt.close(fig)
    return path


#: A 3D map's panels per z level: :func:`plot_map` draws them from the targets' dimension.
plot_map_slices = plot_map


def box_section(box: Any, z: float) -> np.ndarray | None:
    """The polygon (k, 2) where the plane at height ``z`` [m] cuts a 3D box, or None.

    Vertices in counter-clockwise order, world x-y [m].
    """
    corners = box.corners()  # (8, 3), world frame
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            # Box edges join corners that differ along exactly one box axis.
            diff = box.rotation.T @ (corners[j] - corners[i])
            if np.count_nonzero(np.abs(diff) > 1e-12) != 1:
                continue
            za, zb = corners[i][2], corners[j][2]
            if (za - z) * (zb - z) > 0.0:
                continue
            if abs(zb - za) < 1e-15:
                pts.extend([corners[i][:2], corners[j][:2]])
            else:
                t = (z - za) / (zb - za)
                pts.append(corners[i][:2] + t * (corners[j][:2] - corners[i][:2]))
    if len(pts) < 3:
        return None
    pts = np.unique(np.round(np.array(pts), 12), axis=0)
    if len(pts) < 3:
        return None
    c = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
    return pts[order]


def _slices_figure(
    plt: Any, scenario: Scenario, points: np.ndarray, statuses: Sequence[str], title: str | None
) -> Any:
    """The figure of a 3D map: one x-y panel per z level of the targets (:func:`plot_map`)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Polygon

    from ovf_pin.obstacles import Box

    statuses = np.asarray(statuses)
    zs = np.unique(points[:, 2])
    cols = min(4, len(zs))
    rows = int(np.ceil(len(zs) / cols))
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.6 * cols + 1.8, 3.3 * rows), dpi=150, squeeze=False
    )
    names = list(STATUS_STYLE)
    cmap = ListedColormap([c for c, _ in STATUS_STYLE.values()])
    robot = scenario.robot
    sat_box = None
    if getattr(robot, "satellite", None) is not None:
        q0 = scenario.initial.q
        pos = q0[:3]
        sat_box = Box.spatial(pos, robot.satellite.size, robot.base_rotation(q0))
    lo, hi = points.min(axis=0), points.max(axis=0)
    for k, z in enumerate(zs):
        ax = axes[k // cols][k % cols]
        sel = np.isclose(points[:, 2], z)
        pts, sts = points[sel], statuses[sel]
        codes = np.array([names.index(st) if st in STATUS_STYLE else -1 for st in sts])
        axes_xy = _grid_shape(pts[:, :2])
        if axes_xy is not None:
            xs, ys = axes_xy
            values = np.ma.masked_less(codes.reshape(len(ys), len(xs)).astype(float), 0)
            ax.pcolormesh(
                _edges(xs), _edges(ys), values, cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5
            )
        else:
            ax.scatter(pts[:, 0], pts[:, 1], c=codes, cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5)
        for box, big in zip(scenario.obstacles, scenario.enlarged_obstacles, strict=True):
            for b, kw in (
                (big, {"fill": False, "ls": "--", "lw": 0.8, "ec": "#9e9e9e"}),
                (box, {"fc": "#4d4d4d", "ec": "none"}),
            ):
                poly = box_section(b, float(z))
                if poly is not None:
                    ax.add_patch(Polygon(poly, closed=True, zorder=4, **kw))
        if sat_box is not None:
            poly = box_section(sat_box, float(z))
            if poly is not None:
                ax.add_patch(Polygon(poly, closed=True, fc="#7f7f7f", alpha=0.4, zorder=3))
        ax.set_aspect("equal")
        ax.set_xlim(lo[0] - 0.05, hi[0] + 0.05)
        ax.set_ylim(lo[1] - 0.05, hi[1] + 0.05)
        ax.set_title(f"z = {z:.3f} m", fontsize=8)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.tick_params(labelsize=6)
    for k in range(len(zs), rows * cols):
        axes[k // cols][k % cols].axis("off")
    handles = [
        Patch(color=color, label=f"{label} ({int((statuses == st).sum())})")
        for st, (color, label) in STATUS_STYLE.items()
        if np.any(statuses == st)
    ]
    fig.legend(handles=handles, fontsize=7, loc="center right")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 0.84, 1))
    return fig
