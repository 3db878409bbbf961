"""OVF from the vertices of a goal-biased tree on one suite scene: which vertices reach P_T.

Grows the seed-0 goal-biased tree of ``rrt_ovf`` (20 000 vertices, no time limit, so the tree
is the same on every machine), then runs OVF with every γ set (``try_all``) from its vertices
in one order, no two within ``--spread`` rad of each other in joint space: ``nearest`` (the
end effector nearest the target first, ``rrt_ovf``'s order) or ``random`` (a permutation of
the tree with ``--seed``). A vertex whose run diverges also gets ``rrt_ovf``'s capped run.
One JSON line per vertex is written as it finishes: the vertex, its end-effector distance to
the target [m] and clearance [m], the status and steps of every γ set, the capped run, and
the times [s]. A summary of the successes is printed at the end.

    python benchmarks/suite/vertex_tries.py benchmarks/suite/scenes/scene_024_kinova_top.toml \
        --order random --tries 150 --out results/vertex_tries/scene_024_random.jsonl
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", type=Path, help="a suite scenario file")
    ap.add_argument("--order", choices=["nearest", "random"], default="nearest")
    ap.add_argument("--tries", type=int, default=120, help="vertices OVF runs from")
    ap.add_argument("--spread", type=float, default=0.3, help="joint-space spacing [rad]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random order")
    ap.add_argument("--out", type=Path, required=True, help="JSON lines, one per vertex")
    args = ap.parse_args()

    from ovf_pin import load_scenario, make_planner
    from ovf_pin.planners.base import Status

    sc = load_scenario(args.scene)
    defaults = make_planner("rrt_ovf", sc).options
    rrt = make_planner(
        "rrt", sc, vertices=defaults.vertices, goal_bias=defaults.goal_bias, seed=0,
        tolerance=defaults.tolerance,
    )  # fmt: skip
    target = rrt.check_target(None)
    t0 = time.perf_counter()
    tree = rrt.build(target=target)
    print(f"tree: {len(tree)} vertices in {time.perf_counter() - t0:.1f} s", flush=True)
    dist = np.linalg.norm(tree.ee - target, axis=1)
    if args.order == "nearest":
        order = np.argsort(dist, kind="stable")
    else:
        order = np.random.default_rng(args.seed).permutation(len(tree))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tried: list[np.ndarray] = []
    successes = []
    with args.out.open("w", encoding="utf-8") as log:
        for i in (int(i) for i in order):
            if len(tried) >= args.tries:
                break
            if any(np.linalg.norm(tree.joints[i] - other) < args.spread for other in tried):
                continue
            tried.append(np.array(tree.joints[i]))
            start = sc.at_rest_from(tree.q[i])
            row = {"vertex": i, "distance_m": float(dist[i]),
                   "clearance_m": float(sc.checker.all_clearance(tree.q[i]))}  # fmt: skip
            t = time.perf_counter()
            ovf = make_planner("ovf", start, epsilon=defaults.tolerance, try_all=True)
            result = ovf.plan(target)
            row["time_s"] = time.perf_counter() - t
            row["status"] = result.status.value
            row["sets"] = [[a["status"], a["steps"]] for a in result.extras.get("attempts", [])]
            row["capped"] = None
            if result.status is Status.DIVERGED:
                t = time.perf_counter()
                capped = make_planner(
                    "ovf", start, epsilon=defaults.tolerance, rate_cap=defaults.rate_cap,
                    k_step=defaults.capped_steps, max_attempts=1,
                ).plan(target)  # fmt: skip
                row["capped"] = [capped.status.value, capped.steps, time.perf_counter() - t]
            log.write(json.dumps(row) + "\n")
            log.flush()
            won = [k for k, (status, _) in enumerate(row["sets"]) if status == "success"]
            if won or (row["capped"] and row["capped"][0] == "success"):
                successes.append((i, row["distance_m"], won))
            print(f"[{len(tried)}/{args.tries}] vertex {i}: {row['status']}", flush=True)
    print(f"{len(successes)} of {len(tried)} vertices reach the target ({args.order} order)")
    for i, d, won in successes:
        print(f"  vertex {i}, {d:.3f} m from P_T, γ sets that succeed: {won}")


if __name__ == "__main__":
    main()
