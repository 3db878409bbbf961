"""No tunnelling: the swept motion of a field step can be certified.

The paper's loop checks the states at the steps only; a thin obstacle between two steps is
stepped through. With ``certify_steps`` the motion bound of every body between two steps must
stay below the clearances at both ends, else the attempt ends as ``collision``.
"""

from __future__ import annotations

import numpy as np

from ovf_pin import Box, Scenario, Status, load_scenario
from ovf_pin.planners._field import FieldPlanner
from ovf_pin.planners.field_law import GO, field_law


@field_law
def constant_law(
    s, j, jac, ee, target, error, dist, m_d, p_r, p_d, columns, best, pair_link, ends,
    centres_g, centers, rotations, halves, gammas, axes, v, nb, ee_columns, par, ratio,
    rec_ee, rec_dist, aux, out, work,
):  # fmt: skip
    """θ̇_cmd = par: constant joint rates, whatever the obstacles."""
    for c in range(out.shape[0]):
        out[c] = par[c]
    return GO


class ConstantRates(FieldPlanner):
    """The field loop under constant desired joint rates (a field planner of this file)."""

    name = "constant_rates"
    law = constant_law

    def __init__(self, scenario, rates, **overrides):
        super().__init__(scenario, **overrides)
        self._par = np.asarray(rates, dtype=float)


class _Run:
    """What the test reads of a result: its states and outcome."""

    def __init__(self, result):
        self.status, self.message, self.steps = result.status, result.message, result.steps
        self.q, self.ee = result.trajectory.q, result.trajectory.ee
        self.min_clearance = result.min_clearance_m


def _constant_rates_run(scenario, certify):
    """The engine under constant desired joint rates: the motion ignores the obstacles."""
    rates = np.array([0.0, 20.0])  # [rad/s]: the elbow swings the hand fast
    planner = ConstantRates(scenario, rates, k_step=250, certify_steps=certify)
    return _Run(planner.plan(np.array([-1.0, 0.6])))  # never reached: the run takes 250 steps


def test_thin_wall_is_stepped_through_without_the_certificate_and_caught_with_it():
    """A 0.4 mm wall across the end effector's path between two steps.

    Uncertified: no recorded state touches it (the run does not end as a collision) although
    the end effector's chord between the two steps crosses it. Certified: ``collision`` at
    that step, with the reason.
    """
    case1 = load_scenario("case1")
    robot = case1.robot
    free = Scenario(robot, case1.initial, (), 0.0)
    run = _constant_rates_run(free, certify=False)
    steps = np.diff(run.ee, axis=0)
    j = int(np.argmax(np.linalg.norm(steps, axis=1)))
    move = steps[j]
    assert np.linalg.norm(move) > 2e-3  # [m]: several wall thicknesses per step
    mid = run.ee[j] + 0.5 * move
    # The wall stands on the end effector's chord and reaches outward, away from the last
    # link (which lies on the elbow's side of the tip).
    normal = move / np.linalg.norm(move)
    tip_out = run.ee[j] - robot.points(run.q[j])[-2]
    out = tip_out - (tip_out @ normal) * normal
    out /= np.linalg.norm(out)
    angle = float(np.arctan2(move[1], move[0]))  # wall normal along the motion
    wall = Box.planar(mid + 0.0025 * out, 0.0004, 0.006, angle, "wall")
    walled = Scenario(robot, case1.initial, (wall,), 0.0)
    assert walled.checker.segment_hits(run.ee[j], run.ee[j + 1]) == [True]

    blind = _constant_rates_run(walled, certify=False)
    assert blind.status is not Status.COLLISION
    assert blind.steps > j + 1
    np.testing.assert_array_equal(blind.q[: j + 2], run.q[: j + 2])
    assert blind.min_clearance > 0.0

    certified = _constant_rates_run(walled, certify=True)
    assert certified.status is Status.COLLISION
    assert "not certified" in certified.message
    assert certified.steps <= j
