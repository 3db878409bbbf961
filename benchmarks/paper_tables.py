"""Reproduce Tables 3 and 4 and Fig. 12 of Rybus (2022): 3 cases x 3 methods, 64 x 64 targets.

Writes under ``results/paper/``:
    ``<case>_<method>/``  each study (manifest, results.csv, summary.json, map.png, tree.npz),
    ``table3.md``, ``table4.md``  our numbers beside the paper's, with the differences,
    ``summary.json``      all summaries,
    ``fig12.png``         the 3 x 3 panel of maps (rows: cases, columns: OVF, APF, RRT).

Resumable: studies already finished are read back, a killed one is resumed.

    python benchmarks/paper_tables.py [--grid 64] [--jobs N] [--out results/paper]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from ovf_pin import load_scenario
from ovf_pin.backends import LocalBackend
from ovf_pin.study import read_results, run_map

CASES = ("case1", "case2", "case3")
METHODS = ("ovf", "apf", "rrt")

#: Table 3 of the paper: effectiveness δ.
PAPER_DELTA = {
    "ovf": (0.5403, 0.5260, 0.5283),
    "apf": (0.4575, 0.3797, 0.5331),
    "rrt": (0.5846, 0.5686, 0.5459),
}
#: Table 4 of the paper: mean planning time per solved target [s] (RRT: per tree).
PAPER_TIME = {
    "ovf": (16.31, 14.22, 18.57),
    "apf": (32.47, 26.66, 53.71),
    "rrt": (43000.0, 41000.0, 44700.0),
}


def _study(case: str, method: str, grid: int, jobs: int, root: Path) -> dict:
    scenario = load_scenario(case)
    out = root / f"{case}_{method}"
    done = out / "summary.json"
    if done.exists():
        summary = json.loads(done.read_text())
        if summary.get("finished") == grid * grid:
            return summary
    return run_map(
        scenario,
        method,
        out,
        grid=scenario.grid.with_shape(grid),
        backend=LocalBackend(jobs),
        resume=(out / "manifest.json").exists(),
    )


def _table3(summaries: dict) -> str:
    lines = [
        "| Method | Case 1 (ours / paper) | Case 2 (ours / paper) | Case 3 (ours / paper) |",
        "|---|---|---|---|",
    ]
    for method in METHODS:
        cells = []
        for k, case in enumerate(CASES):
            s = summaries[case][method]
            ours, paper = s["delta"], PAPER_DELTA[method][k]
            cells.append(f"{ours:.4f} / {paper:.4f} ({ours - paper:+.4f})")
        lines.append(f"| {method.upper()} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "δ with Π_Γ = targets inside the obstacles enlarged by the safe zone. With Π_Γ = "
        "targets inside the real obstacles (safe-zone targets counted as failures):"
    )
    lines.append("")
    lines.append("| Method | Case 1 | Case 2 | Case 3 |")
    lines.append("|---|---|---|---|")
    for method in METHODS:
        cells = [f"{summaries[c][method]['delta_real']:.4f}" for c in CASES]
        lines.append(f"| {method.upper()} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _table4(summaries: dict) -> str:
    lines = [
        "| Method | Case 1 (ours / paper) | Case 2 (ours / paper) | Case 3 (ours / paper) |",
        "|---|---|---|---|",
    ]
    for method in METHODS:
        cells = []
        for k, case in enumerate(CASES):
            s = summaries[case][method]
            paper = PAPER_TIME[method][k]
            if method == "rrt":
                ours = s["tree_build_time_s"]
                cells.append(f"{ours:.1f} s / ~{paper:.0f} s ({paper / ours:.0f}x)")
            else:
                ours = s["mean_planning_time_success_s"]
                cells.append(f"{ours:.3f} s / {paper:.2f} s ({paper / ours:.0f}x)")
        lines.append(f"| {method.upper()} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "OVF, APF: mean planning time per solved target (all γ sets tried until success). "
        "RRT: time to grow the 100 000-vertex tree that answers every target; a query then "
        "takes milliseconds. Paper: Matlab R2014a, Intel Core i7-3820 3.6 GHz."
    )
    return "\n".join(lines) + "\n"


def _figure(summaries: dict, root: Path, grid: int) -> Path:
    from matplotlib.patches import Patch

    from ovf_pin.viz._mpl import pyplot
    from ovf_pin.viz.maps import STATUS_STYLE, draw_map

    plt = pyplot()
    fig, axes = plt.subplots(3, 3, figsize=(12.0, 10.0), dpi=130)
    for r, case in enumerate(CASES):
        scenario = load_scenario(case)
        points = scenario.grid.with_shape(grid).points()
        for c, method in enumerate(METHODS):
            rows = read_results(root / f"{case}_{method}" / "results.csv")
            statuses = [rows[i]["status"] for i in range(len(points))]
            delta = summaries[case][method]["delta"]
            paper = PAPER_DELTA[method][r]
            draw_map(
                axes[r, c],
                scenario,
                points,
                statuses,
                legend=False,
                show_satellite=False,
                title=f"{case}, {method.upper()}: δ = {delta:.4f} (paper {paper:.4f})",
            )
    fig.legend(
        handles=[Patch(color=color, label=label) for color, label in STATUS_STYLE.values()],
        loc="lower center",
        ncol=len(STATUS_STYLE),
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = root / "fig12.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grid", type=int, default=64)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("results/paper"))
    args = parser.parse_args()
    root = args.out
    root.mkdir(parents=True, exist_ok=True)
    jobs = LocalBackend(args.jobs).jobs
    start = time.perf_counter()
    summaries: dict = {c: {} for c in CASES}
    # Cheap studies first: OVF on case 3 tries up to 2^6 = 64 γ sets per failing target.
    for method in ("apf", "rrt", "ovf"):
        for case in CASES:
            summaries[case][method] = _study(case, method, args.grid, jobs, root)
            s = summaries[case][method]
            print(f"{case} {method}: δ = {s['delta']:.4f} ({s['wall_time_s']:.0f} s)", flush=True)
    (root / "table3.md").write_text(_table3(summaries))
    (root / "table4.md").write_text(_table4(summaries))
    wall = {c: {m: summaries[c][m]["wall_time_s"] for m in METHODS} for c in CASES}
    (root / "summary.json").write_text(
        json.dumps(
            {
                "grid": args.grid,
                "jobs": jobs,
                "machine": platform.platform(),
                "wall_time_s": wall,
                "total_wall_time_s": time.perf_counter() - start,
                "summaries": summaries,
            },
            indent=2,
        )
    )
    fig = _figure(summaries, root, args.grid)
    print((root / "table3.md").read_text())
    print((root / "table4.md").read_text())
    gap = np.mean(
        [summaries[c]["ovf"]["delta"] - PAPER_DELTA["ovf"][k] for k, c in enumerate(CASES)]
    )
    print(f"figure: {fig}; mean OVF δ difference to the paper: {gap:+.4f}")


if __name__ == "__main__":
    main()
