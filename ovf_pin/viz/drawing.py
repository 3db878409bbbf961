"""Drawing helpers shared by the figures: obstacles, safe zones, the arm and the satellite."""

from __future__ import annotations

from typing import Any

import numpy as np

from ovf_pin.model import FreeFloatingRobot
from ovf_pin.scenario import Scenario

#: Colours used across the figures.
COLORS = {
    "obstacle": "#4d4d4d",
    "safe_zone": "#9e9e9e",
    "arm": "#1f77b4",
    "satellite": "#7f7f7f",
    "target": "#d62728",
}

#: Side of the square drawn for a satellite whose URDF has no visual box [m] (the uniform plate
#: with the paper's m and Izz).
SATELLITE_SIDE = 0.433


def satellite_size(robot: FreeFloatingRobot) -> np.ndarray:
    """Full side lengths (3,) [m] of the satellite's box.

    A mounted robot's box is its ``[satellite]`` size; a URDF-root robot's is the visual box
    in its URDF, if it has one, else a SATELLITE_SIDE square plate 0.1 m thick.
    """
    if getattr(robot, "satellite", None) is not None:
        return np.asarray(robot.satellite.size, dtype=float)
    try:
        import pinocchio as pin

        visual = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL)
    except Exception:  # meshes that cannot be resolved: use the default shape
        visual = None
    if visual is not None:
        for obj in visual.geometryObjects:
            half = getattr(obj.geometry, "halfSide", None)
            if obj.parentJoint == 1 and half is not None:
                return 2.0 * np.asarray(half, dtype=float)
    return np.array([SATELLITE_SIDE, SATELLITE_SIDE, 0.1])


def draw_obstacles(ax: Any, scenario: Scenario, *, labels: bool = True) -> None:
    """Real obstacles filled, safe zones as dashed outlines (planar scenarios)."""
    from matplotlib.patches import Polygon

    for box, big in zip(scenario.obstacles, scenario.enlarged_obstacles, strict=True):
        ax.add_patch(
            Polygon(
                big.corners(),
                closed=True,
                fill=False,
                ls="--",
                lw=0.8,
                ec=COLORS["safe_zone"],
                zorder=3,
            )
        )
        ax.add_patch(
            Polygon(box.corners(), closed=True, fc=COLORS["obstacle"], ec="none", zorder=4)
        )
        if labels and box.name:
            cx, cy = box.center
            ax.annotate(
                box.name,
                (cx, cy),
                xytext=(0, 9 + 40 * box.half_size.max()),
                textcoords="offset points",
                ha="center",
                fontsize=7,
                zorder=5,
            )


def draw_system(
    ax: Any, scenario: Scenario, q: np.ndarray, *, alpha: float = 1.0, color: str | None = None
) -> None:
    """The satellite (square) and the arm's link segments at configuration ``q``."""
    from matplotlib.patches import Polygon

    robot = scenario.robot
    pose, _ = robot.split(q)
    rot = robot.base_rotation(q)[:2, :2]
    hx, hy = 0.5 * satellite_size(robot)[:2]
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ rot.T + pose[:2]
    ax.add_patch(
        Polygon(
            corners,
            closed=True,
            fc=COLORS["satellite"],
            ec="k",
            lw=0.6,
            alpha=0.35 * alpha,
            zorder=1,
        )
    )
    pts = robot.points(q)
    ax.plot(
        pts[:, 0], pts[:, 1], "-o", color=color or COLORS["arm"], lw=2, ms=3, alpha=alpha, zorder=6
    )
