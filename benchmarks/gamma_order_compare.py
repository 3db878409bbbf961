"""Compare two OVF maps of one scenario run with the paper's and the geometric γ order.

Per target (matched by grid index, over the targets both maps have finished): whether the
status and success agree, and for the solved ones how many γ sets were tried (the position
of the winning set in that target's order, plus one) and the steps of all attempts.

    ovf-pin map case1 --grid 16 --jobs 1 --set gamma_order=paper --out maps/c1_paper
    ovf-pin map case1 --grid 16 --jobs 1 --set gamma_order=geometric --out maps/c1_geo
    python benchmarks/gamma_order_compare.py case1 maps/c1_paper maps/c1_geo
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

import numpy as np

from ovf_pin import load_scenario
from ovf_pin.planners._gamma import geometric_gamma_order
from ovf_pin.planners.ovf import gamma_sets


def _rows(directory: Path) -> dict[int, dict[str, str]]:
    with (directory / "results.csv").open(newline="") as fh:
        return {int(r["index"]): r for r in csv.DictReader(fh)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("scenario")
    parser.add_argument("paper", type=Path, help="map directory, gamma_order=paper")
    parser.add_argument("geometric", type=Path, help="map directory, gamma_order=geometric")
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    m = len(sc.obstacles)
    paper_order = gamma_sets(m)
    start = sc.robot.ee_position(sc.initial.q)
    centers = [b.center for b in sc.obstacles]
    old, new = _rows(args.paper), _rows(args.geometric)
    common = sorted(set(old) & set(new))
    same_status = sum(old[i]["status"] == new[i]["status"] for i in common)
    same_success = sum(old[i]["success"] == new[i]["success"] for i in common)
    differ = [i for i in common if old[i]["success"] != new[i]["success"]]
    attempts_old, attempts_new, steps_old, steps_new = [], [], [], []
    time_old = sum(float(old[i]["planning_time_s"]) for i in common)
    time_new = sum(float(new[i]["planning_time_s"]) for i in common)
    for i in common:
        target = np.array([float(old[i]["x"]), float(old[i]["y"])])
        order = geometric_gamma_order(paper_order, start, target, centers)
        for rows, attempts, steps, sets in (
            (old, attempts_old, steps_old, paper_order),
            (new, attempts_new, steps_new, order),
        ):
            r = rows[i]
            if r["success"] == "1":
                gamma = tuple(int(g) for g in r["gamma"].split())
                attempts.append(sets.index(gamma) + 1)
                steps.append(int(r["total_steps"]))
    print(f"{args.scenario}: {len(common)} targets finished in both maps")
    print(f"  same status {same_status}/{len(common)}, same success {same_success}/{len(common)}")
    if differ:
        print(f"  success differs at grid indices {differ}")
    for label, attempts, steps in (
        ("paper", attempts_old, steps_old),
        ("geometric", attempts_new, steps_new),
    ):
        if attempts:
            print(
                f"  {label:9s}: {len(attempts)} solved, mean attempts per solved target "
                f"{statistics.mean(attempts):.2f} (median {statistics.median(attempts):.0f}, "
                f"max {max(attempts)}), mean steps of all attempts {statistics.mean(steps):.0f}"
            )
    print(
        f"  planning time summed over these targets: paper {time_old:.0f} s, geometric "
        f"{time_new:.0f} s ({time_old / max(time_new, 1e-9):.2f}x)"
    )


if __name__ == "__main__":
    main()
