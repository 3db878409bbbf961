"""The rapidly exploring random tree (RRT) baseline: Rybus (2022), Section 4.2, refs. [14], [16].

One tree is grown in the joint space from the initial state until it has a given number of
vertices (100 000 in the paper). It is not aimed at a target: one tree answers every target of
an effectiveness map. Each vertex holds the full configuration, base pose included. The base
pose of a free-floating system depends on the joint path, so it is propagated edge by edge
through the zero-momentum relation v_b = -M_bb^-1 M_bm θ̇ (eq. 15), by RKMK4 sub-steps along
each straight joint-space edge (:meth:`~ovf_pin.model.FreeFloatingRobot.propagate`).

Extension: sample joint positions uniformly within the limits, take the nearest vertex in the
joint space (Euclidean), step at most ``step`` towards the sample. The edge is checked at
sub-steps no longer than ``resolution`` (joint-space distance): each sub-step's end must be
clear of the enlarged obstacles, and the motion in between is certified with the clearances:
every point of a link moves at most δ (the largest displacement of the segment end points,
times 1.05 for the curvature of a short arc); if δ >= d_a + d_b (clearances at the two ends)
the sub-step is halved, up to ``max_bisections`` times, and the edge is rejected if it still
cannot be certified. Sampling within the limits of a box keeps every edge within them.

A query looks for a vertex whose end effector lies within ``tolerance`` of the target (the
paper's lookup). Beyond the paper, vertices within ``connect_radius`` are then joined to the
target by a few resolved-rate steps θ += J_D^# (P_T - P_ee), each propagated and certified like
a tree edge, so that a successful RRT plan ends within ε of the target like OVF's. The answer
is the joint path from the root, with that final connection.

Goal bias (beyond the paper, option ``goal_bias``): with that probability per iteration the
vertex whose end effector is nearest the target is extended toward it by certified
resolved-rate steps instead of toward a random sample; the tree then belongs to one target
and is grown per query (see :class:`RRTOptions`).

Speed: the sub-step algebra (G at the middle and end, the RKMK4 stages with the base's
right Jacobian, the certificate, the link end points and the nearest-neighbour buffer) runs
compiled (:mod:`ovf_pin.planners._rrt_kernel`, numba) around the Pinocchio CRBA, integrate and
Coal distance calls; the tree is the one of the plain NumPy formulation kept in
``tests/rrt_reference.py``: the same parents, joints, costs and base poses bit for bit (both
propagate with the one compiled RKMK step of :mod:`ovf_pin.model._propagation_kernel`), the
end effectors bit for bit in the plane and within 1e-15 m in 3D, where the kernel's own
forward kinematics of the link end points rounds differently from Pinocchio's. With the
compiled batch of :mod:`ovf_pin._native`, whole edges and the plain tree's whole growth loop
run compiled too, those calls made by C++ (``RrtCalls``): the same tree bit for bit, about 3x
faster on the paper's segments, 4x on meshes; Python then only draws the sample blocks and
rebuilds the KD-tree. With real geometry (capsules, meshes) or a satellite body the
certificate is the collision checker's per-pair one, compiled in
:mod:`ovf_pin.geometry._certificate_kernel`; the sub-step loop of
``planners/rrt/edges.py`` is the fallback without the compiled batch.
"""

from __future__ import annotations

from ovf_pin.planners.rrt.options import MAX_BISECTIONS as MAX_BISECTIONS
from ovf_pin.planners.rrt.options import RRTOptions
from ovf_pin.planners.rrt.planner import RRTPlanner
from ovf_pin.planners.rrt.polyline import polyline_trajectory as polyline_trajectory
from ovf_pin.planners.rrt.tree import RRTTree

__all__ = ["RRTOptions", "RRTPlanner", "RRTTree"]
