"""The OVF end games: the paper's, unchanged by default, and the smooth one."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from field_reference import StepContext, ovf_field

from ovf_pin.cli import main
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners import make_planner
from ovf_pin.planners.ovf import (
    SMOOTH_RADIUS,
    SMOOTH_REST_RATE,
    OVFOptions,
    attractive_force,
    smooth_attractive_force,
)
from ovf_pin.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
GAINS = (10.0, 70.0, 1.0)  # g_A1, g_A2 [1/m], g_A3 of Section 4.3


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


@pytest.fixture(scope="module")
def plans(case1):
    """The case-1 default-target plan with each end game."""
    return {game: make_planner("ovf", case1, end_game=game).plan() for game in ("paper", "smooth")}


def _perturbed(scenario, delta):
    q0 = np.array(scenario.initial.q, dtype=float)
    q0[scenario.robot.nbq :] += delta
    return dataclasses.replace(scenario, initial=dataclasses.replace(scenario.initial, q=q0))


# ---------------------------------------------------------------------------- the paper's
def test_default_is_the_paper_plan(case1, plans):
    """Default options (end_game "paper", no rest rule) give the paper's case-1 plan."""
    options = make_planner("ovf", case1).options
    assert options.end_game == "paper" and options.rest_tolerance() is None
    res = plans["paper"]
    assert res.success and res.steps == 396
    np.testing.assert_allclose(res.final_joints, [0.1356, -1.8510], atol=5e-5)
    assert res.final_base[2] == pytest.approx(0.2681, abs=5e-5)
    # ... and that plan ends in mid-flight, which is what the smooth end game removes
    assert np.abs(res.trajectory.joint_rates[-1]).max() > 1.0


# ---------------------------------------------------------------------------- the smooth one
def test_smooth_ends_at_rest_within_epsilon(plans):
    """Smooth: success, final distance < ε, final joint rates within the rest tolerance."""
    res = plans["smooth"]
    assert res.success
    eps = make_planner("ovf", load_scenario("case1"), end_game="smooth").options.epsilon
    assert np.linalg.norm(res.final_ee - res.target) < eps
    assert np.abs(res.trajectory.joint_rates[-1]).max() <= SMOOTH_REST_RATE
    assert "at rest" in res.message


def test_smooth_does_not_orbit_and_lowers_peak_rate(plans):
    """Smooth: no overshoot inside r_s (the paper orbits) and a lower peak joint rate.

    Passes are local minima of |P_T - P_ee| after the first entry into the ball.
    """

    def passes(res):
        d = np.linalg.norm(res.trajectory.ee - res.target, axis=1)
        inside = d[int(np.argmax(d < SMOOTH_RADIUS)) :]
        return int(np.sum((inside[1:-1] < inside[:-2]) & (inside[1:-1] < inside[2:])))

    assert passes(plans["paper"]) >= 2
    assert passes(plans["smooth"]) == 0
    peak = {k: float(np.abs(r.trajectory.joint_rates).max()) for k, r in plans.items()}
    assert peak["smooth"] < peak["paper"]


def test_smooth_end_state_is_not_chaotic(case1):
    """Smooth: 8 perturbations of θ(0) by up to 1e-12 rad end within 1e-6 rad of each other.

    The paper's end states over 3 of them spread far more (> 1e-4 rad).
    """
    rng = np.random.default_rng(3)
    deltas = [rng.uniform(-1e-12, 1e-12, 2) for _ in range(8)]

    def end(game, delta):
        return make_planner("ovf", _perturbed(case1, delta), end_game=game).plan()

    smooth = [end("smooth", d) for d in deltas]
    assert all(r.success for r in smooth)
    ends = np.array([r.final_joints for r in smooth])
    assert np.abs(ends - ends[0]).max() < 1e-6
    paper = np.array([end("paper", d).final_joints for d in deltas[:3]])
    assert np.abs(paper - paper[0]).max() > 1e-4


def test_velocity_term_is_the_documented_law(case1, plans):
    """Inside r_s, field(θ̇) - field(0) = J_D^# (-g_v K T_d w J_D θ̇), the documented law.

    J_D(P_ee) comes from the reference kinematics, J_D^# from numpy's pseudo-inverse.
    """
    sc = case1
    planner = make_planner("ovf", sc, end_game="smooth", end_sigma=0.0, end_lambda=0.0)
    o = planner.options
    res = plans["smooth"]
    traj = res.trajectory
    d = np.linalg.norm(traj.ee - res.target, axis=1)
    j = int(np.argmax(d < 0.6 * SMOOTH_RADIUS))  # well inside the ball, still moving
    q, v = traj.q[j], traj.v[j]
    field = ovf_field(planner, res.extras["gamma"], planner.axes(res.target))
    frame = planner._kernel.evaluate(q)
    err = res.target - frame.ee
    rho = float(np.linalg.norm(err))
    blocks = planner._kernel.blocks(frame.ee, res.target)

    def rates(vel):
        return field(StepContext(j, frame, blocks, frame.ee, err, rho, vel))

    theta_dot = v[sc.robot.nb :]
    assert np.abs(theta_dot).max() > 0.1
    jac = sc.robot.kinematics(q).generalized_jacobian(None)
    k = o.g_A1 * (math.exp(-o.g_A2 * o.end_radius) + o.g_A3) / o.end_radius
    c = k * o.end_damping * (1.0 - rho / o.end_radius)
    expected = np.linalg.pinv(jac) @ (-o.g_v * c * (jac @ theta_dot))
    np.testing.assert_allclose(rates(v) - rates(np.zeros_like(v)), expected, rtol=1e-8)


# ---------------------------------------------------------------------------- the attraction
@pytest.mark.parametrize("dim", [2, 3])
def test_smooth_attraction_continuous_at_radius_and_zero_at_target(dim):
    """F_A is the paper's outside r_s, continuous at r_s, linear in e inside, zero at P_T."""
    rng = np.random.default_rng(dim)
    u = rng.normal(size=dim)
    u /= np.linalg.norm(u)
    r_s = 0.05
    outside = smooth_attractive_force(1.5 * r_s * u, False, *GAINS, r_s)
    np.testing.assert_allclose(outside, attractive_force(1.5 * r_s * u, False, *GAINS))
    above = smooth_attractive_force((r_s * (1 + 1e-9)) * u, False, *GAINS, r_s)
    below = smooth_attractive_force((r_s * (1 - 1e-9)) * u, False, *GAINS, r_s)
    np.testing.assert_allclose(above, below, atol=1e-6)
    f_rs = GAINS[0] * (math.exp(-GAINS[1] * r_s) + GAINS[2])  # eq. (24) magnitude at r_s
    assert np.linalg.norm(above) == pytest.approx(f_rs, rel=1e-6)
    half = smooth_attractive_force(0.5 * r_s * u, False, *GAINS, r_s)
    np.testing.assert_allclose(half, 0.5 * f_rs * u, rtol=1e-12)
    np.testing.assert_array_equal(smooth_attractive_force(np.zeros(dim), False, *GAINS, r_s), 0)
    tiny = smooth_attractive_force(1e-9 * u, False, *GAINS, r_s)
    assert np.linalg.norm(tiny) < 1e-6
    np.testing.assert_array_equal(smooth_attractive_force(0.5 * r_s * u, True, *GAINS, r_s), 0)


def test_smooth_attraction_rejects_bad_radius():
    """A non-positive r_s is refused, naming it."""
    with pytest.raises(PlanningInputError, match="end_radius"):
        smooth_attractive_force([0.01, 0.0], False, *GAINS, 0.0)


# ---------------------------------------------------------------------------- options
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("end_game", "fast"),
        ("end_game", 1.0),
        ("end_radius", 0.0),
        ("end_radius", -0.1),
        ("end_damping", -0.01),
        ("end_sigma", -1.0),
        ("end_lambda", -1.0),
        ("rest_rate", 0.0),
        ("rest_rate", "slow"),
    ],
)
def test_bad_end_game_options_name_the_option(key, value):
    """Bad values give a PlanningInputError that names the option."""
    with pytest.raises(PlanningInputError, match=key):
        OVFOptions.from_mapping({key: value})


def test_rest_rate_overrides_the_smooth_default():
    """rest_rate given: it is the success bound; none: the smooth default or the paper's."""
    assert OVFOptions(end_game="smooth").rest_tolerance() == SMOOTH_REST_RATE
    assert OVFOptions(end_game="smooth", rest_rate=0.2).rest_tolerance() == 0.2
    assert OVFOptions(rest_rate=0.2).rest_tolerance() == 0.2
    assert OVFOptions().rest_tolerance() is None


def test_end_game_from_scenario_file_and_cli(tmp_path, capsys):
    """The smooth end game runs from ``[planner.ovf]`` in a file and from ``--set``.

    ``--set end_game=bogus`` exits 2 with a message naming the option.
    """
    text = (REPO / "scenarios" / "case1.toml").read_text(encoding="utf-8")
    urdf = REPO / "urdf" / "planar_2dof.urdf"
    text = text.replace('urdf = "../urdf/planar_2dof.urdf"', f"urdf = '{urdf}'")
    path = tmp_path / "smooth.toml"
    path.write_text(text + '\n[planner.ovf]\nend_game = "smooth"\n', encoding="utf-8")
    assert make_planner("ovf", load_scenario(path)).options.end_game == "smooth"
    for argv in ([str(path)], ["case1", "--set", "end_game=smooth"]):
        assert main(["plan", *argv, "--json"]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["success"] and "at rest" in doc["message"]
    assert main(["plan", "case1", "--set", "end_game=bogus"]) == 2
    err = capsys.readouterr().err
    assert "end_game" in err and "Traceback" not in err
