"""Pose targets: success of OVF on a grid of hand orientations at the scenes' default targets.

For the bundled UR5 and Panda scenes, the target orientation is the initial orientation of the
end-effector frame turned by each angle about each world axis (x, y, z); for the planar 3-DoF
arm (no obstacles, the stiffness-guard start of the tests) the hand angle is the initial one
plus each angle. Every success of the 3D scenes is replayed by the independent oracle
(``tests/replay_oracle.py``: position and orientation of its own end effector, penetrations).

    python benchmarks/pose_targets.py [--angles 15 30 45 60 90] [--out table.md]

Prints a table (markdown) and, with ``--out``, writes it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import cpu_model

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import replay_oracle as ro  # noqa: E402

from ovf_pin import FreeFloatingRobot, Scenario, State, load_scenario, make_planner  # noqa: E402
from ovf_pin.orientation import rotation_from_rpy  # noqa: E402

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def spatial_rows(name: str, angles: list[float]) -> list[dict]:
    """One row per axis and angle for a bundled 3D scene."""
    path = ROOT / "scenarios" / f"{name}.toml"
    scenario = load_scenario(path)
    desc = ro.read_scenario(path)
    model = ro.OracleModel(desc.mount, desc.boxes)
    r0 = scenario.robot.ee_rotation(scenario.initial.q)
    rows = []
    for axis, direction in AXES.items():
        for angle in angles:
            turn = pin.exp3(math.radians(angle) * np.array(direction))
            rpy = tuple(pin.rpy.matrixToRpy(turn @ r0))
            planner = make_planner("ovf", scenario, target_orientation=rpy)
            t0 = time.perf_counter()
            result = planner.plan()
            elapsed = time.perf_counter() - t0
            row = {
                "scene": name, "axis": axis, "angle": angle, "status": result.status.value,
                "steps": result.steps, "time_s": elapsed,
                "orientation_deg": result.extras.get("orientation_error_deg"),
                "position_mm": None, "oracle": None,
            }  # fmt: skip
            if result.trajectory is not None:
                row["position_mm"] = 1e3 * float(
                    np.linalg.norm(result.trajectory.ee[-1] - result.target)
                )
            if result.success:
                report = ro.replay(path, result.trajectory, result.target, model=model,
                                   max_motion=0.005)  # fmt: skip
                turned = math.degrees(
                    np.linalg.norm(pin.log3(rotation_from_rpy(rpy) @ report.ee_rotation.T))
                )
                row["oracle"] = (
                    report.penetrations == () and report.ee_error <= 2e-3 and turned <= 2.0
                )
            rows.append(row)
            print(_line(row), flush=True)
    return rows


def planar_rows(angles: list[float]) -> list[dict]:
    """The planar 3-DoF arm turning its hand by ±angle [deg] on the way to P_T."""
    robot = FreeFloatingRobot(ROOT / "urdf" / "planar_3dof.urdf")
    q0 = robot.configuration([0, 0, 0], [0.9, -2.3, 0.6])
    scenario = Scenario(robot, State(q0, np.zeros(robot.nv)), [], 0.0)
    r0 = robot.ee_rotation(q0)
    yaw0 = math.atan2(r0[1, 0], r0[0, 0])
    rows = []
    for sign in (1.0, -1.0):
        for angle in angles:
            planner = make_planner(
                "ovf", scenario, target_orientation=(yaw0 + sign * math.radians(angle),)
            )
            t0 = time.perf_counter()
            result = planner.plan(np.array([1.2, 0.3]))
            row = {
                "scene": "planar_3dof", "axis": "z", "angle": sign * angle,
                "status": result.status.value, "steps": result.steps,
                "time_s": time.perf_counter() - t0,
                "orientation_deg": result.extras.get("orientation_error_deg"),
                "position_mm": 1e3 * float(
                    np.linalg.norm(result.trajectory.ee[-1] - result.target)
                ) if result.trajectory is not None else None,
                "oracle": None,
            }  # fmt: skip
            rows.append(row)
            print(_line(row), flush=True)
    return rows


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _line(row: dict) -> str:
    oracle = {None: "-", True: "passed", False: "FAILED"}[row["oracle"]]
    return (
        f"| {row['scene']} | {row['axis']} | {row['angle']:g} | {row['status']} | {row['steps']} "
        f"| {_fmt(row['position_mm'], '.3f')} | {_fmt(row['orientation_deg'], '.2f')} "
        f"| {row['time_s']:.2f} | {oracle} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", type=float, nargs="+", default=[15, 30, 45, 60, 90])
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    head = (
        "| scene | axis | angle [deg] | status | steps | position error [mm] "
        "| orientation error [deg] | time [s] | oracle |\n|---|---|---|---|---|---|---|---|---|"
    )
    print(head)
    rows = spatial_rows("ur5_satellite", args.angles) + spatial_rows("panda_satellite", args.angles)
    rows += planar_rows(args.angles)
    by_scene: dict[str, list[int]] = {}
    for row in rows:
        solved = by_scene.setdefault(row["scene"], [0, 0])
        solved[0] += row["status"] == "success"
        solved[1] += 1
    summary = ", ".join(f"{k} {a} / {b}" for k, (a, b) in by_scene.items())
    text = "\n".join([head, *(_line(r) for r in rows), "", f"solved: {summary}; {cpu_model()}"])
    print(f"\nsolved: {summary}")
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
