"""Satellite attitude modes: success and attitude change per mode (the table of docs/attitude.md).

Scenes:

* ``planar_3dof``: the planar 3-DoF arm (``urdf/planar_3dof.urdf``) among case 1's obstacles,
  started at θ = (1.3, -2.5, -0.4) rad with the base pose 0, g_u = 20 N m s/rad; targets: a
  7 × 7 grid x 0.55-0.85 m, y -0.45-0.15 m, and a few farther ones (:data:`FAR_TARGETS`);
* ``ur5_satellite`` and ``panda_satellite``: the bundled scenes' default targets.

Modes: ``free``, ``minimize``, ``hold`` 5°, 1° (and 0.5° on the planar scene), all with OVF
(``plan_many`` over a scene's targets), and ``target``: for every target that ``free``
reaches, the satellite's final attitude of the free plan turned by +6° and by -6° about the
world z axis, OVF with ``attitude = "target"`` (default tolerance 1°), and ``auto`` (OVF, APF,
then the ``shooting`` planner; not with ``--no-auto``) where OVF misses.

For each scene and mode: the success rate, the median final and largest satellite rotation
from its start over the successes [deg], the median final attitude error of ``target``'s
successes [deg], the median planning time [s] (compilation excluded; a ``plan_many`` run's
share of its batch) and the statuses of the failures. Every success on a 3D scene is replayed
by the independent oracle (``tests/replay_oracle.py``: its own zero-momentum base, mesh
collisions, joint limits); it passes without a penetration or a joint out of range, within
2 mm of the target and with its satellite attitude within :data:`ORACLE_ROTATION_DEG` of the
plan's at every sample.

    python benchmarks/attitude.py [--out results.json] [--scenes planar_3dof ur5_satellite]
        [--no-auto]

Prints the markdown table to stdout and progress lines to stderr; ``--out`` writes the table
rows and every run as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from _common import cpu_model

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import replay_oracle as ro  # noqa: E402

from ovf_pin import FreeFloatingRobot, Scenario, State, load_scenario, make_planner  # noqa: E402

#: The planar scene's targets beyond the grid [m]: case 1's P_T and five across the workspace
#: (the grid holds the docs' and tests' P_T = [0.7, 0.05]).
FAR_TARGETS = ((1.0, -0.25), (1.2, 0.1), (0.95, 0.35), (0.45, 0.55), (1.1, -0.4), (0.4, -0.6))
#: The turn of the free plan's final attitude that ``target`` asks for [deg].
TURN_DEG = 6.0
#: The oracle's verdict on a 3D success: no penetration, within ε of the target, and its own
#: satellite attitude within this of the plan's at every sample [deg].
ORACLE_ROTATION_DEG = 0.05


class Oracle:
    """The independent replay (``tests/replay_oracle.py``) of a bundled 3D scene's plans."""

    def __init__(self, name: str):
        self.path = ROOT / "scenarios" / f"{name}.toml"
        desc = ro.read_scenario(self.path)
        self.model = ro.OracleModel(desc.mount, desc.boxes)

    def check(self, result: Any) -> dict[str, Any]:
        """The replay's figures of a successful plan and its verdict (``passed``)."""
        report = ro.replay(
            self.path, result.trajectory, result.target, model=self.model, max_motion=0.005
        )
        rotation = math.degrees(report.base_rotation_error)
        return {
            "passed": bool(
                report.penetrations == ()
                and report.joint_limit_violation <= 1e-9
                and report.ee_error <= 0.002 + 1e-9
                and rotation <= ORACLE_ROTATION_DEG
            ),
            "penetrations": len(report.penetrations),
            "ee_error_m": float(report.ee_error),
            "base_rotation_error_deg": rotation,
        }


def planar_scene() -> tuple[Scenario, np.ndarray]:
    """The planar 3-DoF arm among case 1's obstacles (field planners: g_u = 20), its targets."""
    case1 = load_scenario("case1")
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0.0, 0.0, 0.0], [1.3, -2.5, -0.4])
    gain = {"g_u": 20.0}  # [N m s/rad]
    scenario = Scenario(
        robot, State(q0, np.zeros(robot.nv)), case1.obstacles, case1.safe_zone,
        name="planar_3dof", planner_options={"ovf": gain, "apf": gain},
    )  # fmt: skip
    xs, ys = np.linspace(0.55, 0.85, 7), np.linspace(-0.45, 0.15, 7)
    grid = [(x, y) for x in xs for y in ys]
    return scenario, np.array(grid + list(FAR_TARGETS))


def spatial_scene(name: str) -> tuple[Scenario, np.ndarray]:
    """A bundled 3D scene and its default target (1, 3)."""
    scenario = load_scenario(name)
    return scenario, np.array([scenario.default_target])


def modes(planar: bool) -> list[tuple[str, dict[str, Any]]]:
    """(label, OVF options) of the modes run with ``plan_many``."""
    out: list[tuple[str, dict[str, Any]]] = [("free", {}), ("minimize", {"attitude": "minimize"})]
    for limit in (5.0, 1.0, 0.5) if planar else (5.0, 1.0):
        out.append((f"hold {limit:g}°", {"attitude": "hold", "attitude_limit_deg": limit}))
    return out


def turned_rpy_deg(scenario: Scenario, q_final: np.ndarray, turn_deg: float) -> list[float]:
    """``final_attitude_rpy_deg`` of the satellite at q_final turned by turn_deg about world z."""
    rot = scenario.robot.base_rotation(q_final)
    if scenario.robot.dim == 2:
        return [math.degrees(math.atan2(rot[1, 0], rot[0, 0])) + turn_deg]
    turned = pin.exp3(np.array([0.0, 0.0, math.radians(turn_deg)])) @ rot
    return [math.degrees(a) for a in pin.rpy.matrixToRpy(turned)]


def run_record(scene: str, mode: str, method: str, result: Any, **more: Any) -> dict[str, Any]:
    """One run as a JSON-ready dict."""
    figures = result.attitude_figures()
    return {
        "scene": scene,
        "mode": mode,
        "method": method,
        "planned_by": result.extras.get("planned_by", result.method),
        "target": [float(x) for x in result.target],
        "status": result.status.value,
        "attitude_final_deg": figures["attitude_final_deg"],
        "attitude_max_deg": figures["attitude_max_deg"],
        "attitude_error_deg": result.extras.get("attitude_error_deg"),
        "planning_time_s": float(result.planning_time_s),
        "message": result.message,
        **more,
    }


def progress(text: str) -> None:
    """A progress line on stderr (stdout is the table)."""
    print(text, file=sys.stderr, flush=True)


def run_scene(name: str, with_auto: bool) -> list[dict[str, Any]]:
    """Every mode on one scene: the runs."""
    scenario, targets = planar_scene() if name == "planar_3dof" else spatial_scene(name)
    oracle = Oracle(name) if scenario.robot.dim == 3 else None

    def record(mode: str, method: str, result: Any, **more: Any) -> dict[str, Any]:
        if oracle is not None and result.success:
            more["oracle"] = oracle.check(result)
        return run_record(name, mode, method, result, **more)

    runs: list[dict[str, Any]] = []
    free_results: list[Any] = []
    for label, options in modes(scenario.robot.dim == 2):
        planner = make_planner("ovf", scenario, **options)
        planner.plan(targets[0])  # compile (not timed) before the batch
        t0 = time.perf_counter()
        results = planner.plan_many(targets)
        wall = time.perf_counter() - t0
        if label == "free":
            free_results = results
        runs += [record(label, "ovf", r) for r in results]
        solved = sum(r.success for r in results)
        progress(f"{name} {label}: {solved}/{len(results)} success ({wall:.1f} s)")
    for turn in (TURN_DEG, -TURN_DEG):
        for target, free in zip(targets, free_results, strict=True):
            if not free.success:
                continue
            rpy = turned_rpy_deg(scenario, free.trajectory.q[-1], turn)
            options = {"attitude": "target", "final_attitude_rpy_deg": rpy}
            result = make_planner("ovf", scenario, **options).plan(target)
            runs.append(record("target", "ovf", result, turn_deg=turn, rpy_deg=rpy))
            line = f"{name} target {turn:+g}° at {np.round(target, 3).tolist()}: ovf "
            line += f"{result.status.value} ({result.planning_time_s:.2f} s)"
            if with_auto:  # auto's first stage is this OVF run: rerun only where it failed
                if not result.success:
                    auto = make_planner("auto", scenario, methods=("ovf", "apf"), budget=0.0,
                                        **options)  # fmt: skip
                    result = auto.plan(target)
                    line += f", auto {result.status.value} by {result.extras['planned_by']} "
                    line += f"({result.planning_time_s:.2f} s)"
                runs.append(record("target", "auto", result, turn_deg=turn, rpy_deg=rpy))
            progress(line)
    return runs


def _median(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.median(kept)) if kept else None


def table_rows(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per scene, mode and method: success and medians over the successes."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for run in runs:
        groups.setdefault((run["scene"], run["mode"], run["method"]), []).append(run)
    rows = []
    for (scene, mode, method), group in groups.items():
        ok = [r for r in group if r["status"] == "success"]
        failures = Counter(r["status"] for r in group if r["status"] != "success")
        replayed = [r["oracle"]["passed"] for r in ok if "oracle" in r]
        rows.append(
            {
                "scene": scene,
                "mode": mode,
                "method": method,
                "runs": len(group),
                "success": len(ok),
                "median_attitude_final_deg": _median([r["attitude_final_deg"] for r in ok]),
                "median_attitude_max_deg": _median([r["attitude_max_deg"] for r in ok]),
                "median_attitude_error_deg": _median([r["attitude_error_deg"] for r in ok]),
                "median_planning_time_s": _median([r["planning_time_s"] for r in group]),
                "failures": dict(failures.most_common()),
                "oracle_passed": sum(replayed) if replayed else None,
            }
        )
    return rows


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table of docs/attitude.md."""
    lines = [
        "| scene | mode | planner | success | final [deg] | max [deg] | error to R_T [deg] "
        "| time [s] | failures | oracle |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "-"
        passed = r["oracle_passed"]
        oracle = "-" if passed is None else f"{passed}/{r['success']}"
        lines.append(
            f"| {r['scene']} | {r['mode']} | {r['method']} | {r['success']}/{r['runs']} "
            f"({100.0 * r['success'] / r['runs']:.0f} %) "
            f"| {_fmt(r['median_attitude_final_deg'], '.2f')} "
            f"| {_fmt(r['median_attitude_max_deg'], '.2f')} "
            f"| {_fmt(r['median_attitude_error_deg'], '.3f')} "
            f"| {_fmt(r['median_planning_time_s'], '.3f')} | {fails} "
            f"| {oracle} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=["planar_3dof", "ur5_satellite", "panda_satellite"],
        choices=["planar_3dof", "ur5_satellite", "panda_satellite"],
    )
    parser.add_argument(
        "--no-auto",
        action="store_true",
        help="target with OVF only (not auto: OVF, APF, shooting), under a minute instead of 20",
    )
    parser.add_argument("--out", type=Path, help="write the rows and every run (JSON)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    runs: list[dict[str, Any]] = []
    for name in args.scenes:
        runs += run_scene(name, not args.no_auto)
    rows = table_rows(runs)
    text = markdown(rows)
    print(text)
    print(
        f"\nMedians over the successes (time: over all runs); {cpu_model()}; "
        f"{time.perf_counter() - t0:.0f} s in all."
    )
    if args.out:
        doc = {"machine": cpu_model(), "rows": rows, "runs": runs}
        args.out.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
