"""Case-1 OVF planning time and time per planning step (median of repeats).

Compare with the paper's 16.31 s per target (Table 4, Matlab R2014a, Intel i7-3820).

    python benchmarks/bench_ovf_case1.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from ovf_pin import load_scenario, make_planner

PAPER_OVF_TIME_S = 16.31  # Table 4, case 1, mean over solved targets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    scenario = load_scenario("case1")
    target = np.array([1.0, -0.25])
    planner = make_planner("ovf", scenario)
    planner.plan(target)  # warm-up
    times, steps = [], None
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = planner.plan(target)
        times.append(time.perf_counter() - start)
        steps = result.steps
    all_sets = make_planner("ovf", scenario, try_all=True)
    start = time.perf_counter()
    full = all_sets.plan(target)
    t_all = time.perf_counter() - start
    total_steps = full.extras["total_steps"]
    med = statistics.median(times)
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    print(
        f"case 1, P_T = [1, -0.25] m: status {result.status.value}, gamma {result.extras['gamma']}"
    )
    print(f"  planning time (median of {args.repeats}): {med * 1e3:.1f} ms for {steps} steps")
    print(f"  time per planning step: {med / max(steps, 1) * 1e6:.1f} us")
    print(
        f"  all 8 gamma sets: {t_all:.3f} s for {total_steps} steps "
        f"({t_all / total_steps * 1e6:.1f} us/step)"
    )
    print(
        f"  paper (Matlab): {PAPER_OVF_TIME_S} s per target -> ratio {PAPER_OVF_TIME_S / med:.0f}x"
    )


if __name__ == "__main__":
    main()
