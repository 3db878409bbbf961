"""Closed-loop verification of a retimed plan under model error.

A plan is a joint-space reference θ_d(t), θ̇_d(t), θ̈_d(t) (the :class:`~ovf_pin.retime.TimeLaw`
of a rest-to-rest retiming). It is tracked in closed loop on a *perturbed* robot, integrated
with the full free-floating dynamics (``FreeFloatingRobot.rk4_step``: ABA with zero base
wrench, RKMK4 on the configuration manifold), from the plan's initial state at rest.

Tracking law (computed torque on the NOMINAL reduced dynamics plus joint-space PD):

    θ̈_ref = θ̈_d + K_d (θ̇_d - θ̇) + K_p (θ_d - θ),   K_p = ω², K_d = 2 ζ ω
    τ = sat( H*_nom(θ) θ̈_ref + c*_nom(θ, θ̇) )

with H*, c* the reduced dynamics of :class:`~ovf_pin.retime.ReducedDynamics` of the nominal
model, sat the clipping at the URDF effort limits, and τ held constant over each control step
``dt`` (zero-order hold). After t_f the controller holds θ_d(t_f) for ``settle_s``. The law
corrects joint errors only: a perturbed mass distribution changes how the base reacts to the
same joint motion (eq. 15), and that base drift is what moves the end effector off the target.

Monte-Carlo: every body (the satellite and each link) gets a mass factor and a rotational
inertia factor drawn independently from a NORMAL distribution N(1, σ²), truncated below at 0.1;
centres of mass stay. An optional payload [kg] is a point mass at the end-effector frame on the
last link. Draws come from a seeded ``numpy.random.Generator``.

Reported per sample: end-effector miss |P_ee - P_T| [m] at the end of the settling, minimum
clearance to the enlarged and to the real obstacles [m] along the run (``scenario.checker`` and
a checker with zero safe zone), and the peak applied |τ| per joint [N m].
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ovf_pin.errors import PlanningInputError
from ovf_pin.geometry import CollisionChecker
from ovf_pin.model import FreeFloatingRobot
from ovf_pin.retime import ReducedDynamics, RetimeResult
from ovf_pin.scenario import Scenario

__all__ = [
    "TrackingRun",
    "VerifyOptions",
    "VerifyResult",
    "perturbed_robot",
    "plot_verification",
    "track",
    "verify",
]

#: Percentiles reported for every distribution.
PERCENTILES = (5, 25, 50, 75, 95)


#: Most Monte-Carlo samples :class:`VerifyOptions` accepts (each is a closed-loop simulation).
MAX_SAMPLES = 1_000_000
#: Largest σ: the factors 1 + σ N(0, 1) are clipped at 0.1, so beyond this every draw is.
MAX_SIGMA = 10.0


@dataclass(frozen=True)
class VerifyOptions:
    """Options of :func:`verify`.

    Attributes:
        samples: Monte-Carlo samples (perturbed models).
        sigma: Relative standard deviation σ of the mass and inertia factors.
        payload: Point mass at the end effector [kg] (0: none).
        seed: Seed of the ``numpy.random.Generator`` of the draws.
        omega: Natural frequency ω of the joint PD [rad/s].
        zeta: Damping ratio ζ of the joint PD.
        dt: Control and integration step [s]; 0: t_f / 1000 clipped to [0.5, 10] ms.
        settle_s: Time the final reference is held after t_f [s].
        clearance_every: Clearances are evaluated every this many steps (and at the end).
        saturate: Clip the commanded torques at the URDF effort limits.
    """

    samples: int = 100
    sigma: float = 0.1
    payload: float = 0.0
    seed: int = 0
    omega: float = 20.0
    zeta: float = 1.0
    dt: float = 0.0
    settle_s: float = 0.25
    clearance_every: int = 5
    saturate: bool = True

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise PlanningInputError(f"samples must be at least 1, got {self.samples}")
        if self.samples > MAX_SAMPLES:
            raise PlanningInputError(
                f"samples must be at most {MAX_SAMPLES:,} (each is a closed-loop simulation), "
                f"got {self.samples:,}"
            )
        if not 0 <= self.seed < 2**63:
            raise PlanningInputError(
                f"seed must be an integer from 0 to 2**63 - 1, got {self.seed}"
            )
        if not (math.isfinite(self.sigma) and self.sigma <= MAX_SIGMA):
            raise PlanningInputError(
                f"sigma (the relative std of the masses and inertias) must be at most "
                f"{MAX_SIGMA:g}, got {self.sigma:g}"
            )
        for name in ("sigma", "payload", "dt", "settle_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise PlanningInputError(f"{name} must be a finite number >= 0, got {value}")
        if not (self.omega > 0.0 and self.zeta > 0.0 and self.clearance_every >= 1):
            raise PlanningInputError("omega and zeta must be positive, clearance_every >= 1")

    def step_for(self, duration: float) -> float:
        """The control step [s] for a plan of this duration [s]."""
        if self.dt > 0.0:
            return self.dt
        return float(np.clip(duration / 1000.0, 5e-4, 1e-2))


def perturbed_robot(
    robot: FreeFloatingRobot,
    mass_factors: np.ndarray,
    inertia_factors: np.ndarray,
    payload: float = 0.0,
) -> FreeFloatingRobot:
    """A copy of ``robot`` with scaled body masses and inertias and an optional payload.

    The copy shares nothing mutable with ``robot``: it gets a copied ``pin.Model`` whose body
    inertias are ``pin.Inertia(m f_m, c, I f_I)`` (same centre of mass c), a new
    ``model.createData()`` and its own scratch configuration. The payload is a point mass at
    the end-effector frame, added to the last link's inertia. Geometry and limits are kept, so
    the nominal collision checker applies to the copy's configurations.

    Args:
        robot: The nominal robot (not modified).
        mass_factors: Factors (n+1,) for the satellite then each link.
        inertia_factors: Factors (n+1,) of the rotational inertias about the centres of mass.
        payload: Point mass at the end effector [kg].

    Raises:
        PlanningInputError: Factors of the wrong length or not positive, negative payload.
    """
    nbody = robot.model.njoints - 1
    fm = np.asarray(mass_factors, dtype=float).reshape(-1)
    fi = np.asarray(inertia_factors, dtype=float).reshape(-1)
    if fm.shape != (nbody,) or fi.shape != (nbody,):
        raise PlanningInputError(f"need {nbody} mass and inertia factors (satellite + links)")
    if np.any(fm <= 0.0) or np.any(fi <= 0.0) or not (payload >= 0.0):
        raise PlanningInputError("mass and inertia factors must be positive, payload >= 0")
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        body = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            body.mass * fm[j - 1], body.lever.copy(), body.inertia * fi[j - 1]
        )
    if payload > 0.0:
        frame = model.frames[robot._ee_frame_id]
        point = pin.Inertia(payload, frame.placement.translation.copy(), np.zeros((3, 3)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
    out = copy.copy(robot)
    out.model = model
    out._data = model.createData()
    out._scratch_q = pin.neutral(model)
    out.total_mass = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))
    return out


@dataclass(frozen=True)
class TrackingRun:
    """One closed-loop run.

    Attributes:
        miss: |P_ee - P_T| at the end of the settling [m].
        clearance_enlarged: Minimum clearance to the enlarged obstacles along the run [m].
        clearance_real: Minimum clearance to the real obstacles along the run [m].
        peak_torque: Peak applied |τ| per joint (n,) [N m].
        final_q: Configuration (nq,) at the end.
    """

    miss: float
    clearance_enlarged: float
    clearance_real: float
    peak_torque: np.ndarray
    final_q: np.ndarray


def track(
    nominal: ReducedDynamics,
    real: FreeFloatingRobot,
    plan: RetimeResult,
    target: np.ndarray,
    checkers: tuple[CollisionChecker, CollisionChecker],
    options: VerifyOptions,
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> TrackingRun:
    """Track ``plan`` on ``real`` with the law of the module docstring; one sample.

    Args:
        nominal: Reduced dynamics of the nominal model (the controller's model).
        real: The robot that is simulated (e.g. from :func:`perturbed_robot`).
        plan: A successful retiming.
        target: P_T (dim,) [m].
        checkers: Collision checkers of the enlarged and of the real obstacles.
        options: Gains, step, settling.
        reference: θ_d, θ̇_d, θ̈_d (steps, n) at the control times, if already sampled.

    Returns:
        Miss [m], minimum clearances [m], peak |τ| (n,) [N m], final configuration.
    """
    law, traj = plan.law, plan.trajectory
    o = options
    nb, n = real.nb, real.n_joints
    kp, kd = o.omega**2, 2.0 * o.zeta * o.omega
    dt = o.step_for(plan.duration_s)
    steps = math.ceil((plan.duration_s + o.settle_s) / dt)
    limit = nominal.robot.model.effortLimit[nb:]
    limit = np.where(np.isfinite(limit) & (limit > 0.0), limit, np.inf)
    q = np.array(traj.q[0], dtype=float)
    v = np.zeros(real.nv)
    peak = np.zeros(n)
    enlarged, real_obstacles = checkers
    clear_e = clear_r = math.inf
    ref_th, ref_rate, ref_acc = (
        reference if reference is not None else law.sample_many(dt * np.arange(steps))
    )
    for k in range(steps + 1):
        if k % o.clearance_every == 0 or k == steps:
            clear_e = min(clear_e, enlarged.min_clearance(q))
            clear_r = min(clear_r, real_obstacles.min_clearance(q))
        if k == steps:
            break
        theta, rate = q[real.nbq :], v[nb:]
        acc_ref = ref_acc[k] + kd * (ref_rate[k] - rate) + kp * (ref_th[k] - theta)
        tau = nominal.inverse(theta, rate, acc_ref)
        if o.saturate:
            tau = np.clip(tau, -limit, limit)
        peak = np.maximum(peak, np.abs(tau))
        q, v = real.rk4_step(q, v, tau, dt)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise PlanningInputError(
                f"the closed loop diverged at t = {k * dt:.4f} s: the perturbed model is too "
                "far from the nominal one for the tracking law; lower --sigma or --payload "
                "(from Python also VerifyOptions omega or dt)"
            )
    miss = float(np.linalg.norm(real.ee_position(q) - target))
    return TrackingRun(miss, clear_e, clear_r, peak, q)


def _stats(x: np.ndarray) -> dict[str, float | None]:
    x = np.asarray(x, dtype=float)
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return {"mean": None, "min": None, "max": None, **{f"p{p}": None for p in PERCENTILES}}
    out: dict[str, float | None] = {
        "mean": float(finite.mean()),
        "min": float(finite.min()),
        "max": float(finite.max()),
    }
    for p in PERCENTILES:
        out[f"p{p}"] = float(np.percentile(finite, p))
    return out


@dataclass(frozen=True)
class VerifyResult:
    """What :func:`verify` returns.

    Attributes:
        options: The options used.
        target: P_T (dim,) [m].
        epsilon: Allowed end-effector error ε [m].
        nominal: The run on the unperturbed model (miss, clearances, peak torque).
        miss: End-effector miss per sample (S,) [m].
        clearance_enlarged: Minimum clearance to the enlarged obstacles per sample (S,) [m].
        clearance_real: Minimum clearance to the real obstacles per sample (S,) [m].
        peak_torque: Peak applied |τ| per sample and joint (S, n) [N m].
        mass_factors: Mass factors per sample and body (S, n+1).
        inertia_factors: Inertia factors per sample and body (S, n+1).
        joint_names: Names of the joints.
        effort_limit: URDF effort limits (n,) [N m] (inf: unlimited).
        plan_duration_s: Time of motion of the tracked plan [s].
        dt: Control step [s].
    """

    options: VerifyOptions
    target: np.ndarray
    epsilon: float
    nominal: TrackingRun
    miss: np.ndarray
    clearance_enlarged: np.ndarray
    clearance_real: np.ndarray
    peak_torque: np.ndarray
    mass_factors: np.ndarray
    inertia_factors: np.ndarray
    joint_names: tuple[str, ...]
    effort_limit: np.ndarray
    plan_duration_s: float
    dt: float
    extras: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: distributions (percentiles, mean, min, max) of every metric."""

        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        o = self.options
        return {
            "samples": o.samples,
            "sigma": o.sigma,
            "distribution": "normal N(1, sigma^2) per body, mass and inertia, truncated at 0.1",
            "payload_kg": o.payload,
            "seed": o.seed,
            "tracking_law": (
                f"computed torque on the nominal H* plus joint PD, omega = {o.omega:g} rad/s, "
                f"zeta = {o.zeta:g}, torques clipped at the effort limits: {o.saturate}"
            ),
            "dt_s": self.dt,
            "settle_s": o.settle_s,
            "plan_duration_s": self.plan_duration_s,
            "epsilon_m": self.epsilon,
            "nominal": {
                "miss_m": self.nominal.miss,
                "min_clearance_enlarged_m": num(self.nominal.clearance_enlarged),
                "min_clearance_real_m": num(self.nominal.clearance_real),
                "peak_torque_nm": [float(x) for x in self.nominal.peak_torque],
            },
            "within_epsilon": float(np.mean(self.miss <= self.epsilon)),
            "collision_free_real": float(np.mean(self.clearance_real > 0.0)),
            "collision_free_enlarged": float(np.mean(self.clearance_enlarged > 0.0)),
            "miss_m": _stats(self.miss),
            "min_clearance_enlarged_m": _stats(self.clearance_enlarged),
            "min_clearance_real_m": _stats(self.clearance_real),
            "peak_torque_nm": {
                name: {**_stats(self.peak_torque[:, k]), "limit": num(self.effort_limit[k])}
                for k, name in enumerate(self.joint_names)
            },
            **self.extras,
        }


def verify(
    scenario: Scenario,
    plan: RetimeResult,
    target: np.ndarray,
    options: VerifyOptions | None = None,
    *,
    epsilon: float = 0.002,
    progress: bool = True,
) -> VerifyResult:
    """Seeded Monte-Carlo of closed-loop tracking of ``plan`` on perturbed models.

    Args:
        scenario: The scenario the plan was made in (robot, initial state, obstacles).
        plan: A successful retiming (:func:`~ovf_pin.retime.retime`) of a plan.
        target: P_T (dim,) [m], world frame.
        options: Samples, σ, payload, seed, gains.
        epsilon: Allowed end-effector error ε [m], for the ``within_epsilon`` fraction.
        progress: Show a tqdm progress bar on stderr.

    Raises:
        PlanningInputError: A failed retiming (no time law), or a closed loop that diverges.
    """
    if plan.law is None or plan.trajectory is None:
        raise PlanningInputError(f"cannot verify a failed retiming ({plan.status.value})")
    o = options or VerifyOptions()
    robot = scenario.robot
    target = np.asarray(target, dtype=float)
    real = CollisionChecker(robot, scenario.obstacles, 0.0, rest=scenario.initial.q)
    checkers = (scenario.checker, real)
    nominal_dyn = ReducedDynamics(robot)
    dt = o.step_for(plan.duration_s)
    reference = plan.law.sample_many(dt * np.arange(math.ceil((plan.duration_s + o.settle_s) / dt)))
    nominal = track(nominal_dyn, robot, plan, target, checkers, o, reference)
    rng = np.random.default_rng(o.seed)
    nbody = robot.model.njoints - 1
    fm = np.maximum(0.1, 1.0 + o.sigma * rng.standard_normal((o.samples, nbody)))
    fi = np.maximum(0.1, 1.0 + o.sigma * rng.standard_normal((o.samples, nbody)))
    from tqdm.auto import tqdm

    runs = []
    for k in tqdm(range(o.samples), desc="verify", unit="sample", disable=not progress):
        real = perturbed_robot(robot, fm[k], fi[k], o.payload)
        runs.append(track(nominal_dyn, real, plan, target, checkers, o, reference))
    limit = robot.model.effortLimit[robot.nb :]
    return VerifyResult(
        o,
        target,
        float(epsilon),
        nominal,
        np.array([r.miss for r in runs]),
        np.array([r.clearance_enlarged for r in runs]),
        np.array([r.clearance_real for r in runs]),
        np.array([r.peak_torque for r in runs]),
        fm,
        fi,
        robot.joint_names,
        np.where(limit > 0.0, limit, np.inf),
        plan.duration_s,
        o.step_for(plan.duration_s),
    )


def plot_verification(result: VerifyResult, path: str | Path) -> Path:
    """Histograms of miss, clearances and peak torques; written to ``path`` (PNG, SVG, PDF)."""
    from ovf_pin.viz._mpl import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    ax = axes[0, 0]
    ax.hist(result.miss * 1e3, bins=20, color="tab:blue")
    ax.axvline(result.epsilon * 1e3, color="k", ls="--", label=f"ε = {result.epsilon * 1e3:g} mm")
    ax.set_xlabel("end-effector miss [mm]")
    ax.set_ylabel("samples")
    ax.legend()
    for ax, data, name in (
        (axes[0, 1], result.clearance_real, "real"),
        (axes[1, 0], result.clearance_enlarged, "enlarged"),
    ):
        finite = data[np.isfinite(data)]
        ax.hist(finite * 1e3, bins=20, color="tab:green" if name == "real" else "tab:orange")
        ax.axvline(0.0, color="k", ls="--")
        ax.set_xlabel(f"minimum clearance to the {name} obstacles [mm]")
    ax = axes[1, 1]
    top = float(result.peak_torque.max()) if result.peak_torque.size else 0.0
    for k, name in enumerate(result.joint_names):
        limit = result.effort_limit[k]
        ax.hist(result.peak_torque[:, k], bins=20, alpha=0.6, label=f"{name} (limit {limit:g})")
        if np.isfinite(limit) and limit <= 2.0 * top:  # a far limit would squash the data
            ax.axvline(limit, color=f"C{k}", ls="--")
    ax.set_xlabel("peak |τ| [N m] (dashed: limit, when near)")
    ax.legend()
    o = result.options
    fig.suptitle(
        f"{o.samples} samples, σ = {o.sigma:g} (normal), payload {o.payload:g} kg, seed {o.seed}"
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
