"""Your arm on a satellite: mount a URDF arm on a free-floating satellite in Python and plan.

Mounts a robot shipped by example-robot-data (``--arm ur5``, ``panda``, ``kinova``, ``xarm7``)
or your own URDF (``--urdf path/arm.urdf --ee-frame tool0``) on the +z face of a 150 kg,
0.8 m satellite, puts a box beside the hand, checks that the system conserves momentum, and
plans with the goal-biased RRT.

    python examples/mount_arm.py [--arm ur5] [--vertices 3000]
"""

from __future__ import annotations

import argparse

import numpy as np

from ovf_pin import Box, FreeFloatingRobot, Scenario, make_planner
from ovf_pin.mounting import Satellite

#: Start poses [rad] clear of the satellite with the arms' real collision meshes.
START = {
    "ur5": [-0.5, -1.0, 1.8, -2.4, -1.57, 0.0],
    "panda": [-0.6, 0.2, 0.0, -1.8, 0.0, 2.0, 0.785],
    "kinova": [0.0, 2.9, 1.3, -2.07, 1.4, 0.0],
    "xarm7": [0.0, -0.3, 0.0, 0.6, 0.0, 0.9, 0.0],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--arm", default="ur5", help="a known arm name (default: ur5)")
    parser.add_argument("--urdf", help="your own arm URDF instead of --arm")
    parser.add_argument("--ee-frame", help="end-effector frame (default: the known arm's)")
    parser.add_argument("--vertices", type=int, default=3000, help="RRT tree size (at most)")
    args = parser.parse_args()
    robot = FreeFloatingRobot.mounted(
        args.urdf or args.arm,
        satellite=Satellite(mass=150.0, size=(0.8, 0.8, 0.8)),  # [kg], [m]
        mount_xyz=(0.0, 0.0, 0.4),  # [m]: on the +z face, in the satellite frame
        mount_rpy=(0.0, 0.0, 0.0),  # [rad]
        base="free_flyer",
        ee_frame=args.ee_frame,
        collision="urdf",  # the arm's collision meshes; or "capsules", "segments"
    )
    print(robot)
    print(f"  total mass {robot.total_mass:.2f} kg, {robot.n_joints} joints")
    start = START.get(args.arm, [0.3] * robot.n_joints) if args.urdf is None else None
    joints = np.clip(start or np.full(robot.n_joints, 0.3), robot.lower_limits, robot.upper_limits)
    initial = robot.state(base_pose=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], joints=joints)
    ee = robot.ee_position(initial.q)
    # One joint-rate step: the satellite reacts, the total momentum stays zero.
    rates = np.linspace(0.2, -0.2, robot.n_joints)  # [rad/s]
    v = robot.velocity(initial.q, rates)
    p = robot.momentum(initial.q, v)
    print(f"  momentum at zero-momentum base velocity: {np.linalg.norm(p.linear):.1e} kg m/s")
    box = Box.spatial(center=ee + np.array([0.0, 0.25, 0.0]), size=[0.05, 0.05, 0.3])  # [m]
    scenario = Scenario(robot=robot, initial=initial, obstacles=[box], safe_zone=0.02)
    target = ee + np.array([-0.08, 0.05, 0.06])  # [m], world frame
    planner = make_planner("rrt", scenario, vertices=args.vertices, goal_bias=0.1)
    result = planner.plan(target)
    print(f"rrt: {result.status.value} ({result.message})")


if __name__ == "__main__":
    main()
