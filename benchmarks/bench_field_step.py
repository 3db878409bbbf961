"""Cost of one OVF / APF planning step next to its Pinocchio/Coal floor, as ratios.

The floor of one step is the bare library calls it cannot avoid, timed in the same process:
4 x (``pin.aba`` + ``pin.integrate``) for RK4, one ``pin.computeDistances`` (all arm/obstacle
pairs), one ``pin.crba``, one ``pin.computeJointJacobians`` and 1 + m frame Jacobians (P_ee and
the closest point to each of the m obstacles). A step is the time between two consecutive
calls of the field inside the planner's own loop (RK4, kernel, checks, blocking test, field).
Both are timed one step at a time; the minimum and the median over all steps of several plans
are printed (the minimum is robust on a shared, loaded machine).

    python benchmarks/bench_field_step.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ovf_pin import load_scenario, make_planner

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("case1", "case1", "ovf", [1.0, -0.25]),
    ("case1", "case1", "apf", [1.0, -0.25]),
    ("spatial_wall", ROOT / "scenarios" / "spatial_wall.toml", "ovf", None),
    ("spatial_wall", ROOT / "scenarios" / "spatial_wall.toml", "apf", None),
]


def floor_s(scenario, repeats: int = 3000) -> tuple[float, float]:
    """Minimum and median time [s] of the bare calls of one step."""
    robot = scenario.robot
    model = robot.model
    data = model.createData()
    gmodel = scenario.checker.geometry_model
    gdata = pin.GeometryData(gmodel)
    q = np.array(scenario.initial.q)
    v = np.full(robot.nv, 0.01)
    tau = np.zeros(robot.nv)
    dq = np.full(robot.nv, 1e-4)
    frame = model.getFrameId(robot.ee_frame)
    n_jac = 1 + len(scenario.obstacles)
    times = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        for _ in range(4):
            pin.aba(model, data, q, v, tau)
            pin.integrate(model, q, dq)
        pin.computeDistances(model, data, gmodel, gdata, q)
        pin.crba(model, data, q)
        pin.computeJointJacobians(model, data, q)
        for _ in range(n_jac):
            pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        times[i] = time.perf_counter() - start
    return float(times.min()), float(np.median(times))


def step_s(scenario, method: str, target, repeats: int) -> tuple[float, float, int, str]:
    """Minimum and median time [s] of one planning step, the plan's steps and status."""
    kwargs = {"gamma": (-1,) * len(scenario.obstacles)} if method == "ovf" else {}
    planner = make_planner(method, scenario, **kwargs)
    stamps: list[float] = []
    run = planner._run

    def timed_run(target, field):
        def timed(ctx):
            stamps.append(time.perf_counter())
            return field(ctx)

        stamps.append(np.nan)  # no step across two plans
        return run(target, timed)

    planner._run = timed_run
    result = planner.plan(target)  # warm-up (and numba compilation or cache load)
    stamps.clear()
    for _ in range(repeats):
        result = planner.plan(target)
    dt = np.diff(np.array(stamps))
    dt = dt[np.isfinite(dt)]
    return float(dt.min()), float(np.median(dt)), result.steps, result.status.value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    import ovf_pin

    print(f"ovf_pin from {Path(ovf_pin.__file__).parent}")
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    print(
        "                    step [us] min / median   floor [us] min / median   ratio min / median"
    )
    for name, path, method, target in CASES:
        try:
            sc = load_scenario(path)
            s_min, s_med, steps, status = step_s(sc, method, target, args.repeats)
        except Exception as exc:  # e.g. a version of ovf_pin without 3D fields
            print(f"{name:13s} {method}: {type(exc).__name__}: {str(exc)[:60]}")
            continue
        f_min, f_med = floor_s(sc)
        print(
            f"{name:13s} {method}: {s_min * 1e6:8.1f} / {s_med * 1e6:8.1f}      "
            f"{f_min * 1e6:7.1f} / {f_med * 1e6:7.1f}        "
            f"{s_min / f_min:5.2f} / {s_med / f_med:5.2f}   ({steps} steps, {status})"
        )


if __name__ == "__main__":
    main()
