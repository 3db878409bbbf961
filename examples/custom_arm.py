"""Bring your own arm: a 3-DoF planar URDF on a free-floating satellite, obstacles in code.

Builds the paper's arm with a third link (written to a temporary URDF), a scenario with two
boxes, and plans with OVF (torque gain lowered for the lighter third link) and RRT.

    python examples/custom_arm.py [--vertices 20000]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from ovf_pin import Box, FreeFloatingRobot, Scenario, make_planner

ROOT = Path(__file__).resolve().parents[1]

THIRD_LINK = """
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.6 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="100"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0113" iyz="0" izz="0.0113"/></inertial>
  </link>
  <joint name="end_effector_joint" type="fixed">
    <parent link="link3"/><child link="end_effector"/><origin xyz="0.3 0 0"/>
  </joint>"""


def three_link_urdf(directory: Path) -> Path:
    """The paper's URDF with its end effector moved onto a new 0.3 m third link."""
    text = (ROOT / "urdf" / "planar_2dof.urdf").read_text()
    start = text.index('  <joint name="end_effector_joint"')
    end = text.index("</joint>", start) + len("</joint>")
    path = directory / "planar_3dof.urdf"
    path.write_text(text[:start] + THIRD_LINK.strip("\n") + text[end:])
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=20_000, help="RRT tree size")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        robot = FreeFloatingRobot(three_link_urdf(Path(tmp)), base="planar")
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
