"""RRT's options: tree size, edge length and resolution, bisections, query tolerances."""

from __future__ import annotations

from dataclasses import dataclass

from ovf_pin.errors import PlanningInputError
from ovf_pin.planners.base import PlannerOptions

__all__ = ["MAX_BISECTIONS", "RRTOptions"]

#: Largest RRTOptions.max_bisections: 2^-60 of a sub-step is below double precision.
MAX_BISECTIONS = 60


@dataclass(frozen=True)
class RRTOptions(PlannerOptions):
    """RRT parameters.

    Attributes:
        vertices: Number of tree vertices, the root included (the paper: 100 000).
        step: Largest joint-space length of an edge [rad].
        resolution: Largest joint-space length of a checked sub-step of an edge [rad].
        max_bisections: How often a sub-step may be halved to certify it collision-free.
        tolerance: Final end-effector error accepted [m] (OVF's ε, 0.002 m, by default).
        connect_radius: Vertices whose end effector lies this close to the target [m] are
            joined to it by certified resolved-rate steps (up to 8 candidates, nearest
            first). 0 gives the paper's pure lookup: success only if a vertex lies within
            ``tolerance``. The paper does not state its tolerance; with 100 000 vertices the
            tree's end-effector positions lie a few millimetres apart, and a pure lookup finds
            22 % (2 mm), 56 % (5 mm) or 61 % (7 mm) of the free case-1 grid targets. The
            default 7 mm is half the spacing of the paper's 64 x 64 grid.
        seed: Seed of the ``numpy.random.Generator`` that samples the joint space.
        max_samples: Give up growing after this many samples (0: 50 x vertices).
        time_limit: Stop growing after this wall time of growth [s], compilation of kernels
            not counted (0: no limit). A tree
            cut by time depends on the machine's speed; the default keeps the tree a function
            of the seed.
        t_f: Time of motion the returned path is retimed to for output [s].
        goal_bias: Probability per iteration of a goal-biased extension instead of a random
            one (beyond the paper, for 6-7-DoF arms; 0: the paper's RRT). The vertex whose
            end effector is nearest the target is extended toward it by certified
            resolved-rate steps θ += J_D^# e (up to 10 per extension, each one edge with
            the same certificate and zero-momentum propagation). The tree then depends on
            the target: it is grown per query, stops at the first vertex within
            ``tolerance`` of the target (``vertices`` is the cap) and carries the target in
            its fingerprint.
        goal_step: Task-space length of one resolved-rate step, |e| <= goal_step [m]; the
            joint step is also kept within ``step``.
    """

    vertices: int = 100_000
    step: float = 0.05
    resolution: float = 0.025
    max_bisections: int = 3
    tolerance: float = 0.002
    connect_radius: float = 0.007
    seed: int = 0
    max_samples: int = 0
    t_f: float = 20.0
    goal_bias: float = 0.0
    goal_step: float = 0.02
    time_limit: float = 0.0

    def validate(self) -> None:
        """At least one vertex besides the root; positive lengths; tolerance >= 0."""
        if self.vertices < 2:
            raise PlanningInputError(
                f"option vertices must be at least 2 (the root and one more), got {self.vertices}"
            )
        self._positive("step", "resolution", "t_f", "goal_step")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise PlanningInputError(
                f"option goal_bias is a probability in [0, 1], got {self.goal_bias!r}"
            )
        self._nonnegative(
            "tolerance", "connect_radius", "max_bisections", "max_samples", "seed", "time_limit"
        )
        if self.max_bisections > MAX_BISECTIONS:
            raise PlanningInputError(
                f"option max_bisections must be at most {MAX_BISECTIONS} (each halves the "
                f"sub-step: {MAX_BISECTIONS} already reach 1e-18 of it), got {self.max_bisections}"
            )
