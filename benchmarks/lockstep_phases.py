"""Where a lock-step run-step goes: the C++ Pinocchio/Coal phases next to the compiled algebra.

In ONE process, for a paper case (default case 3): 32 OVF runs (4 of
the targets the stored map fails on, 8 γ sets each, restarted as they stop) are advanced in
lock step until they are well under way, then each phase of a step is timed alone on that
state, per run:

* the C++ phases of the compiled batch (``ovf_pin/_native/batch.cpp``): the frame phase
  (``computeJointJacobians``, ``crba``, the geometry placements and ``computeDistances``),
  ``aba``, the three RK4 stages (``integrate`` + ``aba`` + ``dIntegrate``) and ``integrate``;
* the compiled field and RKMK algebra between them (numba);

and then whole lock steps (``LockstepField._drive``, runs restarted as they stop). The
ratio step / C++ phases is what the algebra and the driving add to the Pinocchio/Coal work;
the C++ phases alone bound how fast a map of a given number of run-steps can be, bit for bit:

    python benchmarks/lockstep_phases.py [--scenario case3] [--run-steps 77.6e6 --cores 2]

``--run-steps`` (a map's total, e.g. the ``total_steps`` column of its ``results.csv``
summed) prints that bound for the map in minutes on ``--cores`` cores.
"""

from __future__ import annotations

import argparse
import csv
import platform
import statistics
import time
from pathlib import Path

import numpy as np
from _common import cpu_model

from ovf_pin import _native, load_scenario, make_planner
from ovf_pin.planners import _lockstep as L

ROOT = Path(__file__).resolve().parents[1]
_FAILED = ("collision", "diverged", "joint_limit", "max_steps")


def _per_run(fn, runs: int, number: int = 300, repeats: int = 7) -> float:
    """Median over repeats of the time of one fn() call divided by runs [s]."""
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - start) / number / runs)
    return statistics.median(out)


def _failing_targets(scenario: str, k: int) -> list[np.ndarray]:
    """k targets that OVF fails on in the stored map ``results/paper/<scenario>_ovf``.

    A map's cost is its failing targets (every γ set runs to its end): their runs wander
    near the obstacles, where the distance queries take more GJK iterations than at the start.
    """
    path = ROOT / "results" / "paper" / f"{scenario}_ovf" / "results.csv"
    if not path.exists():
        raise SystemExit(f"no stored map {path}: give a paper case (case1, case2, case3)")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] in _FAILED]
    rows = rows[:: max(1, len(rows) // k)][:k]
    return [np.array([float(r["x"]), float(r["y"])]) for r in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="case3", help="case1, case2 or case3")
    parser.add_argument("--warm-up", type=int, default=300, help="driver calls before timing")
    parser.add_argument("--run-steps", type=float, default=None)
    parser.add_argument("--cores", type=int, default=2)
    args = parser.parse_args()
    if _native.load() is None:
        raise SystemExit("the compiled batch is not available (see OVF_PIN_NATIVE)")
    sc = load_scenario(args.scenario)
    planner = make_planner("ovf", sc)
    slots = 32
    eng = planner._lockstep_engine(slots)
    eng._allocate(slots)
    points = [planner.check_target(p) for p in _failing_targets(args.scenario, 4)]
    entries = [eng._target(i, p) for i, p in enumerate(points)]
    act = np.arange(slots, dtype=np.int64)

    def restart_stopped() -> None:
        for s in act:
            if eng.code[s] != L._GO:
                e = entries[s % 4]
                eng._start(s, e, e.sets[(s // 4) % len(e.sets)])
                eng.code[s] = L._GO

    for s in act:
        e = entries[s % 4]
        eng._start(s, e, e.sets[(s // 4) % len(e.sets)])
    for _ in range(args.warm_up):  # under way: past the first steps of every run
        eng._drive(act)
        restart_stopped()

    b, nb, a = eng._batch, eng._robot.nb, eng.a
    # The frame phase's GJK queries start from the previous step's result, so the phase is
    # timed over a recorded sequence of states (as a run meets them), not on one state.
    record = []
    while len(record) < 200:
        eng._drive(act, max_steps=1)
        restart_stopped()
        record.append(eng.q.copy())
    q_now = eng.q.copy()

    def frames_along() -> None:
        for q in record:
            eng.q[:] = q
            b.frames(act)

    dt = float(planner.options.t_RK)
    j0 = eng.j.copy()
    vs0 = eng.vs.copy()

    def step_slots() -> None:
        L._step_slots(eng._law, act, *eng._step_args)
        eng.j[:] = j0

    def stage_next() -> None:
        eng.vs[:] = vs0
        L._stage_next(act, eng.jr, nb, eng.vs, eng.v, a[1], 0.5 * dt, eng.k2, eng.o, eng.bad)

    cpp = {
        "frames (cjj, crba, distances)": _per_run(frames_along, slots * len(record), 3, 5),
        "frames at one state (GJK warm start exact)": _per_run(lambda: b.frames(act), slots),
        "aba": _per_run(lambda: b.aba(act), slots),
        "3 x stage (integrate, aba, dIntegrate)": 3 * _per_run(lambda: b.stage(act, 2), slots),
        "integrate": _per_run(lambda: b.integrate(act), slots),
    }
    algebra = {
        "select + gather": _per_run(
            lambda: (
                L._select(act, eng.dist_all, eng._first, eng._count, eng.best),
                L._gather(act, eng.best, eng.p1_all, eng.p2_all, eng.p1, eng.p_d),
            ),
            slots,
        ),
        "frame algebra (G, J_D, λ_min)": _per_run(
            lambda: L._frames(
                act, eng.jfull, eng.mass, nb, eng._kernel._rows, eng.jac, eng.inertia
            ),
            slots,
        ),
        "field (_step_slots)": _per_run(step_slots, slots),
        "RKMK stages": _per_run(
            lambda: L._stage_first(act, eng.v, a[0], 0.5 * dt, eng.o, eng.vs), slots
        )
        + 2 * _per_run(stage_next, slots),
    }
    algebra["RKMK stages"] += _per_run(
        lambda: L._stage_last(
            act, eng.jr, nb, eng.vs, eng.v, eng.k2, eng.k3, *a, dt, eng.dq, eng.v_next, eng.bad
        ),
        slots,
    )
    eng.vs[:] = vs0
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < 10.0:
        steps += eng._drive(act)
        restart_stopped()
    step = (time.perf_counter() - start) / (steps * slots)
    eng.q[:] = q_now
    b.frames(act)
    floor = sum(t for name, t in cpp.items() if not name.startswith("frames at one"))
    print(f"{args.scenario}: one lock-step run-step, {slots} runs, OVF")
    print(f"  step / C++ phases: {step / floor:.2f} (the algebra and the driving add the rest)")
    print(f"  step {step * 1e6:.1f} us, C++ phases {floor * 1e6:.1f} us per run")
    for name, t in cpp.items():
        print(f"    C++  {name:40s} {t * 1e6:6.2f} us")
    for name, t in algebra.items():
        print(f"    alg  {name:40s} {t * 1e6:6.2f} us")
    if args.run_steps:
        per_core = args.run_steps / args.cores
        print(
            f"  a map of {args.run_steps:.3g} run-steps on {args.cores} cores: "
            f"{per_core * step / 60:.1f} min at this step, "
            f"{per_core * floor / 60:.1f} min for the C++ phases alone"
        )
    print(f"machine: {cpu_model()}, {platform.python_version()}")


if __name__ == "__main__":
    main()
