"""No tunnelling: the swept motion of a field step can be certified.

The paper's loop checks the states at the steps only; a thin obstacle between two steps is
stepped through. With ``certify_steps`` the motion bound of every body between two steps must
stay below the clearances at both ends, else the attempt ends as ``collision``.
"""

from __future__ import annotations

import numpy as np

from ovf_pin import Box, Scenario, Status, load_scenario, make_planner


def _constant_rates_run(scenario, certify):
    """The field loop under constant desired joint rates: the motion ignores the obstacles."""
    planner = make_planner("ovf", scenario, k_step=250, certify_steps=certify)
    rates = np.array([0.0, 20.0])  # [rad/s]: the elbow swings the hand fast
    return planner._run(np.array([5.0, 5.0]), lambda ctx: rates.copy())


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
