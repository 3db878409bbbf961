"""The retiming table and the case-1 verification under model error.

Every planner on every reference scenario is retimed time-optimally; the case-1 OVF plan
(t_f = 20 s) is verified in closed loop. Writes results/flyable_plans/: retime.md and
verify*.json, .png.

Run: python benchmarks/retime_verify.py [--samples 100]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ovf_pin.planners import make_planner
from ovf_pin.planners.shortcut import shortcut
from ovf_pin.retime import retime
from ovf_pin.scenario import load_scenario
from ovf_pin.verify import VerifyOptions, plot_verification, verify

OUT = Path(__file__).resolve().parent.parent / "results" / "flyable_plans"
CASES = [(c, m) for c in ("case1", "case2", "case3") for m in ("ovf", "apf", "rrt")]
CASES.append(("spatial_demo", "rrt"))


def retime_table() -> str:
    rows = [
        "| scenario | planner | plan status | path | pieces | T* [s] | peak rate / limit "
        "[rad/s] | peak torque / limit [N m] | start/end rates | retime time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, method in CASES:
        sc = load_scenario(case)
        kw = {"vertices": 3000} if method == "rrt" else {}
        planner = make_planner(method, sc, **kw)
        result = planner.plan()
        traj = result.trajectory
        extra = ""
        if method == "rrt":
            short = shortcut(planner, traj, result.target)
            traj = short.trajectory
            extra = f" (shortcut {short.length_before:.2f} -> {short.length_after:.2f} rad)"
        start = time.perf_counter()
        res = retime(sc.robot, traj)
        elapsed = time.perf_counter() - start
        lim = res.limits
        rates = ", ".join(
            f"{r:.2f}/{v:g}" for r, v in zip(res.peak_rate, lim.velocity, strict=True)
        )
        torques = ", ".join(
            f"{t:.2f}/{e:g}" for t, e in zip(res.peak_torque, lim.effort, strict=True)
        )
        out = res.trajectory
        ends = max(np.abs(out.joint_rates[0]).max(), np.abs(out.joint_rates[-1]).max())
        rows.append(
            f"| {case} | {method}{extra} | {result.status.value} | {res.path_kind} | "
            f"{res.stops} | {res.duration_s:.4f} | {rates} | {torques} | {ends:g} | "
            f"{elapsed:.1f} |"
        )
        print(rows[-1], flush=True)
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--skip-table", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.skip_table:
        (OUT / "retime.md").write_text(
            "# Rest-to-rest time-optimal retiming within the URDF limits\n\n"
            "RRT: 3000 vertices, seed 0, shortcut with seed 0. Limits of the bundled URDFs: "
            "100 rad/s and 100 N m per joint; TOPP-RA runs with 2 % margin and refines its "
            "grid until interval midpoints are within the limits too.\n\n" + retime_table() + "\n",
            encoding="utf-8",
        )
    sc = load_scenario("case1")
    result = make_planner("ovf", sc).plan()
    for name, t_f, sigma, payload in (
        ("verify_case1_tf20_sigma0.1", 20.0, 0.1, 0.0),
        ("verify_case1_tf20_sigma0", 20.0, 0.0, 0.0),
        ("verify_case1_tf20_payload2kg", 20.0, 0.0, 2.0),
    ):
        plan = retime(sc.robot, result.trajectory, t_f)
        samples = args.samples if sigma > 0 else 1
        start = time.perf_counter()
        res = verify(
            sc, plan, result.target, VerifyOptions(samples=samples, sigma=sigma, payload=payload)
        )
        doc = res.to_dict()
        doc["wall_time_s"] = time.perf_counter() - start
        (OUT / f"{name}.json").write_text(json.dumps(doc, indent=2), encoding="utf-8")
        plot_verification(res, OUT / f"{name}.png")
        m = doc["miss_m"]
        print(
            f"{name}: miss p5 {m['p5'] * 1e3:.2f} p50 {m['p50'] * 1e3:.2f} p95 "
            f"{m['p95'] * 1e3:.2f} max {m['max'] * 1e3:.2f} mm, nominal "
            f"{doc['nominal']['miss_m'] * 1e3:.3f} mm, clearance real min "
            f"{doc['min_clearance_real_m']['min'] * 1e3:.2f} mm, {doc['wall_time_s']:.0f} s",
            flush=True,
        )


if __name__ == "__main__":
    main()
