"""The attitude-shooting planner: a joint path that ends at the target and a chosen attitude.

With zero momentum the satellite's rotation depends on the joint path, not only on its ends
(the base rotation is non-holonomic): two joint paths between the same joint positions end
with different attitudes. This planner uses that to reach P_T with the satellite at a chosen
final attitude R_T, also with an arm that has no spare joints (the paper's planar 2-DoF arm):

1. a nominal collision-free joint path θ_0(s), s in [0, 1], from a point planner (OVF by
   default, option ``nominal``) to P_T;
2. the final joints θ_T that put the end effector at P_T with the satellite at R_T and the
   system's centre of mass where it is (momentum is zero: the centre of mass does not move),
   by Gauss-Newton from the nominal path's end (:meth:`ShootingPlanner.final_joints`);
3. the family of joint paths θ(s; c) = θ_0(s) + s (θ_T - θ_0(1)) + Σ_k Σ_j c_kj sin(k π s) e_j
   (harmonics k = 1..K of every joint j), and the coefficients c that zero the final attitude
   error e(c) = log(R_T R(1; c)^T) (world frame), R(1; c) the satellite's rotation at the path's
   end, propagated at zero momentum (:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`):
   minimum-norm Gauss-Newton steps from c = 0, then from seeded random starts;
4. a candidate is accepted when its joints stay within their limits and every segment of the
   path is certified collision-free (the swept-motion bound of
   :meth:`~ovf_pin.geometry.CollisionChecker.certifies` against the clearances at both ends).

The path is returned at 1 rad/s along the joint polyline (as RRT's), for rest-to-rest retiming.
``attitude = "minimize"`` asks for the initial attitude as the final one.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin.errors import PlanningInputError
from ovf_pin.geometry.certificate import ARC_MARGIN
from ovf_pin.orientation import orientation_error
from ovf_pin.planners._attitude import attitude_angles, final_attitude_rotation
from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
from ovf_pin.planners.rrt import polyline_trajectory

__all__ = ["ShootingOptions", "ShootingPlanner"]


@dataclass(frozen=True)
class ShootingOptions(PlannerOptions):
    """Options of the attitude-shooting planner.

    Attributes:
        attitude: ``"target"`` (end at ``final_attitude_rpy_deg``) or ``"minimize"`` (end
            at the initial attitude).
        final_attitude_rpy_deg: The satellite's final attitude in the world frame [deg]:
            [yaw] in the plane, [roll, pitch, yaw] in space (R = R_z R_y R_x).
        attitude_tolerance_deg: Largest final attitude error of a success [deg].
        epsilon: Largest final end-effector error of a success [m].
        nominal: The point planner whose path is reshaped (a registered planner name).
        harmonics: K, the sine harmonics per joint of the path's reshaping.
        samples: Segments of the joint path (the propagation; the certificate splits them
            further where it needs to).
        iterations: Gauss-Newton iterations per start.
        restarts: Random starts after the start at c = 0.
        clearance_margin: The clearance [m] to the enlarged obstacles the reshaping keeps.
        loop_radius: In the plane, the largest radius of the joint circles tried first [rad].
        loop_repeats: The most circles travelled.
        loop_iterations: Corrections of the circles' turn for the nominal path's error.
        loop_samples: Segments of one joint circle.
        loop_at: Where along the nominal path the circles are tried, in turn (fractions of
            its states, 0: at the start).
        spread: Standard deviation of the random starts' coefficients [rad].
        seed: Seed of the random starts.
    """

    attitude: str = "target"
    final_attitude_rpy_deg: tuple[float, ...] | None = None
    attitude_tolerance_deg: float = 1.0
    epsilon: float = 0.002
    nominal: str = "ovf"
    harmonics: int = 2
    samples: int = 200
    iterations: int = 40
    restarts: int = 8
    clearance_margin: float = 0.005
    loop_radius: float = 0.8
    loop_repeats: int = 8
    loop_iterations: int = 16
    loop_samples: int = 60
    loop_at: tuple[float, ...] = (0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    spread: float = 0.3
    seed: int = 0

    def validate(self) -> None:
        """A known attitude mode, positive sizes and tolerances."""
        if self.attitude not in ("target", "minimize"):
            raise PlanningInputError(
                f"the shooting planner's attitude must be 'target' or 'minimize', got "
                f"{self.attitude!r}"
            )
        self._positive(
            "attitude_tolerance_deg", "epsilon", "harmonics", "samples", "iterations", "spread"
        )
        self._nonnegative("clearance_margin")
        self._positive("loop_radius", "loop_repeats", "loop_iterations", "loop_samples")
        self._nonnegative("restarts")
        angles = attitude_angles(self.final_attitude_rpy_deg)
        object.__setattr__(self, "final_attitude_rpy_deg", angles)


class ShootingPlanner(Planner):
    """Reach P_T with the satellite at a chosen final attitude (module docstring).

    ``extras`` of a result: ``attitude_error_deg`` (final), ``nominal`` (the nominal planner's
    status and message), ``coefficients`` (c, (K, n) [rad]) and ``attempts``.
    """

    name = "shooting"
    Options = ShootingOptions
    attitude_modes = ("target", "minimize")
    tolerance_option = "epsilon"

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        robot = self.scenario.robot
        q0 = np.asarray(self.scenario.initial.q, dtype=float)
        if self.options.attitude == "minimize":
            self.attitude_reference = np.asarray(robot.base_rotation(q0), dtype=float)
        else:
            self.attitude_reference = final_attitude_rotation(
                self.options.final_attitude_rpy_deg, robot.dim
            )
        from ovf_pin.planners.registry import get_planner

        nominal = get_planner(self.options.nominal)
        if nominal is ShootingPlanner:
            raise PlanningInputError("option nominal must name a point planner, not 'shooting'")
        self._nominal_class = nominal

    # ------------------------------------------------------------------ kinematics
    def _error(self, q: np.ndarray) -> np.ndarray:
        """e = log(R_T R(q)^T) (3,) [rad], world frame: the attitude error at q."""
        e = np.empty(3)
        orientation_error(self.scenario.robot.base_rotation(q), self.attitude_reference, e)
        return e

    def _rows(self, e: np.ndarray) -> np.ndarray:
        """The attitude error's independent components: (e_z,) in the plane, e in space."""
        return e[2:] if self.scenario.robot.dim == 2 else e

    def _with_attitude(self, joints: np.ndarray, com: np.ndarray) -> np.ndarray:
        """q (nq,) with these joints, the satellite at R_T and the centre of mass at com."""
        robot = self.scenario.robot
        rot = self.attitude_reference
        if robot.dim == 2:
            pose = [0.0, 0.0, math.atan2(rot[1, 0], rot[0, 0])]
        else:
            import pinocchio as pin

            quat = pin.Quaternion(rot).coeffs()  # x, y, z, w
            pose = [0.0, 0.0, 0.0, *quat]
        q = robot.configuration(pose, joints, check=False)
        q[: robot.dim] += com - robot.center_of_mass(q)[: robot.dim]
        return q

    def final_joints(self, target: np.ndarray, start: np.ndarray) -> np.ndarray | None:
        """θ_T (n,): P_ee at ``target`` with the satellite at R_T, the centre of mass fixed.

        Minimum-norm Gauss-Newton from ``start`` (n,) with a finite-difference Jacobian;
        ``None`` if it does not converge within ε / 10 inside the joint limits.
        """
        robot = self.scenario.robot
        com = robot.center_of_mass(np.asarray(self.scenario.initial.q, dtype=float))[: robot.dim]
        theta = np.array(start, dtype=float)
        h = 1e-7
        for _ in range(50):
            ee = robot.ee_position(self._with_attitude(theta, com))
            error = target - ee
            if float(np.linalg.norm(error)) < 0.1 * self.options.epsilon:
                return theta if robot.within_limits(theta) else None
            jac = np.empty((robot.dim, robot.n_joints))
            for j in range(robot.n_joints):
                d = theta.copy()
                d[j] += h
                jac[:, j] = (robot.ee_position(self._with_attitude(d, com)) - ee) / h
            step = np.linalg.lstsq(jac, error, rcond=None)[0]
            size = float(np.linalg.norm(step))
            theta = theta + (step if size <= 0.2 else step * (0.2 / size))
        return None

    # ------------------------------------------------------------------ paths
    def _path(self, base: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Joints (S + 1, n) of the reshaped path: base (S + 1, n) + Σ c_kj sin(k π s) e_j."""
        s = np.linspace(0.0, 1.0, base.shape[0])
        k = np.arange(1, c.shape[0] + 1)
        return base + np.sin(np.pi * np.outer(s, k)) @ c

    def _propagate(self, joints: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """Configurations (S + 1, nq) along the joint path at zero momentum.

        From ``start`` (nq,), whose joints are joints[0]; the initial state by default.
        """
        robot = self.scenario.robot
        q = np.asarray(self.scenario.initial.q if start is None else start, dtype=float).copy()
        out = np.empty((joints.shape[0], robot.nq))
        out[0] = q
        g = None
        for i in range(1, joints.shape[0]):
            q, g = robot.propagate(q, joints[i], g)
            out[i] = q
        return out

    def _penalty(
        self, joints: np.ndarray, qs: np.ndarray, near: dict[int, np.ndarray] | None = None
    ) -> tuple[float, dict[int, np.ndarray]]:
        """P = Σ over samples of the squared shortfalls of a path [m^2, rad^2].

        The path: joints (S + 1, n), configurations (S + 1, nq). The shortfalls: clearance
        below ``clearance_margin``, joints beyond their limits less 2 % of each range. Also
        returns the samples whose clearance is below 4 ``clearance_margin``, each with the
        checked pairs (indices) that are.

        With ``near`` (such a map, from a nearby path), the clearance is taken at its samples
        over its pairs only. For a path within a small change of the one ``near`` came from
        this is P itself: a pair whose distance was above 4 ``clearance_margin`` there cannot
        fall below ``clearance_margin`` here, and only shortfalls count.
        """
        robot, checker = self.scenario.robot, self.scenario.checker
        lo, hi = robot.lower_limits, robot.upper_limits
        margin = 0.02 * np.where(np.isfinite(hi - lo), hi - lo, 0.0)
        excess = np.maximum(joints - (hi - margin), 0.0) + np.maximum((lo + margin) - joints, 0.0)
        total = float(np.sum(np.where(np.isfinite(excess), excess, 0.0) ** 2))
        want = self.options.clearance_margin
        close: dict[int, np.ndarray] = {}
        if not checker.n_obstacles:
            return total, close
        if near is None:
            for i in range(len(qs)):
                d = checker.pair_clearances(qs[i])
                if d.size and d.min() < 4.0 * want:
                    close[i] = np.flatnonzero(d < 4.0 * want)
                    short = want - float(d.min())
                    if short > 0.0:
                        total += short * short
            return total, close
        for i, pairs in near.items():
            short = want - checker.clearance_over(qs[i], pairs)
            if short > 0.0:
                total += short * short
        return total, near

    def _shoot(self, base: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Gauss-Newton on c from a start: (c, the path's configurations, final error [rad]).

        Each step zeroes the attitude error to first order with the least change of c, plus a
        Gauss-Newton step on the penalty (:meth:`_penalty`) in the null space of the attitude
        error's Jacobian (finite differences, the clearance part at the samples within
        4 ``clearance_margin`` of an obstacle).
        """
        o = self.options
        tol = 1e-3 * math.radians(o.attitude_tolerance_deg)
        joints = self._path(base, c)
        qs = self._propagate(joints)
        e = self._rows(self._error(qs[-1]))
        penalty, near = self._penalty(joints, qs)
        h = 1e-6
        for _ in range(o.iterations):
            if float(np.linalg.norm(e)) < tol and penalty == 0.0:
                break
            jac = np.empty((e.shape[0], c.size))
            grad = np.zeros(c.size)
            local = self._penalty(joints, qs, near)[0] if penalty > 0.0 else 0.0
            for i in range(c.size):
                d = c.copy().reshape(-1)
                d[i] += h
                j_d = self._path(base, d.reshape(c.shape))
                q_d = self._propagate(j_d)
                jac[:, i] = (self._rows(self._error(q_d[-1])) - e) / h
                if penalty > 0.0:
                    grad[i] = (self._penalty(j_d, q_d, near)[0] - local) / h
            pinv = np.linalg.pinv(jac)
            step = -pinv @ e
            descent = -(np.eye(c.size) - pinv @ jac) @ grad
            slope = float(descent @ grad)
            if slope < 0.0:  # to the penalty's zero along the descent, to first order
                step += descent * (-penalty / slope)
            size = float(np.linalg.norm(step))
            if size > 0.3:
                step *= 0.3 / size
            c = c + step.reshape(c.shape)
            joints = self._path(base, c)
            qs = self._propagate(joints)
            e = self._rows(self._error(qs[-1]))
            penalty, near = self._penalty(joints, qs)
        return c, qs, float(np.linalg.norm(e))

    def _check(self, qs: np.ndarray) -> tuple[str | None, np.ndarray]:
        """Why a path is refused (joint limits, contact, an uncertified segment), or None.

        Also returns the path with its segments split (the joints linearly, the base
        propagated) until each is certified clear, at most 8 halvings.
        """
        robot, checker = self.scenario.robot, self.scenario.checker
        nbq = robot.nbq
        for i, q in enumerate(qs):
            if not robot.within_limits(q[nbq:]):
                return f"a joint leaves its range at sample {i}", qs
        out = [qs[0]]
        prev = checker.clearance_and_witness(qs[0])
        for i in range(1, len(qs)):
            stack = [(qs[i], 0)]
            while stack:
                q_b, depth = stack[-1]
                cur = checker.clearance_and_witness(q_b)
                if cur[0] <= 0.0:
                    return f"contact at sample {i} ({cur[0]:.4f} m)", qs
                if checker.certifies(*prev, *cur, ARC_MARGIN):
                    out.append(q_b)
                    prev = cur
                    stack.pop()
                    continue
                if depth >= 8:
                    return f"segment {i - 1}-{i} not certified clear", qs
                q_a = out[-1]
                mid, _ = robot.propagate(q_a, 0.5 * (q_a[nbq:] + q_b[nbq:]))
                stack[-1] = (q_b, depth + 1)
                stack.append((mid, depth + 1))
        return None, np.asarray(out)

    # ------------------------------------------------------------------ loops, then nominal
    def _loops(
        self, start: np.ndarray, axes: tuple[int, int], offset: float, radius: float, k: int
    ) -> np.ndarray:
        """Configurations (k L + 1, nq) of k joint circles from ``start`` (nq,) back to its joints.

        The circle of ``radius`` [rad] lies in the plane of joints ``axes`` = (i, j), its centre
        at θ_0 + ``offset`` radius e_i (offset ±1: on either side), travelled anticlockwise
        in (θ_i, θ_j) for radius > 0.
        """
        robot = self.scenario.robot
        theta0 = start[robot.nbq :]
        n = self.options.loop_samples
        s = np.linspace(0.0, 2.0 * np.pi * k, n * k + 1)
        joints = np.tile(theta0, (s.size, 1))
        joints[:, axes[0]] += offset * abs(radius) * (1.0 - np.cos(s))
        joints[:, axes[1]] += offset * radius * np.sin(s)
        joints[::n] = theta0
        return self._propagate(joints, start)

    def _turn(self, qs: np.ndarray) -> float:
        """The satellite's rotation about z from the first to the last configuration [rad]."""
        rot = self.scenario.robot.base_rotation
        r = rot(qs[0]).T @ rot(qs[-1])
        return math.atan2(r[1, 0], r[0, 0])

    def _loop_for(self, start: np.ndarray, want: float) -> np.ndarray | None:
        """Clear joint circles that turn the satellite by ``want`` [rad] about z, or None.

        Fewest circles first, then every plane and side; the radius by bisection.
        """
        robot, o = self.scenario.robot, self.options
        tol = 0.01 * math.radians(o.attitude_tolerance_deg)
        for k in range(1, o.loop_repeats + 1):
            for axes in itertools.permutations(range(robot.n_joints), 2):
                for offset in (1.0, -1.0):
                    for sign in (1.0, -1.0):
                        full = self._turn(self._loops(start, axes, offset, sign * o.loop_radius, k))
                        if full * want <= 0.0 or abs(full) < abs(want):
                            continue
                        lo, hi = 0.0, o.loop_radius
                        for _ in range(50):
                            mid = 0.5 * (lo + hi)
                            qs = self._loops(start, axes, offset, sign * mid, k)
                            turn = self._turn(qs)
                            if abs(turn - want) < tol:
                                break
                            lo, hi = (mid, hi) if abs(turn) < abs(want) else (lo, mid)
                        refused, qs = self._check(qs)
                        if refused is None:
                            return qs
        return None

    def _after_loop(self, loop: np.ndarray, target: np.ndarray) -> Any:
        """The nominal planner's plan from the loop's end, at rest."""
        return self._nominal_class(self.scenario.at_rest_from(loop[-1])).plan(target)

    def _loop_then_nominal(self, target: np.ndarray, nominal: np.ndarray) -> np.ndarray | None:
        """Plane: the nominal path to a state, joint circles there, then a new nominal path.

        The circles are tried at the states ``loop_at`` (fractions of the nominal path's
        samples, ``nominal`` (N, nq)) in turn. They turn the satellite by Δ; the nominal
        planner's path from there ends with an error e(Δ), and Δ is solved for e(Δ) = 0
        (:func:`_next_turn`, ``loop_iterations`` tries) until |e| is within a tenth of the
        tolerance. Returns the configurations, or None.
        """
        o = self.options
        error = float(self._error(nominal[-1])[2])  # e = ψ_T - ψ
        for fraction in o.loop_at:
            k = min(round(fraction * (len(nominal) - 1)), len(nominal) - 2)
            head = nominal[: k + 1]
            tried: list[tuple[float, float]] = []  # (Δ, e(Δ))
            want = error
            for _ in range(o.loop_iterations):
                loop = self._loop_for(head[-1], want)
                if loop is None:
                    break
                result = self._after_loop(loop, target)
                if result.status is not Status.SUCCESS or result.trajectory is None:
                    break
                e = float(self._error(result.trajectory.q[-1])[2])
                if abs(e) < 0.1 * math.radians(o.attitude_tolerance_deg):
                    return np.concatenate([head[:-1], loop, result.trajectory.q[1:]])
                tried.append((want, e))
                want = _next_turn(tried)
        return None

    # ------------------------------------------------------------------ planning
    def _plan(self, target: np.ndarray) -> PlanResult:
        sc, o = self.scenario, self.options
        robot = sc.robot
        nominal = self._nominal_class(sc).plan(target)
        info = {"status": nominal.status.value, "message": nominal.message}
        if nominal.status is not Status.SUCCESS or nominal.trajectory is None:
            return self._failed(
                target, nominal.status, f"the nominal {o.nominal} path failed: {nominal.message}",
                {"nominal": info},
            )  # fmt: skip
        if robot.dim == 2:
            qs = self._loop_then_nominal(target, nominal.trajectory.q)
            if qs is not None:
                err = float(np.linalg.norm(self._rows(self._error(qs[-1]))))
                return self._success(target, qs, err, np.zeros((0,)), info, [], -1)
        theta = nominal.trajectory.q[:, robot.nbq :]
        length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(theta, axis=0), axis=1))])
        s = np.linspace(0.0, length[-1], o.samples + 1)
        base = np.column_stack([np.interp(s, length, theta[:, j]) for j in range(robot.n_joints)])
        theta_t = self.final_joints(target, base[-1])
        if theta_t is None:
            return self._failed(
                target, Status.UNREACHABLE,
                "no joint positions put the end effector at the target with the satellite at "
                "the requested attitude (within the joint limits)", {"nominal": info},
            )  # fmt: skip
        base = base + np.linspace(0.0, 1.0, o.samples + 1)[:, None] * (theta_t - base[-1])
        rng = np.random.default_rng(o.seed)
        shape = (int(o.harmonics), robot.n_joints)
        attempts: list[Attempt] = []
        tol = math.radians(o.attitude_tolerance_deg)
        for start in range(int(o.restarts) + 1):
            c0 = np.zeros(shape) if start == 0 else rng.normal(0.0, o.spread, shape)
            c, qs, err = self._shoot(base, c0)
            why = "attitude not reached" if err >= tol else None
            if why is None:
                why, qs = self._check(qs)
            attempts.append(Attempt(Status.SUCCESS if why is None else Status.COLLISION,
                                    len(qs) - 1, float(np.linalg.norm(
                                        robot.ee_position(qs[-1]) - target)), math.nan,
                                    [start]))  # fmt: skip
            if why is None:
                dist = float(np.linalg.norm(robot.ee_position(qs[-1]) - target))
                if dist >= o.epsilon:
                    why = f"ended {dist:.4f} m from the target"
                else:
                    return self._success(target, qs, err, c, info, attempts, start)
        return self._failed(
            target, Status.MAX_STEPS,
            f"none of {len(attempts)} reshaped paths is clear and within the joint limits "
            "with the requested final attitude", {"nominal": info,
                                                  "attempts": [a.to_dict() for a in attempts]},
        )  # fmt: skip

    def _success(
        self,
        target: np.ndarray,
        qs: np.ndarray,
        err: float,
        c: np.ndarray,
        info: dict[str, Any],
        attempts: list[Attempt],
        start: int,
    ) -> PlanResult:
        traj = polyline_trajectory(self.scenario.robot, qs)
        clearance = min(self.scenario.checker.all_clearance(q) for q in qs)
        dist = float(np.linalg.norm(traj.ee[-1] - target))
        message = (
            f"reached the target within {dist:.2e} m with the satellite "
            f"{math.degrees(err):.4f}° from the requested attitude (start {start})"
        )
        extras = {
            "attitude_error_deg": math.degrees(err),
            "nominal": info,
            "coefficients": c.tolist(),
            "attempts": [a.to_dict() for a in attempts],
        }
        return PlanResult(
            Status.SUCCESS, self.name, target, traj, 0.0, len(qs) - 1, clearance, message, extras
        )

    def _failed(
        self, target: np.ndarray, status: Status, message: str, extras: dict[str, Any]
    ) -> PlanResult:
        return PlanResult(status, self.name, target, None, 0.0, 0, math.nan, message, extras)


def _next_turn(tried: list[tuple[float, float]]) -> float:
    """The next turn Δ [rad] to try for e(Δ) = 0, from the (Δ, e) pairs tried so far.

    First Δ + e (the error added to the turn), then the secant through the last two pairs;
    once two pairs bracket a root (e of opposite signs), the step stays in the tightest
    bracket (its midpoint when the secant leaves it). e(Δ) may jump where the nominal planner
    changes its route.
    """
    want, e = tried[-1]
    if len(tried) == 1:
        return want + e
    (w0, e0), (w1, e1) = tried[-2], tried[-1]
    guess = w1 - e1 * (w1 - w0) / (e1 - e0) if e1 != e0 else w1 + e1
    below = [w for w, x in tried if x < 0.0]
    above = [w for w, x in tried if x > 0.0]
    if below and above:  # the bracket nearest the last try
        lo = max((w for w in below), key=lambda w: -abs(w - w1))
        hi = max((w for w in above), key=lambda w: -abs(w - w1))
        a, b = min(lo, hi), max(lo, hi)
        if not a < guess < b:
            guess = 0.5 * (a + b)
    return guess
