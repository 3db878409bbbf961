"""The fixed-base OMPL baseline: what a planning user gets when the satellite is ignored.

OMPL's geometric planners treat the robot's base as fixed. This baseline plans as a user of
OMPL would: the goal is a joint configuration whose end effector is at the target with the
satellite held at its initial pose (damped least-squares IK on the end effector's fixed-base
Jacobian, from the initial joints then from seeded random joints, the first collision-free
solution); RRTConnect in the joint space within the URDF limits, each state valid when the
checker finds every pair clear (enlarged obstacles, satellite body, self pairs) with the base
held; motions checked by OMPL's discrete motion validator every ``resolution`` rad; the path
simplified by OMPL's ``simplifySolution``.

Then the joint path is replayed with the base reacting: the satellite pose is propagated at
zero momentum along the straight joint segments (eq. 15,
:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`, the relation the RRT propagates its edges
with), in sub-steps of at most ``resolution``, and the replayed motion is checked with the same
checker every ``check_step`` rad. :class:`FixedBaseResult` says whether it collides and how far
the end effector ends from the target: the fixed-base plan reaches the target only for a fixed
base.

Not a :class:`~ovf_pin.planners.base.Planner`: its plan is the answer to another problem.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ovf_pin._compile_time import Stopwatch
from ovf_pin.errors import PlanningInputError
from ovf_pin.planners._ompl import (
    OMPLRunOptions,
    import_ompl,
    joint_sampling_bounds,
    seed_ompl,
    state_values,
)
from ovf_pin.planners.rrt.polyline import polyline_trajectory
from ovf_pin.scenario import Scenario
from ovf_pin.trajectory import Trajectory

__all__ = ["FixedBaseOptions", "FixedBaseResult", "fixed_base_ik", "plan_fixed_base"]


@dataclass(frozen=True)
class FixedBaseOptions(OMPLRunOptions):
    """Options of the fixed-base baseline.

    Those of every OMPL run (:class:`~ovf_pin.planners._ompl.OMPLRunOptions`) are here
    RRTConnect's time limit (the IK runs before it, not counted in it), the seed of OMPL's RNG
    and of the IK's random restarts, OMPL's motion-check step (also the replay's propagation
    sub-step) and the end-effector error of the IK solution.

    Attributes:
        simplify_time: Time OMPL's path simplifier may take [s] (0: its default, one pass).
        check_step: Joint-space step of the collision checks along the replay [rad].
        ik_restarts: Random IK seeds tried after the initial joints.
        ik_iterations: Damped least-squares iterations per seed.
        ik_damping: Damping λ of the least squares [m].
    """

    simplify_time: float = 0.0
    check_step: float = 0.005
    ik_restarts: int = 50
    ik_iterations: int = 200
    ik_damping: float = 0.05

    def __post_init__(self) -> None:
        for name in ("time_limit", "resolution", "check_step", "tolerance", "ik_damping"):
            if not getattr(self, name) > 0.0:
                value = getattr(self, name)
                raise PlanningInputError(f"option {name} must be positive, got {value!r}")
        if self.simplify_time < 0.0 or self.seed < 0 or self.ik_restarts < 0:
            raise PlanningInputError("simplify_time, seed and ik_restarts must be non-negative")
        if self.ik_iterations < 1:
            raise PlanningInputError(f"ik_iterations must be at least 1, got {self.ik_iterations}")


@dataclass(frozen=True)
class FixedBaseResult:
    """The fixed-base plan and its replay with the base reacting.

    Attributes:
        status: ``"success"`` (a fixed-base path was found), ``"no_ik"`` (no collision-free
            fixed-base IK solution), ``"no_path"`` (RRTConnect found none in time) or
            ``"start_invalid"`` (the start touches an enlarged obstacle).
        target: P_T (dim,) [m], world frame.
        goal_joints: The IK solution (n,) [rad], or ``None``.
        joint_path: Waypoints of the simplified OMPL path (N, n) [rad], or ``None``.
        fixed: The plan as OMPL sees it: base held at its initial pose (a trajectory that
            violates zero momentum), or ``None``.
        replayed: The same joint path with the base propagated at zero momentum, or ``None``.
        fixed_min_clearance_m: Smallest clearance along ``fixed`` (checked every
            ``check_step``) [m]; > 0 means valid for a fixed base.
        replay_min_clearance_m: The same along ``replayed`` [m]; <= 0: it collides.
        miss_after_replay_m: |P_ee(end of replay) - P_T| [m].
        base_rotation_deg: Satellite rotation at the end of the replay [deg].
        base_shift_m: Satellite displacement at the end of the replay [m].
        ik_time_s: Wall time of the IK [s]; plan_time_s: of RRTConnect and the simplifier.
        message: A human-readable account.
    """

    status: str
    target: np.ndarray
    goal_joints: np.ndarray | None = None
    joint_path: np.ndarray | None = None
    fixed: Trajectory | None = None
    replayed: Trajectory | None = None
    fixed_min_clearance_m: float = math.nan
    replay_min_clearance_m: float = math.nan
    miss_after_replay_m: float = math.nan
    base_rotation_deg: float = math.nan
    base_shift_m: float = math.nan
    ik_time_s: float = 0.0
    plan_time_s: float = 0.0
    message: str = ""
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def collides_after_replay(self) -> bool | None:
        """Whether the replayed motion touches an enlarged obstacle (``None``: no path)."""
        if self.replayed is None:
            return None
        return bool(self.replay_min_clearance_m <= 0.0)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready dict (no trajectory arrays)."""

        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        return {
            "status": self.status,
            "fixed_min_clearance_m": num(self.fixed_min_clearance_m),
            "replay_min_clearance_m": num(self.replay_min_clearance_m),
            "collides_after_replay": self.collides_after_replay,
            "miss_after_replay_m": num(self.miss_after_replay_m),
            "base_rotation_deg": num(self.base_rotation_deg),
            "base_shift_m": num(self.base_shift_m),
            "ik_time_s": self.ik_time_s,
            "plan_time_s": self.plan_time_s,
            "waypoints": None if self.joint_path is None else len(self.joint_path),
            "message": self.message,
        }


def fixed_base_ik(
    scenario: Scenario, target: np.ndarray, options: FixedBaseOptions
) -> tuple[np.ndarray | None, int]:
    """A collision-free joint configuration with P_ee at ``target`` for the base held fixed.

    Damped least squares Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e on the end effector's fixed-base Jacobian
    (the joint columns of :meth:`~ovf_pin.model.Kinematics.point_jacobian`), steps of at most
    0.2 rad, clipped to the limits; from the initial joints, then from ``ik_restarts`` seeded
    uniform draws within the bounds.

    Returns:
        (joints (n,) [rad] or ``None``, seeds tried).
    """
    robot, checker = scenario.robot, scenario.checker
    q0 = np.array(scenario.initial.q, dtype=float)
    nb, nbq, dim = robot.nb, robot.nbq, robot.dim
    lo, hi = joint_sampling_bounds(robot, q0[nbq:])
    rng = np.random.default_rng([int(options.seed), 2])
    lam2 = options.ik_damping**2
    seeds = 0
    for k in range(options.ik_restarts + 1):
        theta = q0[nbq:].copy() if k == 0 else rng.uniform(lo, hi)
        seeds += 1
        q = q0.copy()
        for _ in range(options.ik_iterations):
            q[nbq:] = theta
            kin = robot.kinematics(q)
            error = target - kin.ee
            if float(np.linalg.norm(error)) < 0.5 * options.tolerance:
                if checker.all_clearance(q) > 0.0:
                    return theta, seeds
                break
            jac = kin.point_jacobian(None)[:, nb:]  # (dim, n): the base held
            step = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(dim), error)
            length = float(np.linalg.norm(step))
            if length > 0.2:
                step *= 0.2 / length
            theta = np.clip(theta + step, lo, hi)
    return None, seeds


def _densify(joint_path: np.ndarray, step: float) -> np.ndarray:
    """The polyline (N, n) resampled so that consecutive rows are at most ``step`` apart."""
    rows = [joint_path[0]]
    for a, b in itertools.pairwise(joint_path):
        m = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        rows.extend(a + (b - a) * (k / m) for k in range(1, m + 1))
    return np.array(rows)


def replay_reacting(scenario: Scenario, joint_path: np.ndarray, step: float) -> np.ndarray:
    """Configurations (M, nq) along ``joint_path`` (N, n) with the base propagated.

    Zero momentum from the scenario's initial state, straight joint segments, sub-steps of
    at most ``step`` [rad] (:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`).
    """
    robot = scenario.robot
    q = np.array(scenario.initial.q, dtype=float)
    dense = _densify(joint_path, step)
    qs = [q]
    g = None
    for theta in dense[1:]:
        q, g = robot.propagate(q, theta, g)
        qs.append(q)
    return np.array(qs)


def _min_clearance(scenario: Scenario, qs: np.ndarray, step: float) -> float:
    """Smallest :meth:`~ovf_pin.geometry.CollisionChecker.all_clearance` along ``qs`` [m].

    ``qs`` (N, nq) is refined so that the joints move at most ``step`` [rad] between checks;
    the base between two rows is interpolated (rows are at most one propagation sub-step
    apart, so it is within the propagation's own error).
    """
    import pinocchio as pin

    model = scenario.robot.model
    checker = scenario.checker
    best = checker.all_clearance(qs[0])
    nbq = scenario.robot.nbq
    for a, b in itertools.pairwise(qs):
        m = max(1, math.ceil(float(np.linalg.norm(b[nbq:] - a[nbq:])) / step))
        for k in range(1, m + 1):
            best = min(best, checker.all_clearance(pin.interpolate(model, a, b, k / m)))
    return float(best)


def plan_fixed_base(
    scenario: Scenario, target: Any = None, options: FixedBaseOptions | None = None
) -> FixedBaseResult:
    """Plan with OMPL for a fixed base, then replay the path with the base reacting.

    Args:
        scenario: A scenario (any base; its satellite is held at the initial pose).
        target: P_T (dim,) [m], world frame; the scenario's default if ``None``.
        options: :class:`FixedBaseOptions` (defaults if ``None``).

    Raises:
        PlanningInputError: OMPL is not installed, no target, or a malformed target.
    """
    ob, og, _, ou = import_ompl()
    o = options or FixedBaseOptions()
    robot = scenario.robot
    if target is None:
        if scenario.default_target is None:
            raise PlanningInputError(f"scenario {scenario.name!r} has no default target; give one")
        target = scenario.default_target
    p_t = np.asarray(target, dtype=float)
    if p_t.shape != (robot.dim,) or not np.all(np.isfinite(p_t)):
        raise PlanningInputError(f"target must be {robot.dim} finite numbers [m], got {target!r}")
    q0 = np.array(scenario.initial.q, dtype=float)
    nbq, n = robot.nbq, robot.n_joints
    checker = scenario.checker
    if checker.all_clearance(q0) <= 0.0:
        return FixedBaseResult("start_invalid", p_t, message="the start touches an obstacle")

    watch = Stopwatch()
    goal, seeds = fixed_base_ik(scenario, p_t, o)
    ik_time = watch.work_s
    if goal is None:
        return FixedBaseResult(
            "no_ik",
            p_t,
            ik_time_s=ik_time,
            message=f"no collision-free fixed-base IK solution from {seeds} seeds",
        )

    seed_ompl(ou, o.seed)
    lo, hi = joint_sampling_bounds(robot, q0[nbq:])
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    held = q0.copy()

    def valid(state: Any) -> bool:
        held[nbq:] = state_values(state, n)
        return checker.all_clearance(held) > 0.0

    setup.setStateValidityChecker(valid)
    setup.getSpaceInformation().setStateValidityCheckingResolution(
        o.resolution / space.getMaximumExtent()
    )
    start, goal_state = space.allocState(), space.allocState()
    for i in range(n):
        start[i] = float(q0[nbq + i])
        goal_state[i] = float(goal[i])
    setup.setStartAndGoalStates(start, goal_state)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    planning = Stopwatch()
    solved = setup.solve(o.time_limit)
    exact = bool(solved) and setup.haveExactSolutionPath()
    if exact:
        setup.simplifySolution(o.simplify_time)
    plan_time = planning.work_s
    if not exact:
        return FixedBaseResult(
            "no_path",
            p_t,
            goal,
            ik_time_s=ik_time,
            plan_time_s=plan_time,
            message=f"RRTConnect found no fixed-base path in {o.time_limit:g} s",
        )
    path = setup.getSolutionPath()
    joint_path = np.array([state_values(path.getState(i), n) for i in range(path.getStateCount())])

    fixed_qs = np.repeat(q0[None, :], len(joint_path), axis=0)
    fixed_qs[:, nbq:] = joint_path
    fixed = polyline_trajectory(robot, fixed_qs)
    replayed_qs = replay_reacting(scenario, joint_path, o.resolution)
    replayed = polyline_trajectory(robot, replayed_qs)
    miss = float(np.linalg.norm(replayed.ee[-1] - p_t))
    attitude = replayed.attitude_figures()["attitude_final_deg"]
    shift = (
        float(np.linalg.norm(replayed_qs[-1, :3] - q0[:3]))
        if robot.dim == 3
        else float(np.linalg.norm(replayed_qs[-1, :2] - q0[:2]))
    )
    fixed_clear = _min_clearance(scenario, fixed_qs, o.check_step)
    replay_clear = _min_clearance(scenario, replayed_qs, o.check_step)
    verdict = "collides" if replay_clear <= 0.0 else "is collision-free"
    return FixedBaseResult(
        "success",
        p_t,
        goal,
        joint_path,
        fixed,
        replayed,
        fixed_clear,
        replay_clear,
        miss,
        float(attitude) if attitude is not None else math.nan,
        shift,
        ik_time,
        plan_time,
        f"fixed-base path of {len(joint_path)} waypoints; replayed with the base reacting it "
        f"{verdict} (clearance {replay_clear * 1e3:.1f} mm) and misses the target by "
        f"{miss * 1e3:.1f} mm",
    )
