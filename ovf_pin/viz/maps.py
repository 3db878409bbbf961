"""Effectiveness maps in the style of Fig. 12: solved, failed by status, inside obstacles."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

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


def draw_map(
    ax: Any,
    scenario: Scenario,
    points: np.ndarray,
    statuses: Sequence[str],
    *,
    legend: bool = True,
    title: str | None = None,
) -> None:
    """Draw one map into ``ax``."""
    statuses = np.asarray(statuses)
    lo, hi = points.min(axis=0), points.max(axis=0)
    ax.set_aspect("equal")
    ax.set_xlim(min(lo[0], -0.3) - 0.05, hi[0] + 0.05)
    ax.set_ylim(min(lo[1], -0.3) - 0.05, max(hi[1], 0.3) + 0.05)
    # One square marker per grid cell: its side in points from the data-to-display transform.
    n_x = max(len(np.unique(points[:, 0])), 1)
    spacing = (hi[0] - lo[0]) / max(n_x - 1, 1) if n_x > 1 else 0.05
    fig = ax.figure
    fig.canvas.draw()
    px_per_m = abs(ax.transData.transform((1.0, 0.0))[0] - ax.transData.transform((0.0, 0.0))[0])
    side_pt = 0.92 * spacing * px_per_m * 72.0 / fig.dpi
    for status, (color, label) in STATUS_STYLE.items():
        mask = statuses == status
        if np.any(mask):
            ax.scatter(
                points[mask, 0],
                points[mask, 1],
                s=side_pt**2,
                c=color,
                marker="s",
                linewidths=0,
                label=f"{label} ({int(mask.sum())})",
                zorder=2,
            )
    draw_obstacles(ax, scenario, labels=False)
    draw_system(ax, scenario, scenario.initial.q, alpha=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        handles, labels = ax.get_legend_handles_labels()
        leg = ax.legend(
            handles,
            labels,
            fontsize=6,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            framealpha=0.85,
        )
        for handle in leg.legend_handles:
            handle.set_sizes([25.0])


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
    fig.savefig(path)
    plt.close(fig)
    return path
