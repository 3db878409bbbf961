"""Time to grow the 100 000-vertex RRT tree of case 1, and vertices per second.

The paper reports about 43 000 s per tree in Matlab (Table 4). With ``--compare`` the same
tree is also grown by the reference growth of ``tests/rrt_reference.py`` (the code before the
compiled edge kernel) in the same process, and the two trees are compared vertex by vertex:
the ratio of the two rates is what to quote, absolute rates vary with the machine and its load.

    python benchmarks/bench_rrt_tree.py [--vertices 100000] [--seed 0] [--scenario case1]
    python benchmarks/bench_rrt_tree.py --vertices 20000 --compare
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from ovf_pin import load_scenario, make_planner

PAPER_RRT_TIME_S = {"case1": 43000.0, "case2": 41000.0, "case3": 44700.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", default="case1")
    parser.add_argument(
        "--compare", action="store_true", help="also grow it with the reference growth"
    )
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    make_planner("rrt", scenario, vertices=20, seed=args.seed).build()  # numba cache warm-up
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
    if args.compare:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from rrt_reference import grow_reference

        start = time.perf_counter()
        ref = grow_reference(scenario, planner.options)
        old = time.perf_counter() - start
        n_ref = len(ref["parent"])
        print(f"reference growth: {n_ref} vertices in {old:.1f} s ({n_ref / old:.0f} vertices/s)")
        print(f"ratio new / reference rate: {old / elapsed:.2f}x")
        same = n_ref == len(tree) and np.array_equal(ref["parent"], tree.parent)
        print(f"same parents: {same}; samples {ref['samples']} / {tree.samples}")
        if n_ref == len(tree):
            for key in ("joints", "q", "ee", "cost"):
                diff = float(np.max(np.abs(ref[key] - getattr(tree, key))))
                print(f"  max |reference - new| of {key}: {diff:.1e}")
    paper = PAPER_RRT_TIME_S.get(args.scenario)
    if paper is not None and args.vertices == 100_000:
        print(f"paper (Matlab): ~{paper:.0f} s per tree -> ratio {paper / elapsed:.0f}x")


if __name__ == "__main__":
    main()
