"""A field planner defined here, in a test file, plans through the package's engine.

``Pull`` is a resolved-rate attraction toward the target (no repulsion) with a stop rule of
its own: one compiled law, its parameters, one class. It plans with ``plan()``, in lock-step
batches and in a map (``study.run_map``) with no change to the package; the physics of its
plans is checked against Pinocchio directly (zero momentum, fixed centre of mass).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from ovf_pin import Scenario, Status, load_scenario
from ovf_pin.backends import LocalBackend
from ovf_pin.planners import REGISTRY, make_planner
from ovf_pin.planners._field import FieldPlanner
from ovf_pin.planners._kernel import jd_at, pinv_into
from ovf_pin.planners.field_law import GO, LAW_STOP, field_law
from ovf_pin.scenario import TargetGrid
from ovf_pin.study import run_map

GAVE_UP = LAW_STOP + 7


@field_law
def pull_law(
    s, j, jac, ee, target, error, dist, m_d, p_r, p_d, columns, best, pair_link, ends,
    centres_g, centers, rotations, halves, gammas, axes, v, nb, ee_columns, par, ratio,
    rec_ee, rec_dist, aux, out, work,
):  # fmt: skip
    """θ̇_cmd = J_D^+ (gain · (P_T - P_ee)), capped in speed; stop after par[1] steps."""
    if j >= par[1]:
        aux[s] = dist
        return GAVE_UP
    dim = ee.shape[1]
    n = out.shape[0]
    jd = work[: dim * n].reshape((dim, n))
    f = work[dim * n : dim * n + dim]
    scale = par[0] if dist < par[2] else par[0] * par[2] / dist  # at most gain · 0.05 m/s
    for r in range(dim):
        f[r] = scale * error[r]
    out[:] = 0.0
    jd_at(jac[s], ee[s], ee_columns, jd)
    pinv_into(jd, ee_columns, f, 1e-3, 1e-3, out, work[dim * n + 4 * dim :])
    return GO


class Pull(FieldPlanner):
    """Resolved-rate pull toward the target; gives up after ``give_up`` steps."""

    name = "pull"
    law = pull_law

    def __init__(self, scenario, options=None, give_up: int = 100_000, **overrides):
        super().__init__(scenario, options, **overrides)
        self._par = np.array([20.0, float(give_up), 0.05])

    def law_stop(self, code, aux, j, ee):
        """GAVE_UP: the step budget of the law ran out."""
        assert code == GAVE_UP
        return Status.MAX_STEPS, f"pull gave up at step {j}, {aux:.4f} m away", {"pulled": j}


@pytest.fixture(scope="module")
def free_case1():
    """Case 1's arm without obstacles."""
    case1 = load_scenario("case1")
    return Scenario(case1.robot, case1.initial, (), 0.0, default_target=case1.default_target)


def _momentum_and_com(scenario, trajectory):
    """max |h_G| / max |M v| over the states, and max |c - c_0| [m], from Pinocchio directly.

    |M(q) v| (the generalised momentum of the motion) scales the momentum check.
    """
    model = scenario.robot.model
    data = model.createData()
    h_max, scale, c_max = 0.0, 0.0, 0.0
    c0 = None
    for q, v in zip(trajectory.q, trajectory.v, strict=True):
        h = pin.computeCentroidalMomentum(model, data, q, v)
        h_max = max(h_max, float(np.linalg.norm(h.vector)))
        scale = max(scale, float(np.linalg.norm(pin.crba(model, data, q) @ v)))
        c = pin.centerOfMass(model, data, q).copy()
        c0 = c if c0 is None else c0
        c_max = max(c_max, float(np.linalg.norm(c - c0)))
    return h_max / scale, c_max


def test_a_field_planner_of_a_test_file_reaches_the_target_with_zero_momentum(free_case1):
    """plan(): success within ε; every state has zero momentum and the same CoM."""
    result = Pull(free_case1).plan()
    assert result.status is Status.SUCCESS, result.message
    assert result.method == "pull"
    error = np.linalg.norm(result.trajectory.ee[-1] - free_case1.default_target)
    assert error < 0.002
    assert result.trajectory.base_pose[-1][2] != pytest.approx(0.0, abs=1e-3)  # it turned
    h_rel, c_max = _momentum_and_com(free_case1, result.trajectory)
    assert h_rel < 1e-6 and c_max < 1e-6  # RK4 truncation (test_ovf: 1e-4, 1e-5 m)


def test_its_own_stop_code_becomes_its_status_and_batches_give_the_same_runs(free_case1):
    """The law's stop code reaches law_stop; a batch of targets gives plan()'s results."""
    planner = Pull(free_case1, give_up=40)
    stopped = planner.plan()
    assert stopped.status is Status.MAX_STEPS and stopped.steps == 40
    assert stopped.message.startswith("pull gave up at step 40")
    assert stopped.extras["pulled"] == 40
    t0 = free_case1.default_target
    targets = [t0, t0 + np.array([0.1, 0.05]), t0 + np.array([-0.2, 0.1])]
    batch = Pull(free_case1).plan_many(targets, slots=2)
    for target, many in zip(targets, batch, strict=True):
        one = Pull(free_case1).plan(target)
        assert many.status is one.status and many.steps == one.steps
        np.testing.assert_array_equal(many.trajectory.q, one.trajectory.q)


def test_it_runs_in_a_map_by_its_registry_name(tmp_path, monkeypatch):
    """Registered by name, a 3 x 3 map of case 1 plans every target as plan() does."""
    monkeypatch.setitem(REGISTRY, "pull", Pull)
    scenario = load_scenario("case1")
    grid = TargetGrid(np.array([0.6, -0.6]), np.array([1.4, 0.2]), (3, 3))
    summary = run_map(
        scenario, "pull", tmp_path / "map", grid=grid, backend=LocalBackend(jobs=1),
        progress=False, plot=False,
    )  # fmt: skip
    assert summary["targets"] == 9
    rows = [
        line.split(",")
        for line in (tmp_path / "map" / "results.csv").read_text().splitlines()[1:]
    ]
    header = (tmp_path / "map" / "results.csv").read_text().splitlines()[0].split(",")
    status, x, y = header.index("status"), header.index("x"), header.index("y")
    planner = make_planner("pull", scenario)
    for row in rows:
        target = np.array([float(row[x]), float(row[y])])
        assert row[status] == planner.plan(target).status.value
    assert json.loads((tmp_path / "map" / "summary.json").read_text())["method"] == "pull"
