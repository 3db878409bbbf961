"""The satellite's attitude change is reported with every plan (final and largest).

Expected values: the paper's case-1 final yaw ψ_s = 0.268 rad (Section 4.3), and, in 3D, the
rotation angle of each quaternion relative to the first, computed here from the quaternion
product alone.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ovf_pin import load_scenario, make_planner
from ovf_pin.cli import main


def _angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """Rotation angle [rad] of q0^-1 q1 (x, y, z, w), by the Hamilton product."""
    x0, y0, z0, w0 = q0 / np.linalg.norm(q0)
    x1, y1, z1, w1 = q1 / np.linalg.norm(q1)
    # conj(q0) * q1
    w = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    x = w0 * x1 - x0 * w1 - y0 * z1 + z0 * y1
    y = w0 * y1 + x0 * z1 - y0 * w1 - z0 * x1
    z = w0 * z1 - x0 * y1 + y0 * x1 - z0 * w1
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def test_case1_reports_the_papers_yaw():
    """Case 1 ends with ψ = 0.268 rad = 15.4 deg; the largest rotation is at least that."""
    result = make_planner("ovf", load_scenario("case1")).plan()
    figures = result.attitude_figures()
    assert figures["attitude_final_deg"] == pytest.approx(math.degrees(0.2681), abs=0.01)
    yaw = result.trajectory.base_pose[:, 2]
    assert figures["attitude_max_deg"] == pytest.approx(
        math.degrees(np.max(np.abs(yaw - yaw[0]))), abs=1e-12
    )


def test_spatial_attitude_is_the_rotation_angle_from_the_start():
    """UR5: every row's rotation equals the angle of q_0^-1 q_k."""
    result = make_planner("ovf", load_scenario("ur5_satellite")).plan()
    quats = result.trajectory.q[:, 3:7]
    angles = np.array([_angle(quats[0], qk) for qk in quats])
    np.testing.assert_allclose(result.trajectory.attitude_change(), angles, atol=1e-9)
    figures = result.attitude_figures()
    assert figures["attitude_final_deg"] == pytest.approx(math.degrees(angles[-1]), abs=1e-7)
    assert figures["attitude_max_deg"] == pytest.approx(math.degrees(angles.max()), abs=1e-7)


def test_json_and_printout_report_the_attitude(capsys):
    """--json has attitude_final_deg / attitude_max_deg; the printout has an attitude line."""
    assert main(["plan", "case1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["attitude_final_deg"] == pytest.approx(15.36, abs=0.01)
    assert main(["plan", "case1"]) == 0
    out = capsys.readouterr().out
    assert "attitude     15.363 deg at the end" in out
    assert main(["plan", "case1", "--target", "5", "5", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["attitude_final_deg"] is None


def test_map_rows_and_summary_report_the_attitude(tmp_path, capsys):
    """Each map row has the rotation; δ within an attitude bound counts those rows alone."""
    from ovf_pin.study import read_results

    out = tmp_path / "m"
    code = main(
        ["map", "case1", "--grid", "4", "--jobs", "1", "--out", str(out), "--no-progress",
         "--no-plot", "--attitude-limit", "20"]
    )  # fmt: skip
    assert code == 0
    assert "δ within 20 deg" in capsys.readouterr().out
    rows = read_results(out / "results.csv")
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    solved = [r for r in rows.values() if r["status"] == "success"]
    assert solved and all(r["attitude_max_deg"] for r in solved)
    free = summary["targets"] - summary["inside_safe_zones"]
    within = sum(float(r["attitude_max_deg"]) <= 20.0 for r in solved)
    assert summary["delta_attitude"] == pytest.approx(within / free)
    assert summary["max_attitude_max_deg_success"] == pytest.approx(
        max(float(r["attitude_max_deg"]) for r in solved)
    )
    assert main(["map", "case1", "--attitude-limit", "-1"]) == 2
