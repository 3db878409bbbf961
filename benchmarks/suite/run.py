"""Run the real-arm suite: every scene with every method; a table and a plot of the results.

    python benchmarks/suite/generate.py                      # the scenes (once per machine)
    python benchmarks/suite/run.py [--budget 10] [--methods ovf apf rrt auto] [--resume]
    python benchmarks/suite/run.py --methods ompl_fixed ompl_rrt ompl_kpiece --label-factor 0

Per scene and method: status, planning time, joint-space path length, the satellite's final
and largest rotation, and for every success the independent replay (``tests/replay_oracle``:
zero-momentum base re-integrated in its own model, real meshes against the real boxes and the
satellite). RRT is the goal-biased tree (``goal_bias`` 0.1, at most 20 000 vertices, stopped
at the budget); ``auto`` gets the budget. With the ``[ompl]`` extra: ``ompl_fixed`` is the
fixed-base OMPL baseline (:mod:`ovf_pin.planners.ompl_fixed`: RRTConnect with the satellite
held, the budget its time limit; its row records ``collides_after_replay`` and
``miss_after_replay_m`` of the path replayed with the base reacting, and the oracle's verdict
on that replay; it never counts as a success), ``ompl_rrt`` and ``ompl_kpiece`` OMPL's control
RRT and KPIECE1 with the zero-momentum propagator (:mod:`ovf_pin.planners.ompl_control`, the
budget their time limit). A scene is feasible when any method solved it, or a labelling run of
``auto`` with ``--label-factor`` times the budget did (0: no labelling runs). Results are appended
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

METHODS = ("ovf", "apf", "rrt", "rrt_ovf", "auto", "ompl_fixed", "ompl_rrt", "ompl_kpiece")


def _planner(method: str, scenario, budget: float):
    from ovf_pin import make_planner

    if method == "rrt":
        return make_planner(
            "rrt", scenario, goal_bias=0.1, vertices=20_000, time_limit=budget, seed=0
        )
    if method == "rrt_ovf":
        return make_planner("rrt_ovf", scenario, time_limit=budget, seed=0)
    if method == "auto":
        return make_planner("auto", scenario, budget=budget, seed=0)
    if method.startswith("ompl_"):
        kind = method.removeprefix("ompl_")
        return make_planner("ompl_control", scenario, kind=kind, time_limit=budget, seed=0)
    return make_planner(method, scenario)


def run_one(path: Path, method: str, budget: float) -> dict:
    """Plan one scene with one method; the row of results.jsonl."""
    from ovf_pin import load_scenario

    scenario = load_scenario(path)
    if method == "ompl_fixed":
        return run_fixed(path, scenario, budget)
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


def run_fixed(path: Path, scenario, budget: float) -> dict:
    """The fixed-base OMPL baseline on one scene; its replay with the base reacting."""
    from ovf_pin.planners.ompl_fixed import FixedBaseOptions, plan_fixed_base

    t0 = time.perf_counter()
    result = plan_fixed_base(scenario, options=FixedBaseOptions(time_limit=budget))
    elapsed = time.perf_counter() - t0
    row = {
        "scene": path.stem,
        "method": "ompl_fixed",
        "budget_s": budget,
        "status": result.status,
        "success": False,  # a fixed-base plan does not solve the free-floating problem
        "fixed_base_path": result.status == "success",
        "time_s": elapsed,
        "message": result.message,
        "planned_by": "ompl_fixed",
        "attitude_final_deg": result.base_rotation_deg if result.replayed else None,
        "attitude_max_deg": None,
        "path_length_rad": None,
        "replay_ok": None,
        **result.summary(),
    }
    if result.replayed is not None:
        joints = result.joint_path
        row["path_length_rad"] = float(np.linalg.norm(np.diff(joints, axis=0), axis=1).sum())
        row["attitude_max_deg"] = result.replayed.attitude_figures()["attitude_max_deg"]
        rep = ro.replay(path, result.replayed, result.target, max_motion=0.005)
        row["oracle_penetrates_after_replay"] = bool(rep.penetrations)
        row["oracle_max_depth_m"] = rep.max_depth
        row["oracle_miss_after_replay_m"] = rep.ee_error
        row["replay"] = rep.summary()
    return row


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def _fixed_summary(rows: list[dict]) -> dict:
    """The fixed-base baseline: paths found, and what the reacting base makes of them."""
    paths = [r for r in rows if r["fixed_base_path"]]
    misses = [r["miss_after_replay_m"] for r in paths]
    return {
        "scenes": len(rows),
        "no_ik": sum(r["status"] == "no_ik" for r in rows),
        "fixed_base_paths": len(paths),
        "collides_after_replay": sum(bool(r["collides_after_replay"]) for r in paths),
        "oracle_penetrates_after_replay": sum(
            bool(r.get("oracle_penetrates_after_replay")) for r in paths
        ),
        "miss_above_2mm": sum(m > 2e-3 for m in misses),
        "median_miss_m": _percentile(misses, 50),
        "max_miss_m": max(misses, default=None),
        "median_time_s": _percentile([r["time_s"] for r in rows], 50),
    }


def _fixed_line(t: dict) -> str:
    med = "-" if t["median_miss_m"] is None else f"{t['median_miss_m'] * 1e3:.0f} mm"
    top = "-" if t["max_miss_m"] is None else f"{t['max_miss_m'] * 1e3:.0f} mm"
    return (
        f"ompl_fixed: {t['fixed_base_paths']} / {t['scenes']} fixed-base paths "
        f"({t['no_ik']} without a collision-free fixed-base IK solution); replayed with the "
        f"base reacting, {t['collides_after_replay']} collide (checker, enlarged obstacles), "
        f"{t['oracle_penetrates_after_replay']} penetrate a real box or the satellite (oracle), "
        f"{t['miss_above_2mm']} miss the target by more than 2 mm (median {med}, max {top})"
    )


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
    fixed = [r for r in rows if r["method"] == "ompl_fixed" and r["scene"] in scenes]
    if fixed:
        summary["ompl_fixed"] = _fixed_summary(fixed)
        (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
        lines += ["", _fixed_line(summary["ompl_fixed"])]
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
        if args.label_factor <= 0:
            unsolved = []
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
