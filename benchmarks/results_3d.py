"""Effectiveness δ of OVF, APF and RRT on the bundled 3D real-arm scenarios, side by side.

For each scenario (its ``[grid]``: 8 x 8 x 4 targets around the arm) and each method, runs
``ovf-pin map`` and writes under ``results/3d/``:
    ``<scenario>_<method>/``  each study (manifest, results.csv, summary.json, map.png),
    ``table.md``              δ (eq. 34; Π_Γ = targets in the enlarged boxes or the satellite
                              body), solved counts, mean planning time per solved target, and
                              the wall time of each study,
    ``summary.json``          all summaries and the machine.

RRT runs as the paper's (one tree for the whole map, ``goal_bias = 0``) with the scenario's
vertex budget, since the goal-biased variant grows one tree per target. Resumable: finished
studies are read back, a killed one is resumed.

    python benchmarks/results_3d.py [--scenarios ur5_satellite panda_satellite]
        [--methods ovf apf rrt] [--jobs N] [--out results/3d]
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

from ovf_pin import load_scenario
from ovf_pin.backends import LocalBackend
from ovf_pin.study import run_map

SCENARIOS = ("ur5_satellite", "panda_satellite")
METHODS = ("ovf", "apf", "rrt")


def _study(name: str, method: str, jobs: int, root: Path) -> dict:
    scenario = load_scenario(name)
    out = root / f"{name}_{method}"
    done = out / "summary.json"
    if done.exists():
        summary = json.loads(done.read_text())
        if summary.get("finished") == scenario.grid.size:
            return summary
    overrides = {"goal_bias": 0.0} if method == "rrt" else {}
    return run_map(
        scenario,
        method,
        out,
        backend=LocalBackend(jobs),
        resume=(out / "manifest.json").exists(),
        overrides=overrides,
    )


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("results/3d"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summaries: dict[str, dict] = {}
    for name in args.scenarios:
        for method in args.methods:
            summaries[f"{name}_{method}"] = _study(name, method, args.jobs, args.out)
    lines = [
        "# δ in 3D: real arms on a free-floating satellite",
        "",
        "Made by `python benchmarks/results_3d.py`. δ of eq. (34) with Π_Γ = targets inside the",
        "enlarged boxes or the satellite body; targets on the scenario's 8 x 8 x 4 grid.",
        "",
        "| Scenario | Method | δ | solved / free targets | mean time per solved target [s] "
        "| wall time [s] | status counts |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, s in summaries.items():
        name, method = key.rsplit("_", 1)
        counts = s.get("status_counts", {})
        solved = counts.get("success", 0)
        free = s["targets"] - counts.get("target_in_obstacle", 0)
        lines.append(
            f"| {name} | {method.upper()} | {_fmt(s['delta'], '.4f')} | {solved} / {free} | "
            f"{_fmt(s.get('mean_planning_time_success_s'), '.3f')} | "
            f"{_fmt(s.get('wall_time_s'), '.0f')} | "
            + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
            + " |"
        )
    machine = {
        "python": platform.python_version(),
        "cpu": platform.processor() or platform.machine(),
    }
    lines += ["", f"Machine: {machine}; absolute times vary by 5x between machines."]
    (args.out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (args.out / "summary.json").write_text(
        json.dumps({"machine": machine, "studies": summaries}, indent=2), encoding="utf-8"
    )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
