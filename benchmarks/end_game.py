"""The paper's OVF end game and the smooth one, side by side.

For each scenario and each ``end_game`` ("paper", "smooth"):
    * the default-target plan: status, steps, final distance and joint rates;
    * distinct end states over 40 perturbations of θ(0) (uniform in ±1e-12 rad per joint,
      seeded): end states count as distinct when their joints differ by more than 1e-9 rad
      (greedy clustering in the max norm), plus the spread (largest difference) of θ_end;
    * peak joint rate and peak torque u = g_u (θ̇_des - θ̇) of eq. (33) along the raw plan
      (θ̇_des recomputed from the field of the plan's γ set at every stored state; where the
      stiffness guard sub-steps a step, the step-start value), and after time-optimal
      rest-to-rest retiming (:func:`ovf_pin.retime.retime`, URDF limits);
    * δ of eq. (34) on a small grid (same area as the scenario's grid), one process.

Writes results/flyable_plans/end_game.md and end_game.json; the maps go to
results/flyable_plans/end_game_maps/<scenario>_<end game>/ (recomputed on every run).

    python benchmarks/end_game.py [--scenarios case1 ...] [--samples 40] [--no-maps]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from _common import cpu_model

from ovf_pin import __version__, load_scenario
from ovf_pin.backends import LocalBackend
from ovf_pin.planners import make_planner
from ovf_pin.planners._kernel import norm
from ovf_pin.retime import retime
from ovf_pin.scenario import BUNDLED_SCENARIOS, TargetGrid
from ovf_pin.study import run_map

OUT = Path(__file__).resolve().parent.parent / "results" / "flyable_plans"
SCENARIOS = BUNDLED_SCENARIOS
END_GAMES = ("paper", "smooth")
#: Map grid per scenario (points per axis): small, so that the whole run stays short.
GRIDS = {
    "case1": (12, 12),
    "case2": (12, 12),
    "case3": (6, 6),  # 2^6 γ sets per failing target
    "spatial_demo": (4, 4, 2),
    "spatial_wall": (4, 4, 2),
    "ur5_satellite": (4, 4, 2),
    "panda_satellite": (4, 4, 2),
}
DISTINCT_TOL = 1e-9  # [rad]
BALL = 0.05  # [m]: passes by P_T are counted inside this distance (r_s of the smooth end game)
PERTURBATION = 1e-12  # [rad]
SEED = 12


#: Half sizes of the map area around the default target of a scenario without a [grid] [m].
AROUND_TARGET = np.array([0.15, 0.15, 0.1])


def _grid(scenario: Any, name: str) -> TargetGrid:
    """The scenario's grid area, or a box around its default target, with a small shape."""
    grid = scenario.grid
    if grid is None:
        p_t = np.asarray(scenario.default_target, dtype=float)
        half = AROUND_TARGET[: p_t.shape[0]]
        return TargetGrid(p_t - half, p_t + half, GRIDS[name])
    return TargetGrid(grid.lower, grid.upper, GRIDS[name])


def _area(grid: TargetGrid) -> str:
    return " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(grid.lower, grid.upper, strict=True))


def _raw_peaks(planner: Any, result: Any) -> tuple[float, float]:
    """Peak |θ̇| [rad/s] and peak |u| [N m] of eq. (33) along the raw plan.

    The field is re-evaluated at every state by the tests' reference loop
    (``tests/field_reference.py``).
    """
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from field_reference import StepContext, ovf_field

    traj = result.trajectory
    rates = float(np.abs(traj.joint_rates).max())
    gammas = result.extras.get("gamma") or result.extras.get("closest_gamma")
    field = ovf_field(planner, gammas, planner.axes(result.target))
    kernel = planner._kernel
    nb = planner.scenario.robot.nb
    g_u = planner.options.g_u
    peak_u = 0.0
    for j in range(result.steps):  # the torque held over step j -> j + 1
        q, v = traj.q[j], traj.v[j]
        frame = kernel.evaluate(q)
        err = result.target - frame.ee
        ctx = StepContext(
            j, frame, kernel.blocks(frame.ee, result.target), frame.ee, err, norm(err), v
        )
        out = field(ctx)
        if isinstance(out, tuple):
            break
        peak_u = max(peak_u, float(np.abs(g_u * (out - v[nb:])).max()))
    return rates, peak_u


def _passes(result: Any) -> tuple[int, float]:
    """Passes by P_T once within :data:`BALL` of it, and the largest distance after the first.

    A pass is a local minimum of |P_T - P_ee| (the end effector went by and turned back); the
    distance is in [m], 0 without a pass.
    """
    d = np.linalg.norm(result.trajectory.ee - result.target, axis=1)
    if not np.any(d < BALL):
        return 0, 0.0
    inside = d[int(np.argmax(d < BALL)) :]
    minima = np.flatnonzero((inside[1:-1] < inside[:-2]) & (inside[1:-1] <= inside[2:])) + 1
    if minima.size == 0:
        return 0, 0.0
    return int(minima.size), float(inside[minima[0] :].max())


def _perturbed(scenario: Any, delta: np.ndarray) -> Any:
    q0 = np.array(scenario.initial.q, dtype=float)
    q0[scenario.robot.nbq :] += delta
    return dataclasses.replace(scenario, initial=dataclasses.replace(scenario.initial, q=q0))


def _distinct(ends: list[np.ndarray], tol: float) -> int:
    reps: list[np.ndarray] = []
    for e in ends:
        if not any(float(np.abs(e - r).max()) <= tol for r in reps):
            reps.append(e)
    return len(reps)


def _chaos(scenario: Any, end_game: str, samples: int) -> dict[str, Any]:
    rng = np.random.default_rng(SEED)
    n = scenario.robot.n_joints
    ends, steps, statuses = [], [], []
    for _ in range(samples):
        delta = rng.uniform(-PERTURBATION, PERTURBATION, n)
        res = make_planner("ovf", _perturbed(scenario, delta), end_game=end_game).plan()
        ends.append(res.trajectory.joints[-1].copy())
        steps.append(res.steps)
        statuses.append(res.status.value)
    arr = np.array(ends)
    spread = float(max(np.abs(arr - e).max() for e in arr))
    return {
        "samples": samples,
        "distinct_end_states": _distinct(ends, DISTINCT_TOL),
        "distinct_end_states_1e-6": _distinct(ends, 1e-6),
        "theta_end_spread_rad": spread,
        "steps_min": int(min(steps)),
        "steps_max": int(max(steps)),
        "status_counts": {s: statuses.count(s) for s in sorted(set(statuses))},
    }


def _plan_row(name: str, end_game: str, samples: int, maps: bool) -> dict[str, Any]:
    sc = load_scenario(name)
    planner = make_planner("ovf", sc, end_game=end_game)
    t0 = time.perf_counter()
    res = planner.plan()
    row: dict[str, Any] = {
        "scenario": name,
        "end_game": end_game,
        "status": res.status.value,
        "steps": res.steps,
        "final_distance_m": float(np.linalg.norm(res.trajectory.ee[-1] - res.target)),
        "final_rate_rad_s": float(np.abs(res.trajectory.joint_rates[-1]).max()),
        "min_clearance_m": float(res.min_clearance_m),
        "final_joints": res.trajectory.joints[-1].tolist(),
        "plan_time_s": time.perf_counter() - t0,
    }
    row["peak_rate_raw"], row["peak_torque_raw"] = _raw_peaks(planner, res)
    row["passes"], row["overshoot_m"] = _passes(res)
    t0 = time.perf_counter()
    timed = retime(sc.robot, res.trajectory)
    row["retime_time_s"] = time.perf_counter() - t0
    row["retime_status"] = timed.status.value
    row["retimed_duration_s"] = float(timed.duration_s)
    row["peak_rate_retimed"] = float(np.max(timed.peak_rate)) if timed.ok else None
    row["peak_torque_retimed"] = float(np.max(timed.peak_torque)) if timed.ok else None
    print(
        f"  {name} {end_game}: plan {row['status']} in {row['steps']} steps, peak rate "
        f"{row['peak_rate_raw']:.1f} rad/s, torque {row['peak_torque_raw']:.0f} N m",
        flush=True,
    )
    t0 = time.perf_counter()
    row["perturbations"] = _chaos(sc, end_game, samples)
    row["perturbation_time_s"] = time.perf_counter() - t0
    print(
        f"  {name} {end_game}: {row['perturbations']['distinct_end_states']} distinct end "
        f"states of {samples}, spread {row['perturbations']['theta_end_spread_rad']:.2e} rad "
        f"({row['perturbation_time_s']:.0f} s)",
        flush=True,
    )
    grid = _grid(sc, name)
    if maps:
        out = OUT / "end_game_maps" / f"{name}_{end_game}"
        if out.exists():
            shutil.rmtree(out)
        t0 = time.perf_counter()
        summary = run_map(
            sc,
            "ovf",
            out,
            grid=grid,
            backend=LocalBackend(1),
            overrides={"end_game": end_game},
            progress=True,
            plot=False,
        )
        row["map_time_s"] = time.perf_counter() - t0
        row["map_grid"] = "x".join(str(s) for s in grid.shape)
        row["map_area_m"] = _area(grid)
        row["map_area_source"] = "scenario [grid]" if sc.grid is not None else "around P_T"
        row["delta"] = summary["delta"]
        row["solved"] = summary["solved"]
        row["free_targets"] = summary["targets"] - summary["inside_safe_zones"]
        row["map_status_counts"] = summary["status_counts"]
        print(
            f"  {name} {end_game}: δ = {row['delta']:.4f} on {row['map_grid']} "
            f"({row['map_time_s']:.0f} s)",
            flush=True,
        )
    return row


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _table(rows: list[dict[str, Any]], samples: int) -> list[str]:
    lines = [
        "| scenario | end game | status, steps | final dist [mm], max rate [rad/s] | passes, "
        "overshoot [mm] | distinct "
        f"end states / {samples} (>1e-9; >1e-6) | θ_end spread [rad] | steps (perturbed) | "
        "peak rate raw / retimed [rad/s] | peak torque raw / retimed [N m] | δ (grid) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = r["perturbations"]
        delta = (
            f"{r['delta']:.4f} ({r['solved']}/{r['free_targets']}, {r['map_grid']})"
            if r.get("delta") is not None
            else "-"
        )
        lines.append(
            f"| {r['scenario']} | {r['end_game']} | {r['status']}, {r['steps']} | "
            f"{r['final_distance_m'] * 1e3:.2f}, {r['final_rate_rad_s']:.3f} | "
            f"{r['passes']}, {r['overshoot_m'] * 1e3:.1f} | "
            f"{p['distinct_end_states']}; {p['distinct_end_states_1e-6']} | "
            f"{p['theta_end_spread_rad']:.1e} | {p['steps_min']}-{p['steps_max']} | "
            f"{r['peak_rate_raw']:.1f} / {_fmt(r['peak_rate_retimed'], '.1f')} | "
            f"{r['peak_torque_raw']:.0f} / {_fmt(r['peak_torque_retimed'], '.1f')} | {delta} |"
        )
    return lines


def _areas(rows: list[dict[str, Any]]) -> list[str]:
    seen: dict[str, str] = {}
    for r in rows:
        if "map_area_m" in r:
            seen[r["scenario"]] = (
                f"{r['map_grid']} over {r['map_area_m']} m ({r['map_area_source']})"
            )
    return ["Map grids (δ):", ""] + [f"- {k}: {v}" for k, v in seen.items()] if seen else []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--no-maps", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = []
    for name in args.scenarios:
        for end_game in END_GAMES:
            print(f"{name}, end game {end_game}", flush=True)
            rows.append(_plan_row(name, end_game, args.samples, not args.no_maps))
    wall = time.perf_counter() - start
    machine = (
        f"{cpu_model()} ({os.cpu_count()} cores, shared with other jobs), Python "
        f"{platform.python_version()}, ovf_pin {__version__}, pin {pin.__version__}; one "
        f"process; {wall:.0f} s in all"
    )
    cmd = "python benchmarks/end_game.py" + (
        "" if args.scenarios == list(SCENARIOS) else " --scenarios " + " ".join(args.scenarios)
    )
    text = [
        "# The paper's OVF end game and the smooth one",
        "",
        f"Made by `{cmd}` (seeded, deterministic but for the wall times). OVF with the paper's",
        'gains; `smooth` = `end_game = "smooth"` with its defaults (r_s = 0.05 m, T_d = 0.02 s,',
        "σ_ε = λ_max = 0.01 m/rad on J_D(P_ee), rest at 0.05 rad/s; ovf_pin/planners/ovf.py).",
        f"Perturbations: {args.samples} runs with θ(0) + U(±{PERTURBATION:g}) rad per joint "
        f"(seed {SEED}); end states distinct beyond {DISTINCT_TOL:g} rad (and 1e-6 rad) in θ.",
        "Passes: local minima of |P_T - P_ee| once it is below 5 cm (the end effector went by",
        "the target and turned back); overshoot: the largest |P_T - P_ee| after the first pass.",
        "Peak torque raw: u = g_u (θ̇_des - θ̇) of eq. (33) at every step of the plan;",
        "retimed: time-optimal rest-to-rest within the URDF limits (`ovf_pin.retime`). δ on a",
        "small grid over the scenario's map area, the same grid for both end games (solved /",
        "free targets). The paper's full 64 x 64 grids of cases 1-3 (Table 3, end game",
        '"paper") are in results/paper/table3.md; a small grid\'s δ is a sample of those.',
        "Where both end games show the same peak rate or torque, it occurs on the approach,",
        "before the end effector enters the ball r_s.",
        "",
        *_table(rows, args.samples),
        "",
        *_areas(rows),
        "",
        f"Machine: {machine}.",
        "",
    ]
    (OUT / "end_game.md").write_text("\n".join(text), encoding="utf-8")
    (OUT / "end_game.json").write_text(
        json.dumps({"rows": rows, "machine": machine, "command": cmd}, indent=1) + "\n",
        encoding="utf-8",
    )
    print("\n".join(text))


if __name__ == "__main__":
    main()
