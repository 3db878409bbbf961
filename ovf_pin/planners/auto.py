"""``auto``: the paper's planners as a portfolio within a time budget.

A user wants a plan when one exists, whichever method finds it. ``auto`` runs OVF over its γ
sets first (tens of milliseconds when it succeeds), then APF, then, in the time left, the
OVF-steered RRT (:mod:`~ovf_pin.planners.rrt_ovf`: a goal-biased tree certified edge by edge
on the real geometry, then OVF from the vertices nearest the target; on the real-arm suite it
solves 32 of 35 scenes against the plain goal-biased RRT's 26) and OMPL's control RRT with
the same zero-momentum propagation (with the ``[ompl]`` extra): the two sampling stages share
the time left, three quarters to the tree (:data:`TIMED`). ``methods`` may name the plain
goal-biased RRT, ``"rrt"``, instead.
It returns the first success, with ``extras["planned_by"]`` naming the method that produced
it; a failure says what each method reached (``extras["portfolio"]``: status, message, final
distance, time) and carries the trajectory that ended closest to the target.

Each method reads its own options from the scenario (``[planner.ovf]``, ``[planner.rrt]``);
``auto``'s options choose the budget, the order, and the RRT stage's size and seed. With a
budget the RRT tree depends on the machine's speed (it stops growing when the time is up);
``budget = 0`` removes the time limit: the RRT grows to its vertex cap (deterministic) and
the OMPL stage runs for its own ``time_limit`` (OMPL's search is deterministic only when it
succeeds before that).

The satellite's attitude (option ``attitude``, :mod:`~ovf_pin.planners._attitude`): with
``"minimize"``, ``"hold"`` or ``"target"`` the field stages (OVF, APF) run in that mode with
``auto``'s attitude options; a stage that cannot honour the mode (RRT and OMPL leave the
satellite free, :attr:`~ovf_pin.planners.base.Planner.attitude_modes`) is skipped, its reason
recorded in ``extras["portfolio"]``. With ``"target"`` or ``"minimize"``, when no stage
succeeded and time is left, the ``shooting`` planner runs last: it reaches the final attitude
(``final_attitude_rpy_deg``, or the initial one for ``"minimize"``) within
``attitude_tolerance_deg`` also with an arm that has no spare joints. With ``"minimize"`` it
also runs after a success that ends with the satellite turned by more than
``attitude_tolerance_deg`` (1° by default), when time is left: the first success is kept, the
later stages before ``shooting`` are skipped, and of the two the path ending with the
smaller attitude change is returned. It has no time limit of its own: once started it
finishes. Each success in ``extras["portfolio"]`` records its ``attitude_final_deg``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovf_pin._compile_time import Stopwatch
from ovf_pin.errors import MissingDependencyError, OvfPinError, PlanningInputError
from ovf_pin.planners._attitude import (
    ATTITUDE_MODES,
    attitude_angles,
    final_attitude_rotation,
)
from ovf_pin.planners.base import Planner, PlannerOptions, PlanResult
from ovf_pin.planners.registry import get_planner, make_planner

__all__ = ["AutoOptions", "AutoPlanner"]

#: Methods the portfolio may run, in their default order: OVF, APF (milliseconds; on the
#: real-arm suite it solves scenes OVF does not), the goal-biased RRT, OMPL's control RRT.
PORTFOLIO = ("ovf", "apf", "rrt_ovf", "ompl_control")
#: The stages that run until a time limit, with their weights: they share the time left in
#: proportion. On the real-arm suite OMPL's control RRT succeeded within 1.5 s of its start or
#: not within its share, while the trees' successes came over their whole share.
TIMED = {"rrt": 3.0, "rrt_ovf": 3.0, "ompl_control": 1.0}
#: Every method the portfolio may be given (``methods``): the default order and the plain
#: goal-biased RRT.
KNOWN = (*PORTFOLIO, "rrt")
#: The RRT stage's defaults where the scenario sets none.
RRT_DEFAULTS = {"vertices": 20_000, "goal_bias": 0.1}
#: The attitude modes after which the ``shooting`` planner runs when no method succeeded (the
#: modes :class:`~ovf_pin.planners.shooting.ShootingOptions` takes).
SHOOTING_MODES = ("target", "minimize")
#: The options of the attitude modes that ``auto`` passes to its stages (``None``: the stage's).
_ATTITUDE_NUMBERS = (
    "attitude_limit_deg",
    "attitude_tolerance_deg",
    "attitude_gain",
    "attitude_rate",
    "attitude_damping",
)

#: Why a stage after the first success did not run with ``attitude = "minimize"``.
_REFINING = "a plan was found; the shooting stage looks for a smaller final attitude change"


def _final_attitude(result: PlanResult) -> float:
    """The satellite's rotation [deg] from its start at the end of ``result``'s path."""
    return result.trajectory.attitude_figures()["attitude_final_deg"]


@dataclass(frozen=True)
class AutoOptions(PlannerOptions):
    """Options of the portfolio.

    Attributes:
        budget: Wall time [s] for all methods together (compilation of kernels not counted);
            0: no limit (deterministic). A method started within the budget finishes its
            current attempt (OVF its γ set); the RRT stops growing when the budget is spent.
        methods: The methods, in order (a subset of ``"ovf"``, ``"apf"``, ``"rrt_ovf"``,
            ``"rrt"``, ``"ompl_control"``; the last is skipped, as not run, without the ``[ompl]``
            extra).
        vertices: The RRT stage's vertex cap (0: the scenario's ``[planner.rrt]`` value, else
            20 000).
        seed: The RRT and OMPL stages' seed (``None``: the scenario's, else 0).
        t_f: Time of motion the returned path is retimed to for output [s].
        attitude: The satellite's attitude mode (``"free"``, ``"minimize"``, ``"hold"``,
            ``"target"``; :class:`~ovf_pin.planners._field.FieldOptions`). ``"free"``: each
            stage as the scenario sets it. Otherwise the stages that honour the mode run in
            it, the others are skipped, and ``"target"`` and ``"minimize"`` end with the
            ``shooting`` planner (module docstring).
        attitude_limit_deg: ``"hold"``'s bound on the satellite's rotation [deg]
            (``None``: the field planners' default, 5°).
        final_attitude_rpy_deg: ``"target"``'s final satellite attitude, world frame [deg]:
            [yaw] in the plane, [roll, pitch, yaw] in space.
        attitude_tolerance_deg: ``"target"``'s largest final attitude error [deg], also the
            shooting stage's; with ``"minimize"``, the final attitude change [deg] above which
            a success is refined by the shooting stage (``None``: the planners' default, 1°).
        attitude_gain: The field stages' attitude gain [1/s] (``None``: theirs).
        attitude_rate: The field stages' cap on the commanded satellite rate [rad/s]
            (``None``: theirs).
        attitude_damping: The field stages' attitude damping [(rad/rad)^2] (``None``: theirs).
    """

    budget: float = 30.0
    methods: tuple[str, ...] = PORTFOLIO
    vertices: int = 0
    seed: int | None = None
    t_f: float = 20.0
    attitude: str = "free"
    attitude_limit_deg: float | None = None
    final_attitude_rpy_deg: tuple[float, ...] | None = None
    attitude_tolerance_deg: float | None = None
    attitude_gain: float | None = None
    attitude_rate: float | None = None
    attitude_damping: float | None = None

    def validate(self) -> None:
        """A non-negative budget, known methods, no repeats; a known attitude mode."""
        self._nonnegative("budget", "vertices")
        self._positive("t_f")
        methods = tuple(self.methods)
        unknown = [m for m in methods if m not in KNOWN]
        if not methods or unknown or len(set(methods)) != len(methods):
            raise PlanningInputError(
                f"option methods must list some of {', '.join(KNOWN)} once each, got "
                f"{list(self.methods)!r}"
            )
        object.__setattr__(self, "methods", methods)
        if self.attitude not in ATTITUDE_MODES:
            raise PlanningInputError(
                f"option attitude must be one of {', '.join(ATTITUDE_MODES)}, got {self.attitude!r}"
            )
        for name in _ATTITUDE_NUMBERS:
            if getattr(self, name) is not None:
                (self._nonnegative if name == "attitude_damping" else self._positive)(name)
        angles = attitude_angles(self.final_attitude_rpy_deg)
        object.__setattr__(self, "final_attitude_rpy_deg", angles)


class AutoPlanner(Planner):
    """Runs OVF, APF, then a goal-biased RRT, within a time budget (module docstring).

    After :meth:`plan`, :attr:`producer` is the planner whose result was returned (its
    options and, for RRT, its tree are what a shortcut or retiming of the result needs).
    """

    name = "auto"
    Options = AutoOptions
    plans_poses = True  # its field stages plan the pose; its point-only stages are skipped
    attitude_modes = ATTITUDE_MODES  # its field stages run in the mode; the others are skipped

    def __init__(self, scenario: Any, options: Any = None, **overrides: Any):
        super().__init__(scenario, options, **overrides)
        self.producer: Planner | None = None
        if self.options.attitude == "target":  # refuse a missing or malformed R_T now
            final_attitude_rotation(self.options.final_attitude_rpy_deg, self.scenario.robot.dim)

    def _attitude_options(self, method: str) -> dict[str, Any]:
        """The attitude options ``auto`` passes to stage ``method`` (none for ``"free"``)."""
        o = self.options
        if o.attitude == "free":
            return {}
        out: dict[str, Any] = {"attitude": o.attitude}
        if o.attitude == "target":
            out["final_attitude_rpy_deg"] = o.final_attitude_rpy_deg
        names = ("attitude_tolerance_deg",) if method == "shooting" else _ATTITUDE_NUMBERS
        out.update({k: getattr(o, k) for k in names if getattr(o, k) is not None})
        return out

    def _stage(self, method: str, time_left: float | None) -> Planner:
        sc = self.scenario
        o = self.options
        if method == "ompl_control":
            more: dict[str, Any] = {} if o.seed is None else {"seed": int(o.seed)}
            if time_left is not None:
                more["time_limit"] = max(time_left, 1e-3)
            return make_planner(method, sc, **more)
        if method not in ("rrt", "rrt_ovf"):
            return make_planner(method, sc, **self._attitude_options(method))
        own = sc.options_for(method)
        overrides: dict[str, Any] = {k: v for k, v in RRT_DEFAULTS.items() if k not in own}
        if o.vertices:
            overrides["vertices"] = int(o.vertices)
        if o.seed is not None:
            overrides["seed"] = int(o.seed)
        if time_left is not None:
            overrides["time_limit"] = max(time_left, 1e-3)
        if method == "rrt_ovf" and "ovf" in o.methods:
            overrides["from_start"] = False  # the OVF stage has run from the start
        return make_planner(method, sc, **overrides)

    def _plan(self, target: np.ndarray) -> PlanResult:
        o = self.options
        watch = Stopwatch()  # the budget counts planning, not the compilation of kernels
        tried: list[dict[str, Any]] = []
        results: list[tuple[float, PlanResult, Planner]] = []  # (final distance [m], ...)
        stages = list(o.methods) + (["shooting"] if o.attitude in SHOOTING_MODES else [])
        # "minimize": the first success beyond the tolerance, its planner, method, attitude [deg]
        found: tuple[PlanResult, Planner, str, float] | None = None
        for k, method in enumerate(stages):
            left = o.budget - watch.work_s if o.budget > 0 else None
            if left is not None and left <= 0.0 and results:  # the first method always runs
                tried.append({"method": method, "status": "not_run", "message": "no time left"})
                continue
            if found is not None and method != "shooting":
                tried.append({"method": method, "status": "not_run", "message": _REFINING})
                continue
            skip = self._cannot(method)
            if skip:
                tried.append({"method": method, "status": "not_run", "message": skip})
                continue
            if left is not None and method in TIMED:  # share the time with the later ones
                later = [m for m in stages[k:] if m in TIMED and not self._cannot(m)]
                left *= TIMED[method] / sum(TIMED[m] for m in later)
            try:
                stage = self._stage(method, left)
            except MissingDependencyError as exc:
                tried.append({"method": method, "status": "not_run", "message": str(exc)})
                continue
            try:
                result = stage.plan(target)
            except OvfPinError as exc:
                if found is None:
                    raise
                # the refinement cannot run here: the success found stands
                tried.append({"method": method, "status": "error", "message": str(exc)})
                break
            spent = result.planning_time_s
            error = (
                None
                if result.trajectory is None
                else float(np.linalg.norm(result.trajectory.ee[-1] - target))
            )
            tried.append(
                {
                    "method": method,
                    "status": result.status.value,
                    "message": result.message,
                    "final_distance_m": error,
                    "time_s": spent,
                    **({} if left is None or method not in TIMED else {"time_limit_s": left}),
                }
            )
            results.append((np.inf if error is None else error, result, stage))
            final = _final_attitude(result) if result.success else None
            if final is not None:
                tried[-1]["attitude_final_deg"] = final
            if found is not None:  # the shooting stage after a success: the smaller attitude
                best = found
                if final is not None and final < found[3]:
                    best = (result, stage, method, final)
                self.producer = best[1]
                return self._wrap(best[0], best[2], tried, "")
            if final is not None:
                tolerance = (
                    o.attitude_tolerance_deg
                    or get_planner("shooting").Options.attitude_tolerance_deg
                )
                if o.attitude == "minimize" and "shooting" in stages[k + 1 :] and final > tolerance:
                    found = (result, stage, method, final)
                    continue
                self.producer = stage
                return self._wrap(result, method, tried, "")
        if found is not None:  # the shooting stage had no time, or could not run
            self.producer = found[1]
            return self._wrap(found[0], found[2], tried, "")

        if not results:  # every stage was skipped: the first one says why
            raise PlanningInputError(
                f"auto: no method of {list(stages)} can plan this "
                + "; ".join(f"({t['method']}: {t['message']})" for t in tried)
            )
        # The closest run is the one whose trajectory ended nearest the target.
        _, result, stage = min(results, key=lambda entry: entry[0])
        self.producer = stage
        summary = "; ".join(
            f"{t['method']}: {t['status']}"
            + ("" if t.get("final_distance_m") is None else f" {t['final_distance_m']:.4f} m away")
            for t in tried
        )
        return self._wrap(result, stage.name, tried, f"no method succeeded ({summary})")

    def _cannot(self, method: str) -> str:
        """Why stage ``method`` cannot plan this scenario in the attitude mode ("": it can)."""
        mode = self.options.attitude
        planner = get_planner(method)
        if self.scenario.target_orientation is not None and not planner.plans_poses:
            return "plans to points only"
        if method == "shooting":  # it reaches a final attitude (SHOOTING_MODES)
            return ""
        if mode not in planner.attitude_modes:
            return (
                f"does not control the satellite's attitude (attitude 'free' only); "
                f"attitude = {mode!r} was asked"
            )
        return ""

    def _wrap(
        self, result: PlanResult, method: str, tried: list[dict[str, Any]], note: str
    ) -> PlanResult:
        """``result`` as the portfolio's: method "auto", the producer in ``extras``."""
        extras = {**result.extras, "planned_by": method, "portfolio": tried}
        message = f"{method}: {result.message}"
        if note:
            message = f"{note}; closest: {message}"
        return dataclasses.replace(result, method=self.name, message=message, extras=extras)
