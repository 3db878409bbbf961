"""Run the real-arm suite: every scene with every method; a table and a plot of the results.

    python benchmarks/suite/generate.py                      # the scenes (once per machine)
    python benchmarks/suite/run.py [--budget 10] [--methods ovf apf rrt auto] [--resume]

Per scene and method: status, planning time, joint-space path length, the satellite's final
and largest rotation, and for every success the independent replay (``tests/replay_oracle``:
zero-momentum base re-integrated in its own model, real meshes against the real boxes and the
satellite). RRT is the goal-biased tree (``goal_bias`` 0.1, at most 20 000 vertices, stopped
at the budget); ``auto`` gets the budget. A scene is feasible when any method solved it, or a
labelling run of ``auto`` with ``--label-factor`` times the budget did. Results are appended
to ``results.jsonl`` as they come (``--resume`` skips the pairs done) and summarised in
``summary.md``, ``summary.json`` and ``suite.png`` in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "tests"))
sys.path.insert(0, str(HERE.parent))

import replay_oracle as ro  # noqa: E402
from _common import cpu_model  # noqa: E402

METHODS = ("ovf", "apf", "rrt", "auto")


def _planner(method: str, scenario, budget: float):
    from ovf_pin import make_planner

    if method == "rrt":
        return make_planner(
            "rrt", scenario, goal_bias=0.1, vertices=20_000, time_limit=budget, seed=0
        )
    if method == "auto":
        return make_planner("auto", scenario, budget=budget, seed=0)
    return make_planner(method, scenario)


def run_one(path: Path, method: str, budget: float) -> dict:
    """Plan one scene with one method; the row of results.jsonl."""
    from ovf_pin import load_scenario

    scenario = load_scenario(path)
    t0 = time.perf_counter()
    result = _planner(method, scenario, budget).plan()
    elapsed = time.perf_counter() - t0
    row = {
        "scene": path.stem,
        "method": method,
        "budget_s": budget,
        "status": result.status.value,
        "success": result.success,
        "time_s": elapsed,
        "message": result.message,
        "planned_by": result.extras.get("planned_by", method),
        **result.attitude_figures(),
        "path_length_rad": None,
        "replay_ok": None,
    }
    if result.trajectory is not None:
        joints = result.trajectory.joints
        row["path_length_rad"] = float(np.linalg.norm(np.diff(joints, axis=0), axis=1).sum())
    if result.success:
        rep = ro.replay(path, result.trajectory, result.target, max_motion=0.005)
        row["replay_ok"] = bool(
            not rep.penetrations
            and rep.ee_error <= 2e-3 + 1e-9
            and rep.base_position_error < 1e-4
            and rep.base_rotation_error < 1e-3
            and rep.joint_limit_violation == 0.0
        )
        row["replay"] = rep.summary()
    return row


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarise(rows: list[dict], methods: list[str], out: Path) -> dict:
    """Per method: success on the feasible scenes, times, path length, attitude, replay."""
    scenes = sorted({r["scene"] for r in rows})
    feasible = {r["scene"] for r in rows if r["success"]}
    table = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m and r["scene"] in scenes]
        ok = [r for r in mine if r["success"]]
        table[m] = {
            "scenes": len(mine),
            "solved": len(ok),
            "success_rate_feasible": len(ok) / len(feasible) if feasible else None,
            "median_time_s": _percentile([r["time_s"] for r in mine], 50),
            "p90_time_s": _percentile([r["time_s"] for r in mine], 90),
            "median_path_length_rad": _percentile([r["path_length_rad"] for r in ok], 50),
            "median_attitude_final_deg": _percentile([r["attitude_final_deg"] for r in ok], 50),
            "replay_passed": sum(bool(r["replay_ok"]) for r in ok),
        }
    summary = {
        "scenes": len(scenes),
        "feasible": len(feasible),
        "machine": cpu_model(),
        "methods": table,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    lines = [
        f"{len(scenes)} scenes, {len(feasible)} feasible (solved by some method); {cpu_model()}",
        "",
        "| method | solved / feasible | median time | p90 time | median path [rad] | "
        "median final attitude [deg] | replay passed |",
        "|---|---|---|---|---|---|---|",
    ]

    def f(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    for m, t in table.items():
        lines.append(
            f"| {m} | {t['solved']} / {len(feasible)} | {f(t['median_time_s'], '.2f')} s | "
            f"{f(t['p90_time_s'], '.2f')} s | {f(t['median_path_length_rad'], '.2f')} | "
            f"{f(t['median_attitude_final_deg'], '.2f')} | {t['replay_passed']} / "
            f"{t['solved']} |"
        )
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
        names = list(table)
        rates = [table[m]["success_rate_feasible"] or 0.0 for m in names]
        axes[0].bar(names, rates, color="#1f77b4")
        axes[0].set_ylim(0, 1)
        axes[0].set_ylabel("solved / feasible")
        for m in names:
            times = sorted(r["time_s"] for r in rows if r["method"] == m and r["success"])
            axes[1].plot(times, np.arange(1, len(times) + 1), label=m)
        axes[1].set_xscale("log")
        axes[1].set_xlabel("planning time [s]")
        axes[1].set_ylabel("scenes solved within")
        axes[1].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "suite.png", dpi=120)
        plt.close(fig)
    except ImportError:  # pragma: no cover - matplotlib is in the viz extra
        pass
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=Path, default=HERE / "scenes")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--budget", type=float, default=10.0, help="[s] per scene and method")
    parser.add_argument("--label-factor", type=float, default=10.0)
    parser.add_argument("--limit", type=int, help="only the first N scenes")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    parser.add_argument("--resume", action="store_true")
    args = parser.parse_args()
    files = sorted(args.scenes.glob("*.toml"))[: args.limit]
    if not files:
        sys.exit(f"no scenes in {args.scenes}: run benchmarks/suite/generate.py first")
    args.out.mkdir(parents=True, exist_ok=True)
    log = args.out / "results.jsonl"
    rows = []
    if args.resume and log.is_file():
        rows = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    elif log.is_file():
        log.unlink()
    done = {(r["scene"], r["method"], r["budget_s"]) for r in rows}
    todo = [(f, m, args.budget) for f in files for m in args.methods]
    with log.open("a", encoding="utf-8") as sink:
        for i, (path, method, budget) in enumerate(todo):
            if (path.stem, method, budget) in done:
                continue
            row = run_one(path, method, budget)
            rows.append(row)
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            print(
                f"[{i + 1}/{len(todo)}] {path.stem} {method}: {row['status']} in "
                f"{row['time_s']:.2f} s (replay {row['replay_ok']})",
                flush=True,
            )
        unsolved = [
            f for f in files if not any(r["scene"] == f.stem and r["success"] for r in rows)
        ]
        label_budget = args.budget * args.label_factor
        for path in unsolved:  # the feasibility label: auto with the long budget
            if (path.stem, "auto", label_budget) in done:
                continue
            row = run_one(path, "auto", label_budget)
            row["method"] = "label"
            rows.append(row)
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            print(f"[label] {path.stem}: {row['status']} in {row['time_s']:.1f} s", flush=True)
    summarise(rows, list(args.methods), args.out)
    print((args.out / "summary.md").read_text(encoding="utf-8"))


if __name__ == "__main__":
    main()
