"""Field planners (OVF, APF, ...): their options, base class and stopping rules (Section 3.4).

At every step the planner's field law gives the desired joint rates θ̇_des (eq. 32); the joint
torques u = g_u (θ̇_des - θ̇) (eq. 33) are held over t_RK while RK4 advances the full
free-floating dynamics (eq. 23). A run stops on success (|P_ee - P_T| < ε), a link touching
an enlarged obstacle, a joint out of its range, a non-finite or exploding state, a stop of
the law's own (APF's stall), or after k_step steps. The same rules hold planar (dim = 2) and
spatial (dim = 3); the lock-step engine (:mod:`ovf_pin.planners._lockstep`) runs them, with
:class:`~ovf_pin.planners._kernel.FieldKernel` for the geometry and each planner's law
(:mod:`ovf_pin.planners.field_law`).

Stiffness guard. Over one t_RK the torque is held, so the joint-rate error of a
joint with inertia λ shrinks by the factor 1 - r per step, r = g_u t_RK / λ: the loop
oscillates for r > 1 and blows up for r > 2. The loop computes r with λ = λ_min(H*), the
smallest eigenvalue of the reduced joint inertia H* = M_mm - M_mb M_bb^-1 M_bm, at every step;
where r exceeds :data:`STIFF_RATIO` it splits t_RK into ceil(r) sub-steps of RK4, each with
u = g_u (θ̇_des - θ̇) re-evaluated from its own θ̇ (θ̇_des is still evaluated once per t_RK).
The paper's 2-DoF arm (r <= 0.9) is never sub-stepped; ``extras["substeps"]`` records the
largest split used and the result message says so. Where more than :data:`MAX_SUBSTEPS` would
be needed the attempt ends at once as ``diverged`` and the message gives the ratio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from ovf_pin.errors import ConfigurationError, PlanningInputError
from ovf_pin.orientation import target_rotation
from ovf_pin.planners._attitude import (
    ATTITUDE_MODES,
    attitude_angles,
    final_attitude_rotation,
)
from ovf_pin.planners._kernel import FieldKernel, rk4_step
from ovf_pin.planners.base import Attempt, Planner, PlannerOptions, PlanResult, Status
from ovf_pin.planners.field_law import FieldLaw
from ovf_pin.trajectory import Trajectory

__all__ = [
    "AUTO_RATIO",
    "MAX_SUBSTEPS",
    "PAPER_G_U",
    "STIFF_RATIO",
    "FieldOptions",
    "FieldPlanner",
    "default_torque_gain",
    "reduced_inertia_min",
]

#: Above this g_u t_RK / λ_min(H*) the torque loop is sub-stepped (2 is where it blows up).
STIFF_RATIO = 2.0
#: The paper's torque gain g_u [N m s/rad] (Section 4.3): the default wherever the arm takes it.
PAPER_G_U = 50.0
#: An unset g_u is chosen so that g_u t_RK / λ_min(H*) at the initial state is at most this:
#: at most this many sub-steps at the start, leaving MAX_SUBSTEPS / AUTO_RATIO for λ_min to
#: shrink along the path.
AUTO_RATIO = 16.0
#: Beyond this many sub-steps per t_RK the guard gives up: the attempt ends as ``diverged``
#: with the ratio in the message, before integrating.
MAX_SUBSTEPS = 64


@dataclass(frozen=True)
class FieldOptions(PlannerOptions):
    """Options of the attraction, joint-rate law, torque law, integration (Section 4.3).

    Attributes:
        g_A1: Attractive gain of eq. (24).
        g_A2: Attractive exponent rate of eq. (24) [1/m].
        g_A3: Attractive offset of eq. (24).
        g_v: Gain from virtual force to end-point velocity in eq. (32) [m/s per unit force].
        g_u: Torque gain of eq. (33) [N m s/rad]. ``None`` (the default): the paper's 50 where
            the arm takes it, else the gain that puts g_u t_RK / λ_min(H*) at the initial
            state at :data:`AUTO_RATIO` (:func:`default_torque_gain`); the planner's
            ``options.g_u`` holds the value used. The paper's arms take 50.
        t_RK: RK4 step; the torque is held constant over it [s].
        k_step: Maximal number of RK4 steps per attempt.
        epsilon: Allowed final end-effector error ε [m].
        t_f: Time of motion the planned path is retimed to for output [s].
        max_rate: A velocity norm |v| above this ends the attempt as ``diverged``
            [rad/s, m/s].
        damping_sigma: σ_ε of the damped pseudo-inverse of J_D [m/rad]: below this smallest
            singular value J_D^# is damped, above it J_D^# is exactly Moore-Penrose
            (:func:`~ovf_pin.planners._kernel.pinv_add`). The default keeps the paper's
            undamped J_D^# wherever a rate stays below ~10^6 |f|: the paper's J_Di of a
            point at the start of link j has a column moved only by the base reaction
            (σ ~ 1e-4 m/rad) and its maps depend on it. Raise it (e.g. 0.01) for smoother
            motion near singularities of real arms.
        damping_lambda: λ_max, the damping at a singularity [m/rad].
        rate_cap: Largest commanded joint rate [rad/s]: where the law's θ̇_cmd (with the pose
            and attitude tasks) has a component beyond it, the whole vector is scaled down
            to it, its direction kept; the joint rates follow it through the torque loop
            (case 1: within 1 % of the cap). 0 (the default): no cap, the paper's law. Near
            an obstacle eq. (25) grows as 1/d^2, and an uncapped θ̇_cmd can end the run as
            ``diverged`` within a few steps; capped, the arm moves away at the cap instead.
        certify_steps: Certify the swept motion of every step as RRT certifies its edges: the
            bound on how far any point of any checked body moves between two steps
            (:meth:`~ovf_pin.geometry.CollisionChecker.certifies`, with the arc margin
            :data:`~ovf_pin.geometry.certificate.ARC_MARGIN`) must stay below the clearances
            at both ends; otherwise the attempt ends as ``collision`` ("not certified": lower
            t_RK). Off by default: the paper's loop checks the states only, and its numbers
            depend on that (case 1's points move up to 15.6 mm per step against a 5.6 mm
            clearance).
        rest_rate: Success also needs every joint rate |θ̇_i| at or below this [rad/s]: the
            plan then ends at rest within ε. ``None``: the paper's rule (|P_ee - P_T| < ε
            alone, declared in mid-flight). OVF's smooth end game supplies a default
            (:meth:`rest_tolerance`).
        target_orientation: Orientation of the end-effector frame at the target, world
            frame [rad]: [angle about z] in the plane, [roll, pitch, yaw] in space (R =
            R_z(y) R_y(p) R_x(r)); ``None``: a point target (the paper). Success then also
            needs the orientation error within ``orientation_tolerance``; the orientation is
            steered in the null space of the position task
            (:func:`~ovf_pin.planners._kernel.add_orientation_task`).
        orientation_tolerance: Largest orientation error of a success [rad] (2°).
        orientation_gain: ω_cmd = gain e_R [1/s].
        orientation_rate: Cap on |ω_cmd| [rad/s].
        attitude: The satellite's attitude mode (:mod:`~ovf_pin.planners._attitude`):
            ``"free"`` (the paper's law), ``"minimize"`` (the reaction null space turns the
            satellite back to its initial attitude), ``"hold"`` (as ``"minimize"``, and a run
            turning the satellite more than ``attitude_limit_deg`` stops as
            ``attitude_limit``) or ``"target"`` (toward ``final_attitude_rpy_deg``; success
            also needs it within ``attitude_tolerance_deg``).
        attitude_limit_deg: ``"hold"``'s bound on the satellite's rotation from its initial
            attitude [deg].
        final_attitude_rpy_deg: ``"target"``'s final satellite attitude in the world frame
            [deg]: [yaw] in the plane, [roll, pitch, yaw] in space (R = R_z R_y R_x).
        attitude_tolerance_deg: ``"target"``'s largest final attitude error [deg].
        attitude_gain: ω_cmd = gain e_b of the attitude task [1/s].
        attitude_rate: Cap on |ω_cmd| [rad/s].
        attitude_damping: Damping of the attitude task's least squares [(rad/rad)^2].
        engine: How the lock-step engine (:mod:`ovf_pin.planners._lockstep`) makes its
            Pinocchio and Coal calls. ``"auto"``: through the compiled batch
            (:mod:`ovf_pin._native`), or, where it is not available, through the Python
            bindings after a warning; ``"bindings"``: through the Python bindings (3-10x
            slower; no compiled batch needed). The result is the same bit for bit (tested).
    """

    g_A1: float = 10.0
    g_A2: float = 70.0
    g_A3: float = 1.0
    g_v: float = 1.0
    g_u: float | None = None
    t_RK: float = 0.001
    k_step: int = 2000
    epsilon: float = 0.002
    t_f: float = 20.0
    max_rate: float = 1.0e3
    damping_sigma: float = 1.0e-6
    damping_lambda: float = 1.0e-6
    rate_cap: float = 0.0
    certify_steps: bool = False
    rest_rate: float | None = None
    target_orientation: tuple[float, ...] | None = None
    orientation_tolerance: float = math.radians(2.0)
    orientation_gain: float = 4.0
    orientation_rate: float = 2.0
    attitude: str = "free"
    attitude_limit_deg: float = 5.0
    final_attitude_rpy_deg: tuple[float, ...] | None = None
    attitude_tolerance_deg: float = 1.0
    attitude_gain: float = 2.0
    attitude_rate: float = 0.5
    attitude_damping: float = 1.0e-4
    engine: str = "auto"

    def validate(self) -> None:
        """Positive gains, steps and tolerances; a known engine."""
        self._positive("g_A1", "t_RK", "k_step", "epsilon", "t_f", "max_rate")
        if self.g_u is not None:
            self._positive("g_u")
        self._nonnegative("g_A2", "g_A3", "g_v", "damping_sigma", "damping_lambda", "rate_cap")
        if self.engine not in ENGINES:
            raise PlanningInputError(
                f"option engine must be one of {', '.join(ENGINES)}, got {self.engine!r}"
            )
        if self.rest_rate is not None:
            self._positive("rest_rate")
        self._positive("orientation_tolerance", "orientation_gain", "orientation_rate")
        if self.target_orientation is not None:
            try:
                angles = tuple(float(a) for a in self.target_orientation)
            except (TypeError, ValueError):
                raise PlanningInputError(
                    "option target_orientation must be a list of angles [rad], got "
                    f"{self.target_orientation!r}"
                ) from None
            object.__setattr__(self, "target_orientation", angles)
        if self.attitude not in ATTITUDE_MODES:
            raise PlanningInputError(
                f"option attitude must be one of {', '.join(ATTITUDE_MODES)}, got "
                f"{self.attitude!r}"
            )
        self._positive(
            "attitude_limit_deg", "attitude_tolerance_deg", "attitude_gain", "attitude_rate"
        )
        self._nonnegative("attitude_damping")
        angles = attitude_angles(self.final_attitude_rpy_deg)
        object.__setattr__(self, "final_attitude_rpy_deg", angles)

    def rest_tolerance(self) -> float | None:
        """The joint-rate bound of the success test [rad/s], or ``None`` (the paper's rule)."""
        return self.rest_rate


@njit(cache=True, inline="always")
def _inside(q: np.ndarray, start: int, lower: np.ndarray, upper: np.ndarray) -> bool:
    # pragma: no cover - compiled
    """Whether every joint q[start:] is strictly inside its limits (NaN is not)."""
    for i in range(lower.shape[0]):
        if not lower[i] < q[start + i] < upper[i]:
            return False
    return True


# ---------------------------------------------------------------------- stop messages
# The lock-step engine's (planners/_lockstep.py) and the tests' reference loop's.
def collision_message(scenario: Any, columns: int, hit: int, j: int) -> str:
    """A link (``columns`` joints move it; 0 is the satellite) touched enlarged obstacle hit."""
    link = int(columns) - 1
    body = f"link {link}" if link >= 0 else "the satellite"
    name = scenario.field_obstacles[hit].name or hit
    return f"{body} touched enlarged obstacle {name} at step {j}"


def joint_limit_message(robot: Any, q: np.ndarray, j: int) -> str:
    """Which joints of q (nq,) are out of their ranges (NaN is out)."""
    theta = q[robot.nbq :]
    inside = (robot.lower_limits < theta) & (theta < robot.upper_limits)
    bad = [robot.joint_names[i] for i in np.flatnonzero(~inside)]
    return f"joint(s) {bad} left their range at step {j}"


def stiff_message(ratio: float, n_sub: int, j: int, g_u: float) -> str:
    """The stiffness guard gives up: more than MAX_SUBSTEPS sub-steps would be needed.

    Args:
        ratio: g_u t_RK / λ_min(H*) at step j.
        n_sub: The sub-steps it would need.
        j: Step index.
        g_u: The torque gain used [N m s/rad]; the message gives the largest one this state
            takes (MAX_SUBSTEPS sub-steps).
    """
    largest = g_u * MAX_SUBSTEPS / ratio
    return (
        f"g_u t_RK / λ_min(H*) = {ratio:.3g} at step {j}: the torque loop would "
        f"need {n_sub} RK4 sub-steps per t_RK (more than {MAX_SUBSTEPS}); g_u = {g_u:.4g} is "
        f"too stiff for t_RK on this arm: this state takes g_u <= {largest:.4g} N m s/rad "
        "(or a smaller t_RK); leave g_u unset to have it chosen from the arm's inertia"
    )


def reduced_inertia_min(robot: Any, q: np.ndarray) -> float:
    """λ_min(H*) [kg m^2]: the smallest eigenvalue of H* = M_mm - M_mb M_bb^-1 M_bm at q (nq,).

    H* is the joint-space inertia of the free-floating arm at zero momentum (the base
    reacting); the torque loop's stiffness ratio is g_u t_RK / λ_min(H*).
    """
    import pinocchio as pin

    nb = robot.nb
    mass = pin.crba(robot.model, robot.model.createData(), np.asarray(q, dtype=float))
    mass = np.triu(mass) + np.triu(mass, 1).T
    h_star = mass[nb:, nb:] - mass[nb:, :nb] @ np.linalg.solve(mass[:nb, :nb], mass[:nb, nb:])
    return float(np.linalg.eigvalsh(h_star)[0])


def default_torque_gain(robot: Any, q: np.ndarray, t_rk: float) -> float:
    """The g_u [N m s/rad] an unset option takes: min(50, AUTO_RATIO λ_min(H*(q)) / t_RK).

    The paper's 50 wherever g_u t_RK / λ_min(H*) <= AUTO_RATIO at q (nq,), the initial
    state; below that the gain scales with the arm's smallest reduced inertia, so that a
    light wrist is sub-stepped (:data:`STIFF_RATIO`) instead of refused.
    """
    return min(PAPER_G_U, AUTO_RATIO * reduced_inertia_min(robot, q) / t_rk)


def diverged_message(max_rate: float, j: int) -> str:
    """The state after step j is not finite or |v| exceeds max_rate."""
    return (
        f"integration blew up at step {j + 1} (|v| > {max_rate:g} or not finite); "
        "if this happens at once, g_u is too stiff for t_RK on this arm: lower "
        "g_u or t_RK"
    )


def substeps_note(substeps: int) -> str:
    """What the stiffness guard did, appended to the result message."""
    return (
        f" [stiffness guard: g_u t_RK / λ_min(H*) > {STIFF_RATIO:g}, t_RK split into up "
        f"to {substeps} RK4 sub-steps]"
    )


def substep_split(ratio: float) -> int:
    """RK4 sub-steps per t_RK for g_u t_RK / λ_min(H*) = ratio (the stiffness guard)."""
    return 1 if ratio <= STIFF_RATIO else math.ceil(ratio)


def advance(
    robot: Any,
    q: np.ndarray,
    v: np.ndarray,
    rates: np.ndarray,
    g_u: float,
    dt: float,
    n_sub: int,
    shape: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One t_RK of the torque law u = g_u (θ̇_des - θ̇) (eq. 33) in ``n_sub`` RK4 sub-steps.

    With ``shape`` S (n, n), u = g_u S (θ̇_des - θ̇) (the attitude modes' shaped law).

    Returns:
        (q_next (nq,), v_next (nv,)); v_next is NaN when an RKMK solve was singular (the stage
        rotation blew up), which the caller reports as ``diverged``.
    """
    nb = robot.nb
    try:
        if n_sub == 1 and shape is None:
            return rk4_step(robot, q, v, g_u * (rates - v[nb:]), dt)
        q_next, v_next = q, v
        for _ in range(n_sub):
            error = rates - v_next[nb:]
            u = g_u * error if shape is None else g_u * shape @ error
            q_next, v_next = rk4_step(robot, q_next, v_next, u, dt / n_sub)
        return q_next, v_next
    except (ConfigurationError, np.linalg.LinAlgError):
        return q, np.full_like(v, np.nan)


#: Values of :attr:`FieldOptions.engine`.
ENGINES = ("auto", "bindings")


@dataclass
class _Run:
    status: Status
    message: str
    steps: int
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    ee: np.ndarray
    min_clearance: float
    final_distance: float
    extras: dict[str, Any]


class FieldPlanner(Planner):
    """Base of planners driven by virtual forces (OVF, APF, ...), planar or spatial.

    A field planner is its :attr:`law` (:mod:`~ovf_pin.planners.field_law`), its options
    and, where they differ from one run per target, :meth:`law_runs`; the lock-step engine
    does the rest (kinematics, distances, stopping rules, torques, integration, batches).

    Attributes:
        law: The compiled field law (a :class:`~ovf_pin.planners.field_law.FieldLaw`).
        law_centres: Whether the law reads P_G, the centres of the arm objects nearest
            the obstacles (``centres_g``).
        _par: The law's parameters (its ``par`` argument), set by the subclass.
    """

    Options = FieldOptions
    law: ClassVar[FieldLaw]
    law_centres: ClassVar[bool] = False
    _par: np.ndarray = np.zeros(0)
    tolerance_option = "epsilon"
    plans_poses = True

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        if self.options.g_u is None:
            sc = self.scenario
            gain = default_torque_gain(sc.robot, sc.initial.q, self.options.t_RK)
            self.options = self.options.replace(g_u=gain)
        self._kernel = FieldKernel(self.scenario)
        orientation = self.options.target_orientation
        #: R_T (3, 3) of a pose target (world frame), or None for a point target.
        self.target_rotation = (
            None if orientation is None else target_rotation(orientation, self.scenario.robot.dim)
        )
        o, dim = self.options, self.scenario.robot.dim
        #: R_att (3, 3): the satellite attitude the attitude task turns toward (world frame):
        #: R_T of ``"target"``, else the initial attitude; None for ``"free"``.
        self.attitude_reference = None
        if o.attitude == "target":
            self.attitude_reference = final_attitude_rotation(o.final_attitude_rpy_deg, dim)
        elif o.attitude != "free":
            self.attitude_reference = np.asarray(
                self.scenario.robot.base_rotation(np.asarray(self.scenario.initial.q, float)),
                dtype=float,
            )

    @classmethod
    def _target_options(cls, scenario: Any) -> dict[str, Any]:
        """The scenario's pose target and tolerances: ``target_orientation`` etc., ``epsilon``."""
        out = super()._target_options(scenario)
        if scenario.target_orientation is not None:
            out["target_orientation"] = tuple(scenario.target_orientation)
        if scenario.orientation_tolerance is not None:
            out["orientation_tolerance"] = scenario.orientation_tolerance
        return out

    def law_runs(self, target: np.ndarray) -> tuple[Sequence[tuple[int, ...]], np.ndarray]:
        """The runs a target takes, in order (their γ sets), and the axes â_i (m, 3).

        One run without a γ set by default; OVF tries its γ sets (eq. 29).
        """
        return [()], np.zeros((len(self.scenario.field_obstacles), 3))

    def law_stop(
        self, code: int, aux: float, j: int, ee: np.ndarray
    ) -> tuple[Status, str, dict[str, Any]]:
        """Status, message and extras for a stop code of the law (``code >= LAW_STOP``).

        Args:
            code: The law's return value.
            aux: The number the law stored in ``aux[s]``.
            j: The step it stopped at.
            ee: P_ee (dim,) [m] at that step.
        """
        raise NotImplementedError(
            f"the field law of {type(self).__name__} returned stop code {code}, which its "
            "law_stop does not describe"
        )

    def _plan(self, target: np.ndarray) -> PlanResult:
        """One target: the lock-step engine with one slot."""
        return self._lockstep_engine(1).plan_checked(target)

    def plan_many(self, targets: Any, slots: int | None = None) -> list[PlanResult]:
        """Plan many targets in lock step (:mod:`ovf_pin.planners._lockstep`).

        Each result is :meth:`plan`'s for that target (tested), but ``planning_time_s`` is
        the target's share of the batch's wall time. With ``certify_steps`` the targets are
        planned one by one (the certificate is computed per run and step, in Python).

        Args:
            targets: (k, dim) targets P_T [m], world frame.
            slots: Runs advanced together; ``None`` chooses.

        Returns:
            One :class:`PlanResult` per target, in order.
        """
        with self._exclusive():  # one thread per planner, as plan()
            if self._certifies():
                return [self.plan(t) for t in targets]
            return self._lockstep_engine(slots).plan_many(targets)

    def _certifies(self) -> bool:
        return bool(self.options.certify_steps) and self.scenario.checker.n_obstacles > 0

    def _lockstep_engine(self, slots: int | None) -> Any:
        """The :class:`~ovf_pin.planners._lockstep.LockstepField` of this planner for ``slots``."""
        from ovf_pin.planners._lockstep import LockstepField

        engines = self.__dict__.setdefault("_lockstep", {})
        if slots not in engines:
            engines[slots] = LockstepField(self, slots, compiled=self.options.engine == "auto")
        return engines[slots]

    def _pack(
        self, target: np.ndarray, runs: Sequence[_Run], sets: Sequence[Any], axes: Any
    ) -> PlanResult:
        """The result of a target's runs (one per entry of :meth:`law_runs`' sets).

        By default the planner makes one run per target and this is its result; a planner
        with several runs per target (OVF's γ sets) chooses among them.
        """
        return self._result(target, runs[0], extras={"gamma": None})

    def _result(
        self,
        target: np.ndarray,
        run: _Run,
        attempts: list[Attempt] | None = None,
        extras: dict[str, Any] | None = None,
    ) -> PlanResult:
        """Package a run as a :class:`PlanResult` (planning time filled in by ``plan``)."""
        traj = Trajectory.from_states(self.scenario.robot, run.t, run.q, run.v, run.ee)
        more: dict[str, Any] = dict(extras or {})
        more.update(run.extras)
        if attempts is not None:
            more["attempts"] = [a.to_dict() for a in attempts]
            more["total_steps"] = int(sum(a.steps for a in attempts))
        return PlanResult(
            run.status,
            self.name,
            target,
            traj,
            0.0,
            run.steps,
            run.min_clearance,
            run.message,
            more,
        )
