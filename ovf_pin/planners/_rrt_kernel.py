"""Compiled (numba) pieces of the RRT edge propagation and certification.

Each sub-step of an edge is one zero-momentum RKMK4 step of the base
(:func:`~ovf_pin.model._propagation_kernel.rkmk_step`, the step of
:mod:`ovf_pin.model.propagation` and :meth:`ovf_pin.model.FreeFloatingRobot.propagate`),
then a distance pass and the certificate (:func:`edge_certified`): for the paper's segments
the link end points (:func:`link_points`) against the clearances (:func:`certified`); with
real geometry or a satellite body the collision checker's witnesses and per-pair test
(:mod:`ovf_pin.geometry._certificate_kernel`).

:func:`grow_edge` runs a whole edge (its sub-steps and their bisections) in one compiled call,
making the Pinocchio/Coal calls of each sub-step through the compiled batch's ``RrtCalls``
(``ovf_pin/_native/batch.cpp``) by address: the same calls, in the same order, as
``EdgeKernel.substep`` makes through the bindings, so the edge ends bit for bit the same.

Base velocity layout is Pinocchio's: (v_x, v_y, ω_z) for a planar base, (v, ω) for a free
flyer, both in the base frame.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ovf_pin._native.phases import (
    RRT_CLEARANCE,
    RRT_CRBA,
    RRT_INTEGRATE,
    RRT_WITNESS,
    call_buffers,
)
from ovf_pin.geometry import _certificate_kernel
from ovf_pin.geometry._certificate_kernel import WitnessLayout
from ovf_pin.model._propagation_kernel import _BERNOULLI as _BERNOULLI
from ovf_pin.model._propagation_kernel import dexpinv, right_jacobian, rkmk_step

__all__ = [
    "EDGE_CALL_FAILED",
    "EDGE_DONE",
    "EDGE_REJECTED",
    "certified",
    "chain_of",
    "dexpinv",
    "edge_certified",
    "grow_block",
    "grow_edge",
    "link_points",
    "nearest_row",
    "right_jacobian",
    "rkmk_step",
    "step_toward",
]


@numba.njit(cache=True)
def certified(pts_a: np.ndarray, pts_b: np.ndarray, clear_sum: float, margin: float) -> bool:
    """Whether margin * (largest displacement of the link end points) < clear_sum."""
    best = 0.0
    for k in range(pts_a.shape[0]):
        s = 0.0
        for j in range(pts_a.shape[1]):
            d = pts_b[k, j] - pts_a[k, j]
            s += d * d
        if s > best:
            best = s
    return margin * np.sqrt(best) < clear_sum


@numba.njit(cache=True)
def edge_certified(
    clear_a: float,
    pts_a: np.ndarray,
    clear_b: float,
    pts_b: np.ndarray,
    margin: float,
    layout: WitnessLayout | None,
) -> bool:  # pragma: no cover - compiled
    """The certificate of a sub-step a -> b: per pair with real geometry, else the paper's.

    ``layout`` as :func:`grow_edge` takes it: the checker's witness layout, then its
    per-pair test (:func:`~ovf_pin.geometry._certificate_kernel.certifies`, ``pts`` the
    witnesses); None, then :func:`certified` on the link end points against clear_a +
    clear_b (numba compiles each case on its own, without the other's branch).
    """
    if layout is None:
        return certified(pts_a, pts_b, clear_a + clear_b, margin)
    return _certificate_kernel.certifies(pts_a, pts_b, margin, layout)


@numba.njit(cache=True)
def nearest_row(points: np.ndarray, lo: int, hi: int, x: np.ndarray, best_d2: float) -> int:
    """First row of points[lo:hi] strictly nearer to x than ``best_d2`` (squared), else -1."""
    best = -1
    n = x.shape[0]
    for i in range(lo, hi):
        s = 0.0
        for j in range(n):
            d = points[i, j] - x[j]
            s += d * d
        if s < best_d2:
            best_d2 = s
            best = i
    return best


def chain_of(model, joint_ids: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The serial arm as arrays for :func:`link_points`.

    Args:
        model: The Pinocchio model (base joint 1, then 1-DoF joints ``joint_ids``).
        joint_ids: Pinocchio indices of the arm joints, in chain order.

    Returns:
        (rotations (n, 3, 3) and translations (n, 3) of each arm joint's placement in its
        parent; axes (n, 3): unit axis of each joint in its own frame; kinds (n,): 0
        revolute, 1 prismatic).

    Raises:
        ValueError: For a joint that is neither revolute nor prismatic.
    """
    n = len(joint_ids)
    rotations = np.empty((n, 3, 3))
    translations = np.empty((n, 3))
    axes = np.zeros((n, 3))
    kinds = np.zeros(n, dtype=np.int64)
    for k, j in enumerate(joint_ids):
        m = model.jointPlacements[j]
        rotations[k] = m.rotation
        translations[k] = m.translation
        joint = model.joints[j]
        name = joint.shortname()
        kind = name.removeprefix("JointModel")
        if kind in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
            axes[k, "XYZ".index(kind[1])] = 1.0
            kinds[k] = 0 if kind[0] == "R" else 1
        elif kind in ("RevoluteUnaligned", "PrismaticUnaligned"):
            axes[k] = np.asarray(joint.extract().axis, dtype=float)
            kinds[k] = 0 if kind[0] == "R" else 1
        else:
            raise ValueError(f"joint {model.names[j]!r} is a {name}: not revolute or prismatic")
    return rotations, translations, axes, kinds


@numba.njit(cache=True)
def link_points(
    q: np.ndarray,
    nbq: int,
    rotations: np.ndarray,
    translations: np.ndarray,
    axes: np.ndarray,
    kinds: np.ndarray,
    ee_local: np.ndarray,
    dim: int,
) -> np.ndarray:
    """World positions (n+1, dim) of the arm joints P_1..P_n and the end effector [m].

    Forward kinematics of the serial chain from the base pose in q: planar (x, y, cos ψ,
    sin ψ) for nbq = 4, free flyer (x, y, z, quaternion x, y, z, w) for nbq = 7; then per
    joint the placement from its parent and its motion about (revolute, Rodrigues) or along
    (prismatic) its axis. ``ee_local`` is the end-effector point in the last joint's frame.
    """
    rot = np.zeros((3, 3))
    pos = np.zeros(3)
    if nbq == 4:
        c, s = q[2], q[3]
        rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1], rot[2, 2] = c, -s, s, c, 1.0
        pos[0], pos[1] = q[0], q[1]
    else:
        x, y, z, w = q[3], q[4], q[5], q[6]
        rot[0, 0] = 1.0 - 2.0 * (y * y + z * z)
        rot[0, 1] = 2.0 * (x * y - z * w)
        rot[0, 2] = 2.0 * (x * z + y * w)
        rot[1, 0] = 2.0 * (x * y + z * w)
        rot[1, 1] = 1.0 - 2.0 * (x * x + z * z)
        rot[1, 2] = 2.0 * (y * z - x * w)
        rot[2, 0] = 2.0 * (x * z - y * w)
        rot[2, 1] = 2.0 * (y * z + x * w)
        rot[2, 2] = 1.0 - 2.0 * (x * x + y * y)
        pos[0], pos[1], pos[2] = q[0], q[1], q[2]
    n = rotations.shape[0]
    out = np.empty((n + 1, dim))
    motion = np.empty((3, 3))
    tmp = np.empty((3, 3))
    for k in range(n):
        # Joint frame = parent frame * placement.
        tr = translations[k]
        pl = rotations[k]
        for i in range(3):
            pos[i] += rot[i, 0] * tr[0] + rot[i, 1] * tr[1] + rot[i, 2] * tr[2]
        for i in range(3):
            for j in range(3):
                tmp[i, j] = rot[i, 0] * pl[0, j] + rot[i, 1] * pl[1, j] + rot[i, 2] * pl[2, j]
        rot[:, :] = tmp
        for i in range(dim):
            out[k, i] = pos[i]
        theta = q[nbq + k]
        a = axes[k]
        if kinds[k] == 0:
            c, s = np.cos(theta), np.sin(theta)
            t = 1.0 - c
            motion[0, 0] = c + a[0] * a[0] * t
            motion[0, 1] = a[0] * a[1] * t - a[2] * s
            motion[0, 2] = a[0] * a[2] * t + a[1] * s
            motion[1, 0] = a[1] * a[0] * t + a[2] * s
            motion[1, 1] = c + a[1] * a[1] * t
            motion[1, 2] = a[1] * a[2] * t - a[0] * s
            motion[2, 0] = a[2] * a[0] * t - a[1] * s
            motion[2, 1] = a[2] * a[1] * t + a[0] * s
            motion[2, 2] = c + a[2] * a[2] * t
            for i in range(3):
                for j in range(3):
                    tmp[i, j] = (
                        rot[i, 0] * motion[0, j]
                        + rot[i, 1] * motion[1, j]
                        + rot[i, 2] * motion[2, j]
                    )
            rot[:, :] = tmp
        else:
            for i in range(3):
                pos[i] += theta * (rot[i, 0] * a[0] + rot[i, 1] * a[1] + rot[i, 2] * a[2])
    for i in range(dim):
        out[n, i] = (
            pos[i] + rot[i, 0] * ee_local[0] + rot[i, 1] * ee_local[1] + rot[i, 2] * ee_local[2]
        )
    return out


@numba.njit(cache=True)
def step_toward(theta: np.ndarray, x: np.ndarray, step: float) -> tuple[np.ndarray, float]:
    """The joint step (n,) [rad] from theta toward x, at most ``step`` long, and its length.

    The length is 0 when x lies within 1e-12 rad of theta (no edge to grow).
    """
    delta = x - theta
    length = math.sqrt(np.dot(delta, delta))  # BLAS ddot, as numpy's ``delta @ delta``
    if length < 1e-12:
        return delta, 0.0
    if length > step:
        delta *= step / length
        length = step
    return delta, length


#: Outcomes of :func:`grow_edge`.
EDGE_DONE, EDGE_REJECTED, EDGE_CALL_FAILED = 0, 1, 2


@numba.njit(cache=True)
def _substep_end(
    fns: np.ndarray,
    calls: int,
    q: np.ndarray,
    g: np.ndarray,
    joints_to: np.ndarray,
    arm: tuple,
    layout: WitnessLayout | None,
) -> tuple[int, np.ndarray, np.ndarray, float, np.ndarray]:  # pragma: no cover - compiled
    """The end (q, G, clearance, points) of one zero-momentum sub-step q -> joints_to.

    ``EdgeKernel.substep`` before its certificate: CRBA at the middle and end joints,
    :func:`rkmk_step`, ``integrate`` (joint part set to joints_to exactly), then the distance
    pass: with real geometry (a ``layout``) the witness from ``RrtCalls.witness``'s raw data
    (:func:`~ovf_pin.geometry._certificate_kernel.fill_witness`), else the clearance and
    :func:`link_points`. The first entry is 0, or EDGE_CALL_FAILED if a C++ call failed.
    ``arm``, ``layout``: as :func:`grow_edge`.
    """
    nbq, rotations, translations, axes, kinds, ee_local, dim = arm
    nv = q.shape[0] - nbq + g.shape[0]
    theta_a = q[nbq:]
    delta = joints_to - theta_a
    mid = theta_a + 0.5 * delta
    mass_mid = np.empty((nv, nv))
    mass_end = np.empty((nv, nv))
    q_b = np.empty(q.shape[0])
    if call_buffers(fns[RRT_CRBA], calls, mid, mid, mass_mid) != 0:
        return EDGE_CALL_FAILED, q, g, 0.0, np.empty((0, dim))
    if call_buffers(fns[RRT_CRBA], calls, joints_to, joints_to, mass_end) != 0:
        return EDGE_CALL_FAILED, q, g, 0.0, np.empty((0, dim))
    step, g_b = rkmk_step(g, mass_mid, mass_end, delta, _BERNOULLI)
    if call_buffers(fns[RRT_INTEGRATE], calls, q, step, q_b) != 0:
        return EDGE_CALL_FAILED, q, g, 0.0, np.empty((0, dim))
    q_b[nbq:] = joints_to  # exact joint end point, as the Python sub-step
    if layout is None:
        out = np.empty(1)
        if call_buffers(fns[RRT_CLEARANCE], calls, q_b, q_b, out) != 0:
            return EDGE_CALL_FAILED, q, g, 0.0, np.empty((0, dim))
        pts = link_points(q_b, nbq, rotations, translations, axes, kinds, ee_local, dim)
        return 0, q_b, g_b, out[0], pts
    raw = np.empty(_certificate_kernel.raw_size(layout))
    if call_buffers(fns[RRT_WITNESS], calls, q_b, q_b, raw) != 0:
        return EDGE_CALL_FAILED, q, g, 0.0, np.empty((0, dim))
    pts = np.empty(_certificate_kernel.witness_shape(layout))
    clear = _certificate_kernel.fill_witness(pts, raw, layout)
    return 0, q_b, g_b, clear, pts


@numba.njit(cache=True)
def grow_edge(
    fns: np.ndarray,
    calls: int,
    start: tuple,
    joints_to: np.ndarray,
    length: float,
    growth: np.ndarray,
    arm: tuple,
    layout: WitnessLayout | None,
) -> tuple[int, np.ndarray, np.ndarray, float, np.ndarray]:  # pragma: no cover - compiled
    """Propagate and certify the edge q_from -> joints_to: ``rrt.edges.certified_edge`` compiled.

    ceil(length / resolution) sub-steps toward equally spaced joint targets; a sub-step
    whose end touches an obstacle rejects the edge; one whose motion the certificate
    (:func:`edge_certified`, margin) cannot vouch for is split at its middle joints, first
    half first, up to ``max_bisections`` times. The order of the sub-steps and splits is
    that of the recursive ``EdgeKernel.substep``.

    Args:
        fns: :func:`ovf_pin._native.phases.rrt_addresses`.
        calls: The ``RrtCalls`` object's address.
        start: (q_from, the start configuration (nq,); G (nb, n) there, C-ordered; the
            clearance there [m]; the link end points (n+1, dim) there [m], world frame, or
            with real geometry the witness (rows, dim) of the checker's motion certificate).
        joints_to: Joint positions (n,) at the end [rad].
        length: Joint-space length of the edge [rad].
        growth: float (4,), as :func:`grow_block` takes it: the largest edge length
            [rad] (not read here), the largest sub-step length [rad], how often a sub-step
            may be halved, the certificate's margin
            (:data:`~ovf_pin.geometry.certificate.ARC_MARGIN`).
        arm: The arguments of :func:`link_points` after ``q``: (nbq, the base configuration
            size, 4 planar or 7 free flyer; rotations (n, 3, 3), translations (n, 3) [m],
            axes (n, 3) and kinds (n,) of the joints, as :func:`chain_of` gives them;
            ee_local, the end-effector point in the last joint's frame (3,) [m]; dim, 2
            planar or 3). Only nbq and dim are read with real geometry.
        layout: With real geometry (capsules, meshes) or a satellite body, the checker's
            :class:`~ovf_pin.geometry._certificate_kernel.WitnessLayout`: the points are
            its witnesses and the certificate its per-pair one; None for the paper's
            segments (link end points, :func:`certified`).

    Returns:
        (EDGE_DONE, q, G, clearance, points) at the end; EDGE_REJECTED or
        EDGE_CALL_FAILED (then read ``RrtCalls.last_error``) with the last certified state.
    """
    nbq = arm[0]
    q_from, g_from, clear, pts_from = start
    resolution, max_bisections, margin = growth[1], int(growth[2]), growth[3]
    n_sub = max(1, math.ceil(length / resolution))
    theta0 = q_from[nbq:].copy()
    n = theta0.shape[0]
    q, g, pts = q_from.copy(), g_from.copy(), pts_from.copy()
    targets = np.empty((max_bisections + 2, n))  # pending sub-step ends, last on top
    depths = np.empty(max_bisections + 2, dtype=np.int64)
    for k in range(1, n_sub + 1):
        targets[0] = theta0 + (joints_to - theta0) * (k / n_sub)
        depths[0] = max_bisections
        top = 0
        while top >= 0:
            target = targets[top].copy()
            depth = depths[top]
            top -= 1
            code, q_b, g_b, clear_b, pts_b = _substep_end(fns, calls, q, g, target, arm, layout)
            if code != 0:
                return code, q, g, clear, pts
            if clear_b <= 0.0:
                return EDGE_REJECTED, q, g, clear, pts
            if edge_certified(clear, pts, clear_b, pts_b, margin, layout):
                q, g, clear, pts = q_b, g_b, clear_b, pts_b
                continue
            if depth <= 0:
                return EDGE_REJECTED, q, g, clear, pts
            top += 1  # the second half, after
            targets[top] = target
            depths[top] = depth - 1
            top += 1  # the first half, now: to the middle joints
            targets[top] = 0.5 * (q[nbq:] + target)
            depths[top] = depth - 1
    return EDGE_DONE, q, g, clear, pts


@numba.njit(cache=True)
def grow_block(
    fns: np.ndarray,
    calls: int,
    block: np.ndarray,
    kd_index: np.ndarray,
    kd_d2: np.ndarray,
    state: np.ndarray,
    limits: np.ndarray,
    joints: np.ndarray,
    q: np.ndarray,
    parent: np.ndarray,
    ee: np.ndarray,
    cost: np.ndarray,
    reactions: np.ndarray,
    clears: np.ndarray,
    points: np.ndarray,
    growth: np.ndarray,
    arm: tuple,
    layout: WitnessLayout | None,
) -> int:  # pragma: no cover - compiled
    """The plain tree's growth loop of ``RRTPlanner.build`` over one block of samples, compiled.

    Per sample, as the Python loop: the nearest vertex (the KD-tree's answer for the sample,
    unless a vertex added since the tree was built is strictly nearer, :func:`nearest_row`),
    the step toward the sample shortened to ``step``, :func:`grow_edge`, and the new vertex
    written into the growth arrays. Returns to Python (which rebuilds the KD-tree, reports
    progress and draws the next block) when the block is used up, when the vertices not in
    the KD-tree reach ``rebuild_every``, when the count is a multiple of ``report_every``, or
    when the tree is full or the samples exhausted.

    Args:
        fns: :func:`ovf_pin._native.phases.rrt_addresses`.
        calls: The ``RrtCalls`` object's address.
        block: The samples (B, n) [rad].
        kd_index: The KD-tree's nearest vertex per sample (B,) (ignored while ``state[5]``
            is 0: no KD-tree yet).
        kd_d2: Its squared distance per sample (B,) [rad^2].
        state: int64 (6,), updated: next sample j, vertex count, samples, rejected edges,
            the vertices in the KD-tree [0, indexed), whether there is a KD-tree.
        limits: int64 (4,): capacity, max samples, rebuild_every, report_every.
        joints: Joint positions (capacity, n) [rad]; rows [0, count) valid, new vertices
            appended (as in every growth array below).
        q: Configurations (capacity, nq).
        parent: Parent vertex (capacity,) int64.
        ee: End-effector positions (capacity, dim) [m], world frame.
        cost: Joint-space path length from the root (capacity,) [rad].
        reactions: G (capacity, nb, n).
        clears: Clearances (capacity,) [m].
        points: Link end points (capacity, n+1, dim) [m], world frame (with real geometry
            the witnesses, (capacity, rows, dim)).
        growth: step [rad], resolution [rad], max bisections, certificate margin.
        arm: As :func:`grow_edge`.
        layout: As :func:`grow_edge`.

    Returns:
        0, or EDGE_CALL_FAILED if a C++ call failed (read ``RrtCalls.last_error``).
    """
    j, count, samples, rejected = state[0], state[1], state[2], state[3]
    indexed, has_kd = state[4], state[5]
    cap, max_samples, rebuild_every, report_every = limits[0], limits[1], limits[2], limits[3]
    step = growth[0]
    nbq = arm[0]
    code = 0
    while count < cap and samples < max_samples and j < block.shape[0]:
        samples += 1
        best_i, best_d = -1, np.inf
        if has_kd != 0:
            best_i, best_d = kd_index[j], kd_d2[j]
        k = nearest_row(joints, indexed, count, block[j], best_d)
        if k >= 0:
            best_i = k
        theta_i = joints[best_i]
        delta, length = step_toward(theta_i, block[j], step)
        j += 1
        if length == 0.0:
            rejected += 1
            continue
        start = (q[best_i], reactions[best_i], clears[best_i], points[best_i])
        code, q_new, g_new, clear_new, pts_new = grow_edge(
            fns, calls, start, theta_i + delta, length, growth, arm, layout
        )
        if code == EDGE_CALL_FAILED:
            break
        if code == EDGE_REJECTED:
            code = 0
            rejected += 1
            continue
        joints[count] = q_new[nbq:]
        q[count] = q_new
        parent[count] = best_i
        ee[count] = pts_new[-1]
        cost[count] = cost[best_i] + length
        reactions[count] = g_new
        clears[count] = clear_new
        points[count] = pts_new
        count += 1
        if count - indexed >= rebuild_every or count % report_every == 0:
            break
    state[0], state[1], state[2], state[3] = j, count, samples, rejected
    return code
