"""One method's suite run against the scenes any run has solved: the suite's feasibility label.

A scene is feasible when some run of some method solved it with a success that the replay
oracle passed (every run writes its rows to ``results.jsonl``; the labelling runs at 10 x the
budget are rows of ``method = "label"``). This reads the runs given and reports, for the
method of the run ``--of``: the feasible scenes it solved, its median and 90th-percentile
time over all scenes and over the feasible ones, and which feasible scenes it missed, with
the run that solved each.

    python benchmarks/suite/feasible.py --of results/suite_auto30_final \
        --runs results/suite_auto30_labelled results/suite_auto_rrt_ovf results/suite_ompl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def _rows(run: Path) -> list[dict]:
    """The rows of one run's ``results.jsonl``."""
    path = run / "results.jsonl"
    if not path.is_file():
        raise SystemExit(f"{path} does not exist: pass a folder that run.py wrote")
    with path.open(encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def _solved(row: dict) -> bool:
    """A success that the replay oracle passed."""
    return bool(row.get("success")) and row.get("replay_ok") is True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--of", type=Path, required=True, help="the run to score")
    parser.add_argument("--method", default="auto", help="its method (default auto)")
    parser.add_argument("--runs", type=Path, nargs="*", default=[], help="more runs to label")
    args = parser.parse_args()
    scored = [r for r in _rows(args.of) if r["method"] == args.method]
    if not scored:
        raise SystemExit(f"no {args.method!r} rows in {args.of}")
    solvers: dict[str, list[str]] = {}
    for run in [args.of, *args.runs]:
        for r in _rows(run):
            if _solved(r):
                solvers.setdefault(r["scene"], []).append(f"{run.name}:{r['method']}")
    scenes = {r["scene"]: r for r in scored}
    feasible = sorted(s for s in scenes if s in solvers)
    hit = [s for s in feasible if _solved(scenes[s])]
    times = np.array([r["time_s"] for r in scenes.values()])
    feasible_times = np.array([scenes[s]["time_s"] for s in feasible])
    budgets = sorted({r["budget_s"] for r in scored})
    print(
        f"{args.method} in {args.of.name} (budget {', '.join(f'{b:g}' for b in budgets)} s): "
        f"{len(hit)} / {len(feasible)} feasible scenes "
        f"({100.0 * len(hit) / max(len(feasible), 1):.0f} %), of {len(scenes)} scenes"
    )
    print(
        f"  time over all scenes: median {np.median(times):.2f} s, "
        f"p90 {np.percentile(times, 90):.2f} s"
    )
    print(
        f"  time over the feasible scenes: median {np.median(feasible_times):.2f} s, "
        f"p90 {np.percentile(feasible_times, 90):.2f} s"
    )
    unlabelled = [s for s in scenes if s not in solvers]
    print(f"  no run solved {len(unlabelled)} scenes")
    for s in feasible:
        if s not in hit:
            print(f"  missed {s} ({scenes[s]['status']}); solved by {', '.join(solvers[s])}")


if __name__ == "__main__":
    main()
