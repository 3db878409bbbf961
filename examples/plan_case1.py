"""Plan the paper's case 1 with OVF, APF and RRT, and write the OVF trajectory.

python examples/plan_case1.py [--vertices 100000] [--out case1_ovf.csv]
"""

from __future__ import annotations

import argparse

import numpy as np

from ovf_pin import load_scenario, make_planner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=100_000, help="RRT tree size")
    parser.add_argument("--out", default="case1_ovf.csv", help="OVF trajectory file")
    args = parser.parse_args()

    scenario = load_scenario("case1")
    target = np.array([1.0, -0.25])  # P_T [m], world frame
    for method, options in (("ovf", {}), ("apf", {}), ("rrt", {"vertices": args.vertices})):
        result = make_planner(method, scenario, **options).plan(target)
        joints = "-" if result.final_joints is None else np.round(result.final_joints, 4)
        print(
            f"{method}: {result.status.value:14s} final joints {joints} rad, "
            f"{result.planning_time_s:.2f} s  ({result.message})"
        )
        if method == "ovf" and result.success:
            # Rest to rest in t_f = 20 s within the URDF limits (what `ovf-pin plan --out` writes)
            path = result.trajectory.rest_to_rest(scenario.robot, 20.0).to_csv(args.out)
            print(f"  OVF trajectory, rest to rest in 20 s: {path}")


if __name__ == "__main__":
    main()
