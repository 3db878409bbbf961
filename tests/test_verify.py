"""Tests of closed-loop verification under model error (ovf_pin.verify).

The perturbed model is checked against hand-made inertias (a point-mass payload moves the
system centre of mass by m_p (P_ee - c) / (M + m_p)); tracking on the unperturbed model must
reproduce the plan (miss within ε, at the plan's own final error).
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin.cli import main
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import make_planner
from ovf_pin.retime import retime
from ovf_pin.scenario import load_scenario
from ovf_pin.verify import VerifyOptions, perturbed_robot, plot_verification, verify


@functools.cache
def case1_plan(t_f: float | None = None):
    sc = load_scenario("case1")
    result = make_planner("ovf", sc).plan()
    return sc, result, retime(sc.robot, result.trajectory, t_f)


@functools.cache
def case1_verify(samples: int, sigma: float, payload: float = 0.0, seed: int = 0):
    sc, result, plan = case1_plan()
    opts = VerifyOptions(samples=samples, sigma=sigma, payload=payload, seed=seed)
    return verify(sc, plan, result.target, opts, epsilon=0.002, progress=False)


def test_perturbed_robot_inertias():
    """Scaled masses and inertias, a payload at the end effector, the nominal untouched."""
    robot = load_scenario("case1").robot
    nominal = [(i.mass, i.inertia.copy()) for i in robot.model.inertias]
    nbody = robot.model.njoints - 1
    fm = np.linspace(0.9, 1.1, nbody)
    fi = np.linspace(1.2, 0.8, nbody)
    pert = perturbed_robot(robot, fm, fi, payload=2.0)
    for j in range(1, robot.model.njoints):
        assert robot.model.inertias[j].mass == nominal[j][0]  # nominal unchanged
        if j < robot.model.njoints - 1:
            assert pert.model.inertias[j].mass == pytest.approx(nominal[j][0] * fm[j - 1])
            np.testing.assert_allclose(pert.model.inertias[j].inertia, nominal[j][1] * fi[j - 1])
    q = robot.configuration([0.0, 0.0, 0.3], [0.4, -1.0])
    # The payload: the perturbed system's CoM equals (M c_no_payload + m_p P_ee) / (M + m_p).
    no_payload = perturbed_robot(robot, fm, fi, payload=0.0)
    m0 = no_payload.total_mass
    c0 = pin.centerOfMass(no_payload.model, no_payload.model.createData(), q)
    expected = (m0 * c0[:2] + 2.0 * robot.ee_position(q)) / (m0 + 2.0)
    c = pin.centerOfMass(pert.model, pert.model.createData(), q)
    np.testing.assert_allclose(c[:2], expected, atol=1e-12)
    assert pert.total_mass == pytest.approx(m0 + 2.0)
    assert not np.allclose(pert.reaction(q[4:]), robot.reaction(q[4:]))  # the base reacts
    with pytest.raises(PlanningInputError, match="factors"):
        perturbed_robot(robot, fm[:-1], fi)


def test_sigma_zero_miss_within_epsilon():
    """With σ = 0 every sample is the nominal run and the miss is within ε."""
    _, result, _ = case1_plan()
    res = case1_verify(2, 0.0)
    plan_error = float(np.linalg.norm(result.trajectory.ee[-1] - result.target))
    assert res.nominal.miss <= 0.002
    assert abs(res.nominal.miss - plan_error) < 2e-4  # tracking reproduces the plan
    np.testing.assert_allclose(res.miss, res.nominal.miss, rtol=0, atol=1e-12)
    assert res.to_dict()["within_epsilon"] == 1.0
    assert np.all(res.clearance_real > 0.0)


def test_perturbed_distributions(tmp_path):
    """σ = 10 %: miss, clearance and torque distributions as JSON and a plot; seeded."""
    res = case1_verify(5, 0.1)
    doc = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    miss = doc["miss_m"]
    assert miss["min"] <= miss["p5"] <= miss["p50"] <= miss["p95"] <= miss["max"]
    assert miss["max"] > 2.0 * res.nominal.miss  # model error moves the end effector
    for key in ("min_clearance_real_m", "min_clearance_enlarged_m"):
        assert doc[key]["mean"] is not None
    assert np.all(res.clearance_real >= res.clearance_enlarged)  # real boxes are smaller
    assert np.all(res.peak_torque <= res.effort_limit + 1e-12)  # clipped at the limits
    assert set(doc["peak_torque_nm"]) == {"joint1", "joint2"}
    again = case1_verify(5, 0.1, seed=0)
    np.testing.assert_array_equal(again.miss, res.miss)
    path = plot_verification(res, tmp_path / "verify.png")
    assert path.stat().st_size > 1000


def test_verify_cli(capsys, tmp_path):
    """``ovf-pin verify`` prints one JSON object with the distributions and writes the plot."""
    plot = tmp_path / "v.png"
    code = main(
        ["verify", "case3", "--samples", "2", "--time-optimal", "--json", "--no-progress",
         "--plot", str(plot)]
    )  # fmt: skip
    out, _ = capsys.readouterr()
    doc = json.loads(out)
    assert code == 0
    assert doc["timing"]["status"] == "ok" and doc["verify"]["samples"] == 2
    assert doc["verify"]["miss_m"]["p50"] is not None and plot.stat().st_size > 1000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [(["--samples", "0"], "samples"), (["--plot", "x.txt"], ".png"), (["--sigma", "-1"], "sigma")],
)
def test_verify_cli_bad_input(capsys, argv, needle):
    """Bad Monte-Carlo options exit with 2 and a message naming the option."""
    code = main(["verify", "case3", "--time-optimal", "--no-progress", *argv])
    _, err = capsys.readouterr()
    assert code == 2 and needle in err


def test_plan_verify_flag(capsys):
    """``plan --verify`` adds a 'verify' object to the JSON."""
    code = main(["plan", "case3", "--json", "--time-optimal", "--verify", "--samples", "1",
                 "--no-progress"])  # fmt: skip
    doc = json.loads(capsys.readouterr()[0])
    assert code == 0 and doc["verify"]["samples"] == 1 and doc["timing"]["mode"] == "time_optimal"


def test_bad_plan():
    """A failed retiming cannot be verified."""
    sc, result, _ = case1_plan()
    short = retime(sc.robot, result.trajectory, 1e-3)
    with pytest.raises(PlanningInputError, match="tf_too_short"):
        verify(sc, short, result.target, VerifyOptions(samples=1), progress=False)


@pytest.mark.slow
def test_case1_sigma_10_percent_100_samples():
    """The acceptance run: the case-1 plan (t_f = 20 s) over 100 samples at σ = 10 %."""
    sc, result, plan = case1_plan(20.0)
    res = verify(sc, plan, result.target, VerifyOptions(samples=100, sigma=0.1), progress=False)
    doc = res.to_dict()
    print(json.dumps(doc, indent=1))
    assert len(res.miss) == 100 and np.all(np.isfinite(res.miss))
    assert doc["miss_m"]["p50"] is not None and doc["min_clearance_real_m"]["min"] is not None
    assert res.nominal.miss <= 0.002


def test_failed_plan_is_not_verified(capsys, tmp_path):
    """A failed plan (APF's case-1 local minimum) is not reported "collision-free".

    ``verify`` does not run the Monte-Carlo and says why (exit 1); its ``plan --out`` file says
    the status, and ``verify --traj`` refuses that file (exit 2, naming the status).
    """
    code = main(["verify", "case1", "--method", "apf", "--samples", "1", "--no-progress"])
    out, _ = capsys.readouterr()
    assert code == 1
    assert "did not succeed (local_minimum)" in out and "collision-free" not in out
    path = tmp_path / "apf.csv"
    assert main(["plan", "--method", "apf", "--out", str(path)]) == 1
    capsys.readouterr()
    assert '# status = "local_minimum"' in path.read_text(encoding="utf-8")
    code = main(["verify", "case1", "--traj", str(path), "--samples", "1", "--no-progress"])
    _, err = capsys.readouterr()
    assert code == 2 and "did not succeed (local_minimum" in err


def test_verify_a_successful_trajectory_file(capsys, tmp_path):
    """``verify --traj`` runs the Monte-Carlo on the path of a successful ``plan --out`` file."""
    path = tmp_path / "case3.npz"
    assert main(["plan", "case3", "--time-optimal", "--out", str(path)]) == 0
    capsys.readouterr()
    code = main(
        ["verify", "case3", "--traj", str(path), "--time-optimal", "--samples", "1", "--json",
         "--no-progress"]
    )  # fmt: skip
    doc = json.loads(capsys.readouterr()[0])
    assert code == 0 and doc["plan_status"] == "success" and doc["verify"]["samples"] == 1
