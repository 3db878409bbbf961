"""Zero-momentum propagation of the base along joint paths: straight segments and curves.

At zero momentum the base velocity is v_b = G(θ) θ̇ with G = -M_bb^-1 M_bm (Rybus 2022,
eq. 15), linear in θ̇: the base pose depends on the joint path, not on its timing. Along a path
θ(s) the base follows dq_b/ds = G(θ(s)) θ'(s), integrated here by RKMK4 steps in s on the
base's Lie group (SE(2) or SE(3)), the stages compiled in
:mod:`ovf_pin.model._propagation_kernel`:

* :func:`propagate_segment`: one step along a straight joint segment (the step of
  :meth:`FreeFloatingRobot.propagate <ovf_pin.model.FreeFloatingRobot.propagate>` and of the
  RRT's edges, whose compiled growth makes the same calls from C++);
* :func:`propagate_along`: steps along any path θ(s) (the retimed paths of
  :mod:`ovf_pin.retime`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ovf_pin.model._propagation_kernel import _BERNOULLI, rkmk_increment, rkmk_step

if TYPE_CHECKING:
    from ovf_pin.model.robot import FreeFloatingRobot

__all__ = ["propagate_along", "propagate_segment"]


def propagate_segment(
    model: pin.Model,
    data: pin.Data,
    scratch_q: np.ndarray,
    q: np.ndarray,
    joints_to: np.ndarray,
    g_from: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Move the joints straight to ``joints_to`` at zero momentum: one RKMK4 step of the base.

    θ(s) = θ_a + s Δθ for s in [0, 1]: G at the middle and end joints from two CRBA, the
    stages by :func:`~ovf_pin.model._propagation_kernel.rkmk_step`, then ``pin.integrate``;
    the error is O(|Δθ|^5), so split long segments.

    Args:
        model: The Pinocchio model, joint 1 the floating base.
        data: Data of ``model`` for the CRBA calls.
        scratch_q: A configuration (nq,) whose joints are overwritten: the base pose of the
            CRBA calls (M does not depend on it in the base-frame convention).
        q: Start configuration (nq,).
        joints_to: Joint positions (n,) at the end.
        g_from: G (nb, n) at the start joints.

    Returns:
        (q at the end (nq,), its joints exactly ``joints_to``; G at the end joints (nb, n)).

    Raises:
        ZeroDivisionError: A singular base inertia or RKMK Jacobian.
    """
    nbq = len(q) - len(joints_to)
    theta_a = q[nbq:]
    delta = joints_to - theta_a
    scratch_q[nbq:] = theta_a + 0.5 * delta
    mass_mid = pin.crba(model, data, scratch_q)
    scratch_q[nbq:] = joints_to
    mass_end = pin.crba(model, data, scratch_q)
    step, g_b = rkmk_step(g_from, mass_mid, mass_end, delta, _BERNOULLI)
    q_b = pin.integrate(model, q, step)
    q_b[nbq:] = joints_to  # exact joint end point, no round-off drift along a path
    return q_b, g_b


def propagate_along(
    robot: FreeFloatingRobot,
    q_start: np.ndarray,
    path: Any,
    s: np.ndarray,
    max_substep: float = 0.01,
    reaction: Any = None,
) -> np.ndarray:
    """Move the joints along θ(s) through the parameters ``s`` at zero momentum.

    The base follows dq_b/ds = ξ(s) = G(θ(s)) θ'(s) (eq. 15, base-frame twist), integrated by
    RKMK4 steps in s (configuration q_b exp(Ω), Ω' = dexp^-1(Ω) ξ), the step of
    :func:`propagate_segment` on curved paths too. Each interval of ``s`` is split so that no
    sub-step moves the joints more than ``max_substep`` [rad].

    Args:
        robot: The robot.
        q_start: Configuration (nq,) at s[0] (its joints are replaced by θ(s[0])).
        path: Callable ``path(s, order)``, vectorised: θ(s) (order 0), θ'(s) (order 1).
        s: Increasing path parameters (K+1,).
        max_substep: Largest joint-space length of one RKMK4 step [rad].
        reaction: Callable θ -> G (nb, n); ``robot.reaction`` by default.

    Returns:
        Configurations (K+1, nq) at the parameters ``s``.
    """
    model, nb, nbq = robot.model, robot.nb, robot.nbq
    g_of = robot.reaction if reaction is None else reaction
    s = np.asarray(s, dtype=float)
    th = path(s, 0)
    lengths = np.linalg.norm(np.diff(th, axis=0), axis=1)
    subs = np.maximum(1, np.ceil(lengths / max_substep).astype(int))
    # All sub-step boundaries and midpoints at once: one vectorised path evaluation.
    nodes = [s[:1]]
    for k, m in enumerate(subs):
        nodes.append(s[k] + (s[k + 1] - s[k]) * np.arange(1, 2 * m + 1) / (2 * m))
    nodes = np.concatenate(nodes)
    th_n, d1_n = path(nodes, 0), path(nodes, 1)
    xi = np.array([g_of(a) @ b for a, b in zip(th_n, d1_n, strict=True)])  # (2M+1, nb)
    step = np.zeros(model.nv)
    out = np.empty((len(s), robot.nq))
    q = np.array(q_start, dtype=float)
    q[nbq:] = th[0]
    out[0] = q
    j = 0  # index of the current sub-step start in nodes
    for k, m in enumerate(subs):
        h = float((s[k + 1] - s[k]) / m)
        for _ in range(m):
            step[:nb] = rkmk_increment(xi[j], xi[j + 1], xi[j + 2], h, _BERNOULLI)
            q = pin.integrate(model, q, step)
            j += 2
            q[nbq:] = th_n[j]
        q[nbq:] = th[k + 1]  # the grid point itself, no round-off drift
        out[k + 1] = q
    return out
