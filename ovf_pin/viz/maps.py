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

__all__ = ["STATUS_STYLE", "draw_map", "plot_map"]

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
    """Write one map to ``path`` (PNG, or SVG/PDF by suffix)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=150)
    draw_map(ax, scenario, points, statuses, title=title)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".").lower() or "png")
    plt.close(fig)
    return path
