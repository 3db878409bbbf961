"""Plan case 1 with OVF and write the animated meshcat scene as one self-contained HTML file.

python examples/export_view.py [--out case1.html]
"""

from __future__ import annotations

import argparse

from ovf_pin import load_scenario, make_planner
from ovf_pin.viz.meshcat_view import export_html


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="case1.html")
    args = parser.parse_args()
    scenario = load_scenario("case1")
    result = make_planner("ovf", scenario).plan()
    path = export_html(scenario, args.out, result.trajectory.time_scaled(10.0), result.target)
    print(f"{result.status.value}: open {path} in a browser (works offline)")


if __name__ == "__main__":
    main()
