"""Cost of one planning step next to its floor: the bare Pinocchio/Coal calls it needs.

In ONE process, for case 1 and the 3D scenario (``scenarios/spatial_demo.toml``):

* OVF step: a case-1 plan with the γ set forced (OVF's default target) divided by its steps;
  floor: 4 x (``pin.aba`` + ``pin.integrate``) (the RK4 of the dynamics), one
  ``pin.computeDistances`` over the scenario's GeometryModel, ``pin.crba``,
  ``pin.computeJointJacobians`` and n + 1 frame Jacobians (the arm joints and the end
  effector), timed here at the initial state.
* OVF lock step: 32 such runs advanced together (``OVFPlanner.plan_many``, what
  ``ovf-pin map`` does), the time per run and step (same floor).
* APF step: the same with the APF planner (same floor).
* RRT extension: the growth of a tree divided by its samples (one sample = one extension
  attempt); floor: what one extension calls, per sub-step 2 x ``pin.crba`` (G at the middle
  and end), one ``pin.integrate`` and one ``pin.computeDistances``, times the mean number of
  sub-steps per sample counted in a separate, instrumented growth.

Ratios are printed first (step / floor: what the Python around the calls costs); absolute
times and the machine after. A planner not available for the 3D scenario prints "n/a".

    python benchmarks/step_cost.py [--repeats 5] [--vertices 3000]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from _common import cpu_model

from ovf_pin import load_scenario, make_planner
from ovf_pin.errors import OvfPinError

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {
    "case1": "case1",
    "3D": str(ROOT / "scenarios" / "spatial_demo.toml"),
    "UR5": str(ROOT / "scenarios" / "ur5_satellite.toml"),
}


def _median_call(fn, number: int = 2000, repeats: int = 7) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls of fn() [s]."""
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - start) / number)
    return statistics.median(out)


def field_floor(scenario) -> float:
    """Bare calls of one OVF/APF step [s] at the initial state."""
    robot = scenario.robot
    model = robot.model
    data = model.createData()
    gmodel = scenario.checker.geometry_model
    gdata = pin.GeometryData(gmodel)
    q = np.array(scenario.initial.q, dtype=float)
    v = np.zeros(model.nv)
    tau = np.zeros(model.nv)
    dq = np.full(model.nv, 1e-3)
    frames = [model.getFrameId(model.names[robot.joint_id(k)]) for k in range(robot.n_joints)]
    frames = [f for f in frames if f < len(model.frames)]
    ee = model.getFrameId(robot.ee_frame)
    frame_ids = [*frames[: robot.n_joints], ee]
    local = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def step() -> None:
        for _ in range(4):
            pin.aba(model, data, q, v, tau)
            pin.integrate(model, q, dq)
        pin.computeDistances(model, data, gmodel, gdata, q)
        pin.crba(model, data, q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in frame_ids:
            pin.getFrameJacobian(model, data, f, local)

    return _median_call(step, number=500)


def rrt_floor_per_substep(scenario) -> float:
    """Bare calls of one RRT sub-step [s]: 2 x crba, integrate, computeDistances."""
    model = scenario.robot.model
    data = model.createData()
    gmodel = scenario.checker.geometry_model
    gdata = pin.GeometryData(gmodel)
    q = np.array(scenario.initial.q, dtype=float)
    step = np.full(model.nv, 1e-3)

    def substep() -> None:
        pin.crba(model, data, q)
        pin.crba(model, data, q)
        pin.integrate(model, q, step)
        pin.computeDistances(model, data, gmodel, gdata, q)

    return _median_call(substep)


def field_step(name: str, scenario, repeats: int) -> tuple[float, int] | None:
    """Median time per step [s] of a plan to the default target with a forced γ set."""
    target = scenario.default_target
    m = len(scenario.obstacles)
    try:
        overrides = {"gamma": [-1] * m} if name == "ovf" else {}
        planner = make_planner(name, scenario, **overrides)
        result = planner.plan(target)
    except OvfPinError:
        return None
    if result.steps <= 0:
        return None
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        r = planner.plan(target)
        times.append((time.perf_counter() - start) / max(r.steps, 1))
    return statistics.median(times), result.steps


def lockstep_step(scenario, repeats: int, slots: int = 32) -> float | None:
    """Median time per run and step [s] of ``slots`` OVF runs advanced in lock step.

    All go to the default target with γ forced as in :func:`field_step`
    (``OVFPlanner.plan_many``).
    """
    target = scenario.default_target
    try:
        planner = make_planner("ovf", scenario, gamma=[-1] * len(scenario.obstacles))
        first = planner.plan_many([target] * slots, slots=slots)
    except OvfPinError:
        return None
    steps = sum(r.steps for r in first)
    if steps <= 0:
        return None
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        planner.plan_many([target] * slots, slots=slots)
        times.append((time.perf_counter() - start) / steps)
    return statistics.median(times)


def rrt_extension(scenario, vertices: int, repeats: int) -> tuple[float, float]:
    """(median time per sample [s], mean sub-steps per sample) of a tree growth."""
    counter = make_planner("rrt", scenario, vertices=vertices, seed=0, goal_bias=0.0)
    kernel = counter._kernel()
    kernel._calls = None  # count through the Python sub-steps (the compiled edges make the same)
    calls = [0]
    inner = kernel.substep

    def counted(*args):
        calls[0] += 1
        return inner(*args)

    kernel.substep = counted
    tree = counter.build()
    substeps = calls[0] / tree.samples
    times = []
    for seed in range(repeats):
        planner = make_planner("rrt", scenario, vertices=vertices, seed=seed, goal_bias=0.0)
        start = time.perf_counter()
        t = planner.build()
        times.append((time.perf_counter() - start) / t.samples)
    return statistics.median(times), substeps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--vertices", type=int, default=3000, help="RRT tree size")
    args = parser.parse_args()
    rows = []  # (scenario, what, step [s] or None, floor [s], note)
    for label, source in SCENARIOS.items():
        scenario = load_scenario(source)
        make_planner("rrt", scenario, vertices=20, seed=0).build()  # compiled-kernel warm-up
        floor = field_floor(scenario)
        for name in ("ovf", "apf"):
            out = field_step(name, scenario, args.repeats)
            note = f"{out[1]} steps" if out else "not available"
            rows.append((label, f"{name.upper()} step", out[0] if out else None, floor, note))
        per_run = lockstep_step(scenario, max(1, args.repeats // 2))
        rows.append((label, "OVF lock step", per_run, floor, "per run and step, 32 runs together"))
        per_sample, substeps = rrt_extension(scenario, args.vertices, args.repeats)
        rrt_floor = substeps * rrt_floor_per_substep(scenario)
        rows.append(
            (label, "RRT extension", per_sample, rrt_floor, f"{substeps:.2f} sub-steps/sample")
        )
    print("step / floor (median; floor = the bare Pinocchio/Coal calls of that step)")
    for label, what, step, floor, _ in rows:
        ratio = "n/a" if step is None else f"{step / floor:5.1f}"
        print(f"  {label:6s} {what:14s} {ratio:>6s}")
    print("absolute times [us]")
    for label, what, step, floor, note in rows:
        shown = "n/a" if step is None else f"{step * 1e6:8.1f}"
        print(f"  {label:6s} {what:14s} step {shown:>8s}  floor {floor * 1e6:7.1f}  ({note})")
    print(
        f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"pin {pin.__version__}, coal {coal.__version__}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
