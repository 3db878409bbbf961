"""Time to grow the 100 000-vertex RRT tree of case 1, and vertices per second.

The paper reports about 43 000 s per tree in Matlab (Table 4). Target here: < 60 s on one core.

    python benchmarks/bench_rrt_tree.py [--vertices 100000] [--seed 0] [--scenario case1]
"""

from __future__ import annotations

import argparse
import platform
import time

from ovf_pin import load_scenario, make_planner

PAPER_RRT_TIME_S = {"case1": 43000.0, "case2": 41000.0, "case3": 44700.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", default="case1")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    planner = make_planner("rrt", scenario, vertices=args.vertices, seed=args.seed)
    start = time.perf_counter()
    tree = planner.build()
    elapsed = time.perf_counter() - start
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    print(
        f"{args.scenario}: {len(tree)} vertices in {elapsed:.1f} s "
        f"({len(tree) / elapsed:.0f} vertices/s), {tree.samples} samples, "
        f"{tree.rejected} rejected edges"
    )
    paper = PAPER_RRT_TIME_S.get(args.scenario)
    if paper is not None and args.vertices == 100_000:
        print(f"paper (Matlab): ~{paper:.0f} s per tree -> ratio {paper / elapsed:.0f}x")


if __name__ == "__main__":
    main()
