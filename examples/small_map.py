"""A small effectiveness map (eq. 34) of case 1 with OVF, on every local core.

python examples/small_map.py [--grid 12] [--out maps/example]
"""

from __future__ import annotations

import argparse

from ovf_pin import load_scenario
from ovf_pin.backends import LocalBackend
from ovf_pin.study import run_map


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grid", type=int, default=12)
    parser.add_argument("--out", default="maps/example")
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args()
    scenario = load_scenario("case1")
    summary = run_map(
        scenario,
        "ovf",
        args.out,
        grid=scenario.grid.with_shape(args.grid),
        backend=LocalBackend(args.jobs),
        resume=True,
    )
    print(
        f"δ = {summary['delta']:.4f} over {summary['targets']} targets; "
        f"statuses {summary['status_counts']}; map: {summary['map_png']}"
    )


if __name__ == "__main__":
    main()
