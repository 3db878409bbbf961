"""An effectiveness map, side by side with the code of a baseline commit, in one run.

Runs ``ovf-pin map SCENARIO --grid N --jobs J`` twice on this machine, one after the other:
first with the code of ``--baseline`` (a git ref, checked out in a temporary worktree; the
default is the last commit where OVF maps planned one target at a time),
then with this checkout (OVF maps advance 32 targets in lock step,
``ovf_pin.planners._lockstep``). Prints the wall-time ratio first, then both times, and
checks that every target got the same status and step count.

    python benchmarks/bench_map.py                      # case1, 16 x 16, --jobs 1
    python benchmarks/bench_map.py --scenario case3 --grid 64 --jobs 2 --no-baseline \
        --compare-with results/paper/case3_ovf

Needs a git checkout (for the baseline worktree). ``--no-baseline`` times this code only.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import cpu_model

ROOT = Path(__file__).resolve().parents[1]
#: The last commit whose OVF maps planned one target at a time (400-425 us per step).
BASELINE = "2b0d847"


def run_map(code: Path, scenario: str, grid: int, jobs: int, out: Path) -> float:
    """Wall time [s] of ``ovf-pin map`` with the package at ``code``; results in ``out``."""
    env = dict(os.environ, PYTHONPATH=str(code))
    cmd = [
        sys.executable, "-m", "ovf_pin.cli", "map", scenario, "--grid", str(grid),
        "--jobs", str(jobs), "--out", str(out), "--no-progress", "--no-plot",
    ]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=code, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def read_rows(out: Path) -> dict[int, tuple[str, str]]:
    """index -> (status, steps) of a study's results.csv."""
    with open(out / "results.csv", newline="") as f:
        return {int(r["index"]): (r["status"], r["steps"]) for r in csv.DictReader(f)}


def compare(stored: Path, rows: dict[int, tuple[str, str]], delta: float) -> None:
    """Print how a map's per-target statuses and δ compare with a stored study's."""
    old = read_rows(stored)
    old_delta = json.loads((stored / "summary.json").read_text())["delta"]
    same = {i for i in old if old[i][0] == rows.get(i, ("",))[0]}
    flips = [(i, old[i][0], rows.get(i, ("missing",))[0]) for i in old if i not in same]
    solved_flips = [f for f in flips if "success" in (f[1], f[2])]
    print(
        f"  against {stored}: same status {len(same)} / {len(old)}, "
        f"δ {old_delta:.4f} -> {delta:.4f}"
    )
    print(f"  status changes involving success: {len(solved_flips)} {solved_flips[:10]}")
    other = [f for f in flips if f not in solved_flips]
    print(f"  other status changes (failing targets): {len(other)} {other[:10]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="case1")
    parser.add_argument("--grid", type=int, default=16)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--baseline", default=BASELINE, help="git ref to compare with")
    parser.add_argument("--no-baseline", action="store_true", help="time this code only")
    parser.add_argument(
        "--compare-with",
        type=Path,
        help="a stored study folder (results.csv, summary.json) to compare statuses and δ with",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ovf_pin_bench_map_") as tmp:
        tmp = Path(tmp)
        base_time = base_rows = None
        if not args.no_baseline:
            tree = tmp / "baseline"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), args.baseline],
                check=True,
                capture_output=True,
            )
            try:
                print(f"baseline {args.baseline}: map running ...", flush=True)
                base_time = run_map(tree, args.scenario, args.grid, args.jobs, tmp / "m_base")
                base_rows = read_rows(tmp / "m_base")
            finally:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                    check=False,
                    capture_output=True,
                )
        print("this checkout: map running ...", flush=True)
        new_time = run_map(ROOT, args.scenario, args.grid, args.jobs, tmp / "m_new")
        new_rows = read_rows(tmp / "m_new")
        new_delta = json.loads((tmp / "m_new" / "summary.json").read_text())["delta"]
    what = f"{args.scenario} {args.grid} x {args.grid} OVF map, --jobs {args.jobs}"
    if base_time is not None:
        same_status = sum(base_rows[i][0] == new_rows.get(i, ("",))[0] for i in base_rows)
        same_steps = sum(base_rows[i] == new_rows.get(i) for i in base_rows)
        print(f"speed-up {base_time / new_time:.2f}x ({what})")
        print(f"  baseline {args.baseline}: {base_time:.1f} s")
        print(f"  this checkout: {new_time:.1f} s")
        print(
            f"  targets with the same status: {same_status} / {len(base_rows)}; "
            f"same status and steps: {same_steps} / {len(base_rows)}"
        )
    else:
        print(f"{what}: {new_time:.1f} s")
    solved = sum(s == "success" for s, _ in new_rows.values())
    print(f"  solved {solved} of {len(new_rows)} targets, δ = {new_delta:.4f}")
    if args.compare_with is not None:
        compare(args.compare_with, new_rows, new_delta)
    print(
        f"machine: {cpu_model()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
