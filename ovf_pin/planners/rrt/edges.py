"""RRT edges: straight joint-space motions propagated at zero momentum and certified."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from ovf_pin import _native
from ovf_pin._native import phases
from ovf_pin.errors import PlanningInputError
from ovf_pin.geometry.certificate import ARC_MARGIN
from ovf_pin.model.propagation import propagate_segment
from ovf_pin.planners import _rrt_kernel

__all__ = ["EdgeKernel", "certified_edge"]


class EdgeKernel:
    """Zero-momentum propagation and certification of straight joint-space edges.

    The arithmetic of :meth:`~ovf_pin.model.FreeFloatingRobot.propagate` (one RKMK4 step per
    sub-step, G = -M_bb^-1 M_bm from CRBA) and the checker's motion certificate, with its own
    Pinocchio and Coal data: per sub-step two ``pin.crba``, one ``pin.integrate`` and one
    ``pin.computeDistances``; the small dense algebra between them (the solves, the RKMK
    stages with the base's right Jacobian, the certificate, the forward kinematics of the link
    end points) is compiled in :mod:`ovf_pin.planners._rrt_kernel`.

    Two certificates, both those of :class:`~ovf_pin.geometry.CollisionChecker`: with real
    geometry (capsules, meshes) or a satellite body that moves with the base, the checker's
    witnesses and per-pair motion bounds (:mod:`ovf_pin.geometry._certificate_kernel`),
    which certify every point of every body; for the paper's segments, the link end points
    against the clearances at both ends (the same floats as the paper's RRT).

    With the compiled batch of :mod:`ovf_pin._native`, a whole edge is one compiled call
    (:func:`~ovf_pin.planners._rrt_kernel.grow_edge`), its Pinocchio/Coal calls made by C++
    (``RrtCalls``); without it, :meth:`substep` makes them through the bindings: the same
    calls on the same data, so the same edges bit for bit.

    Args:
        robot: The robot (planar or free-flyer base, any number of 1-DoF joints).
        checker: Its collision checker; the geometry model and distance requests are copied.
    """

    def __init__(self, robot: Any, checker: Any):
        model = robot.model
        self.model = model
        self.nb, self.nbq, self.nv, self.dim = robot.nb, robot.nbq, robot.nv, robot.dim
        self._crba_data = model.createData()
        self._scratch_q = pin.neutral(model)  # base pose of the CRBA calls (M ignores it)
        self._gmodel = checker.geometry_model
        self._fk_data = model.createData()
        self._gdata = checker.geometry_data("all")  # the checker's request settings
        # The Coal results as wrappers fetched once (Pinocchio's containers hand out
        # references, so they see every later pass).
        self._results = list(self._gdata.distanceResults)
        self._checker = checker
        # Whether the certificate is the checker's per-pair one (real geometry, a satellite
        # body); else its witness is the link end points and its test the paper's.
        self._generic = not checker._legacy_bound
        self._joint_placements = [
            self._fk_data.oMi[robot.joint_id(k)] for k in range(robot.n_joints)
        ]
        frame = model.frames[robot._ee_frame_id]
        self._ee_placement = self._fk_data.oMi[frame.parentJoint]
        self._ee_local = frame.placement.translation.copy()
        self.n_points = robot.n_joints + 1
        joint_ids = [robot.joint_id(k) for k in range(robot.n_joints)]
        # Link end points by the compiled forward kinematics of the chain when the end
        # effector hangs on the last joint and the base is planar (nq 4) or a free flyer
        # (nq 7), as for every FreeFloatingRobot; else read them from Pinocchio's
        # placements after the distance pass.
        self._chain = None
        if frame.parentJoint == joint_ids[-1] and robot.nbq in (4, 7):
            try:
                self._chain = _rrt_kernel.chain_of(model, joint_ids)
            except ValueError:  # a joint type the compiled kinematics does not know
                self._chain = None
        chain = self._chain or _rrt_kernel.chain_of(model, [])
        self._arm = (self.nbq, *chain, self._ee_local, self.dim)  # grow_edge's ``arm``
        self._layout = checker._layout if self._generic else None  # grow_edge's ``layout``
        # Whole edges in one compiled call, their Pinocchio/Coal calls through the native
        # batch (the paper's segments need the compiled link points); else sub-step by
        # sub-step from Python (the same numbers, slower).
        self._calls = None
        compiled = self._generic or self._chain is not None
        if compiled and (native := _native.load()):
            self._calls = native.RrtCalls(
                model, self._crba_data, self._fk_data, self._gmodel, self._gdata
            )
            if self._generic:
                self._calls.set_witness(*checker.witness_joints)
            self._fns = phases.rrt_addresses(native)

    def reaction(self, joints: np.ndarray) -> np.ndarray:
        """G (nb, n) = -M_bb^-1 M_bm at joint positions ``joints`` (n,)."""
        q = self._scratch_q
        q[self.nbq :] = joints
        m = pin.crba(self.model, self._crba_data, q)
        nb = self.nb
        _, _, x, info = _dgesv(m[:nb, :nb], m[:nb, nb:])
        if info != 0:
            raise PlanningInputError(f"singular base inertia at joints {joints.tolist()}")
        return -x

    def clearance_and_points(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Smallest distance over every checked pair [m] and the link end points at ``q``.

        The points (n+1, dim) are the joints P_1..P_n and the end effector, world frame; with
        the per-pair certificate, the checker's witness instead (``witness_shape``; its last
        row is the end effector), from this kernel's own distance pass.
        """
        pin.computeDistances(self.model, self._fk_data, self._gmodel, self._gdata, q)
        if self._generic:
            return self._checker._witness_from(self._fk_data, self._results)
        clearance = min([r.min_distance for r in self._results], default=math.inf)
        dim = self.dim
        if self._chain is not None:
            pts = _rrt_kernel.link_points(q, self.nbq, *self._chain, self._ee_local, dim)
            return float(clearance), pts
        pts = np.empty((self.n_points, dim))
        for k, placement in enumerate(self._joint_placements):
            pts[k] = placement.translation[:dim]
        pts[-1] = self._ee_placement.act(self._ee_local)[:dim]
        return float(clearance), pts

    def substep(
        self,
        q: np.ndarray,
        g: np.ndarray,
        clear_a: float,
        pts_a: np.ndarray,
        joints_to: np.ndarray,
        depth: int,
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """Propagate q -> ``joints_to`` at zero momentum and certify it; None if rejected.

        The end must be clear; the motion in between is certified when no pair can reach
        contact along it (:func:`~ovf_pin.planners._rrt_kernel.edge_certified`, see
        :mod:`ovf_pin.planners.rrt`), else the sub-step is halved up to ``depth`` times. The
        fallback of the compiled :func:`~ovf_pin.planners._rrt_kernel.grow_edge`, which
        makes the same calls in the same order.

        Args:
            q: Start configuration (nq,).
            g: G (nb, n) at the start joints.
            clear_a: Clearance at the start [m].
            pts_a: Link end points (n+1, dim) at the start [m] (or the witness).
            joints_to: Joint positions (n,) at the end.
            depth: Bisections left.

        Returns:
            (q, G, clearance, link end points or witness) at the end.
        """
        theta_a = q[self.nbq :]
        try:
            q_b, g_b = propagate_segment(
                self.model, self._crba_data, self._scratch_q, q, joints_to, g
            )
        except ZeroDivisionError:
            raise _singular(theta_a, joints_to) from None
        clear_b, pts_b = self.clearance_and_points(q_b)
        if clear_b <= 0.0:
            return None
        if _rrt_kernel.edge_certified(clear_a, pts_a, clear_b, pts_b, ARC_MARGIN, self._layout):
            return q_b, g_b, clear_b, pts_b
        if depth <= 0:
            return None
        mid = 0.5 * (theta_a + joints_to)
        first = self.substep(q, g, clear_a, pts_a, mid, depth - 1)
        if first is None:
            return None
        return self.substep(*first, joints_to, depth - 1)


def _singular(joints_from: np.ndarray, joints_to: np.ndarray) -> PlanningInputError:
    """The error of a singular base inertia or RKMK Jacobian on a motion between joints."""
    return PlanningInputError(
        f"singular base inertia or RKMK Jacobian between joints "
        f"{np.asarray(joints_from).tolist()} and {np.asarray(joints_to).tolist()}; check the "
        "URDF's satellite <inertial>"
    )


def certified_edge(
    kernel: EdgeKernel,
    q_from: np.ndarray,
    g_from: np.ndarray,
    clear_from: float,
    pts_from: np.ndarray,
    joints_to: np.ndarray,
    length: float,
    resolution: float,
    max_bisections: int,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
    """Propagate and certify the edge q_from -> joints_to in sub-steps; None if rejected.

    One compiled call (:func:`~ovf_pin.planners._rrt_kernel.grow_edge`) with the native
    batch, else :meth:`EdgeKernel.substep` per sub-step: the same edge bit for bit.

    Args:
        kernel: The edge kernel of the scenario.
        q_from: Start configuration (nq,).
        g_from: Zero-momentum map G (nb, n) at the start.
        clear_from: Clearance at the start [m].
        pts_from: Link end points (n+1, dim) at the start [m], world frame (or the witness,
            see :meth:`EdgeKernel.clearance_and_points`).
        joints_to: Joint positions (n,) at the end.
        length: Joint-space length of the edge [rad].
        resolution: Largest sub-step length [rad].
        max_bisections: How often a sub-step may be halved.

    Returns:
        (q (nq,), G (nb, n), clearance [m], link end points or witness) at the end.
    """
    calls = kernel._calls
    if calls is not None:
        try:
            start = (
                np.ascontiguousarray(q_from, dtype=float),
                np.ascontiguousarray(g_from, dtype=float),
                float(clear_from),
                np.ascontiguousarray(pts_from, dtype=float),
            )
            growth = np.array([length, resolution, max_bisections, ARC_MARGIN], dtype=float)
            code, q, g, clear, pts = _rrt_kernel.grow_edge(
                kernel._fns, calls.address, start, np.ascontiguousarray(joints_to, dtype=float),
                float(length), growth, kernel._arm, kernel._layout,
            )  # fmt: skip
        except ZeroDivisionError:
            raise _singular(q_from[kernel.nbq :], joints_to) from None
        if code == _rrt_kernel.EDGE_DONE:
            return q, g, clear, pts
        if code == _rrt_kernel.EDGE_REJECTED:
            return None
        raise RuntimeError(f"the native RRT sub-step failed: {calls.last_error}")
    n_sub = max(1, math.ceil(length / resolution))
    theta_a = q_from[kernel.nbq :]
    q, g, clear, pts = q_from, g_from, clear_from, pts_from
    for k in range(1, n_sub + 1):
        target = theta_a + (joints_to - theta_a) * (k / n_sub)
        out = kernel.substep(q, g, clear, pts, target, max_bisections)
        if out is None:
            return None
        q, g, clear, pts = out
    return q, g, clear, pts
