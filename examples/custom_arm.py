"""Bring your own arm: a 3-DoF planar URDF on a free-floating satellite, obstacles in code.

Loads ``urdf/planar_3dof.urdf`` (the paper's arm with a third link; put your own URDF
there), builds a scenario with two boxes, and plans with OVF (torque gain lowered for the
lighter third link) and RRT.

    python examples/custom_arm.py [--vertices 20000]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ovf_pin import Box, FreeFloatingRobot, Scenario, make_planner

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=20_000, help="RRT tree size")
    args = parser.parse_args()
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf", base="planar")
    scenario = Scenario(
        robot=robot,
        initial=robot.state(base_pose=[0.0, 0.0, 0.0], joints=[0.9, -2.3, 0.6]),
        obstacles=[
            Box.planar(center=[1.35, -0.2], width=0.06, height=0.21, name="A"),
            Box.planar(center=[1.1, 0.35], width=0.13, height=0.1, angle=0.4, name="B"),
        ],
        safe_zone=0.04,  # [m]
    )
    target = np.array([1.2, 0.3])  # [m]
    for method, options in (("ovf", {"g_u": 20.0}), ("rrt", {"vertices": args.vertices})):
        result = make_planner(method, scenario, **options).plan(target)
        print(f"{method}: {result.status.value} ({result.message})")
        if result.success:
            print(
                f"  final joints {np.round(result.final_joints, 4)} rad, "
                f"base {np.round(result.final_base, 4)}"
            )


if __name__ == "__main__":
    main()
