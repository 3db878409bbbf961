"""Limit-aware rest-to-rest retiming of planned paths.

At zero momentum the satellite's motion depends on the joint path, not on its timing: the base
velocity is v_b = G(θ) θ̇ with G = -M_bb^-1 M_bm (Rybus 2022, eq. 15), linear in θ̇. Any time
law along a joint path θ(s) therefore keeps the base path. This module takes a planned
:class:`~ovf_pin.trajectory.Trajectory` of any planner, builds its geometric joint path θ(s)
and times it with TOPP-RA (``toppra``, Pham and Pham 2018) so that the motion starts and ends
at rest within the URDF's joint velocity limits (``model.velocityLimit``) and effort limits
(``model.effortLimit``).

Torques are those of the *reduced* free-floating dynamics seen by the joints (zero base wrench,
zero momentum, zero gravity). The base rows of M(q) v̇ + c(q, v) = [0; τ] give the base
acceleration a_b = -M_bb^-1 (M_bm θ̈ + c_b); the joint rows then give

    τ = H*(θ) θ̈ + c*(θ, θ̇),   H* = M_mm - M_mb M_bb^-1 M_bm,   c* = c_m - M_mb M_bb^-1 c_b,

with c = ``pin.nonLinearEffects`` at v = [G θ̇; θ̇] (quadratic in θ̇) and M = ``pin.crba``. In
the base-frame velocity convention neither depends on the base pose, so τ depends on the joints
alone (:class:`ReducedDynamics`).

Geometric paths:
    * ``"hermite"`` (OVF, APF: states of an integrated ODE): the piecewise-cubic Hermite curve
      through the planned joint positions with the planned joint rates as tangents, the path
      parameter s being the planner's own time [s]. It is C1, passes through every planned
      state, and has the planned direction of motion at each of them.
    * ``"polyline"`` (RRT: straight certified edges): the straight segments between vertices.
      A polyline has corners, which no finite torque can turn at speed, so the motion stops at
      every corner (each segment is timed rest to rest); shortcut RRT paths first
      (:mod:`ovf_pin.planners.shortcut`) to have few corners.

The output trajectory samples the time law at the TOPP-RA grid points; its base poses are
re-propagated along the output joint path at zero momentum by RKMK4 sub-steps
(:func:`~ovf_pin.model.propagation.propagate_along`: the step of
:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`, on curved pieces too), not interpolated.

Modes: time-optimal (``t_f=None``), or a given time of motion t_f: the slowest uniform scaling
of the time-optimal law that ends at t_f (time by k = t_f / T*, rates by 1/k, torques by 1/k^2
since c* is quadratic in θ̇ and there is no gravity). A t_f shorter than the optimum is the
status ``tf_too_short``. A joint whose limit is zero, negative or missing is "unlimited" for
that quantity; it is reported in :attr:`RetimeResult.unlimited`. TOPP-RA sees velocity bounds
of at most 1e5 rad/s (an unlimited joint's too, when efforts are limited): its solver fails on
larger ones.
"""

from __future__ import annotations

from ovf_pin.model.propagation import propagate_along
from ovf_pin.retime.dynamics import ReducedDynamics
from ovf_pin.retime.limits import JointLimits, RetimeOptions
from ovf_pin.retime.paths import joint_path_kind
from ovf_pin.retime.result import RetimeResult, RetimeStatus
from ovf_pin.retime.retiming import retime
from ovf_pin.retime.time_law import TimeLaw

__all__ = [
    "JointLimits",
    "ReducedDynamics",
    "RetimeOptions",
    "RetimeResult",
    "RetimeStatus",
    "TimeLaw",
    "joint_path_kind",
    "propagate_along",
    "retime",
]
