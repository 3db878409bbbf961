"""The inner loop of the force-field planners (OVF, APF) for planar and spatial systems.

At every step a field needs, at the configuration q: the end effector P_ee, for each
obstacle the closest approach of the arm (d_i, P_r on the arm, P_D on the enlarged obstacle,
the body that carries P_r), the generalized Jacobian J_D (eq. 16) at P_ee and at each P_r, and
whether the segment P_ee -> P_T meets each enlarged obstacle. :class:`FieldKernel` computes
them with one ``computeJointJacobians``, one ``crba`` and one ``computeDistances`` per step;
the algebra on them is compiled with numba (plain loops, no BLAS reductions, so the planar
numbers are those of the float arithmetic they replace).

Geometry: the kernel reads only the contract of :class:`~ovf_pin.geometry.CollisionChecker`
(``geometry_model``, ``obstacle_pairs``, ``enlarged``). It never assumes the arm geometry are
segments: P_r and P_D are Coal's nearest points, and J_D is taken at the world point P_r for
the body of the arm object's ``parentJoint``. One refinement keeps the paper's numbers: where
an arm object *is* the paper's link segment (a zero-radius capsule from joint k to joint k+1),
Coal's nearest point, which sits a few 1e-17 m off the axis, is projected back onto the
segment between the joint positions. Case 1 is chaotic at the 1e-12 rad level, so
without this the planar results would move; with meshes the refinement does not apply.

J_D at a world point p on body b (world frame, dim x n):

    J_D(p) = S_b (J_v + J_ω × p)_m + (J_v + J_ω × p)_b G,      G = -M_bb^-1 M_bm (eq. 15),

with [J_v; J_ω] the spatial joint Jacobian at the world origin, ``_m`` its arm columns,
``_b`` its base columns and S_b the columns of the joints that support b (joints 1..j of a
serial chain: the point does not move with the joints after its body, except through the
base reaction G). In the plane only ω_z is kept and × p is (−ω_z p_y, ω_z p_x).

Pseudo-inverse of eq. (17), damped near singularities (:func:`pinv_add`): for the dim x k
block J of the k supporting joints,

    J^# f = J^T (J J^T + λ² I)^-1 f      (k >= dim; the minimum-norm solution when k > dim)
    J^# f = (J^T J + λ² I)^-1 J^T f      (k < dim; the least-squares solution)

with σ the smallest singular value of J and the damping law (Chiaverini 1997)

    λ² = 0                        if σ >= σ_ε,
    λ² = λ_max² (1 - (σ/σ_ε)²)    if σ <  σ_ε,

so λ is exactly zero away from singularities and J^# is then the Moore-Penrose inverse.

The compiled functions are cached on disk (numba ``cache=True``). Numba checks only the
timestamp of a function's own file: after editing this module, delete the ``*.nbi`` and
``*.nbc`` files in ``ovf_pin/planners/__pycache__`` so that callers in ``ovf.py`` and
``apf.py`` are recompiled too.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import coal
import numpy as np
import pinocchio as pin
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ovf_pin.geometry import reset_warm_start
from ovf_pin.model._dynamics_kernel import rk4_step
from ovf_pin.planners._lapack import gesv, syevd_min, syevd_work
from ovf_pin.scenario import Scenario

__all__ = [
    "PINV_WORK",
    "FieldKernel",
    "Frame",
    "add_force_rates",
    "capped_command",
    "field_parts",
    "field_work",
    "jd_at",
    "norm",
    "pinv_add",
    "pinv_into",
    "rk4_step",
    "segment_blocks",
]


# ---------------------------------------------------------------------- compiled algebra
@intrinsic
def _fma(typingctx, a, b, c):  # pragma: no cover - compiled
    """a * b + c rounded once (LLVM's fma), for numba code."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, inline="always")
def norm(x: np.ndarray) -> float:  # pragma: no cover - compiled
    """Euclidean norm of a short vector, summed in index order (no BLAS)."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return math.sqrt(s)


@njit(cache=True, inline="always")
def capped_command(e: np.ndarray, a: int, gain: float, max_rate: float) -> np.ndarray:
    # pragma: no cover - compiled
    """ω_cmd (a,) = gain e [rad/s], its norm (:func:`norm`) capped at max_rate [rad/s].

    e: (3,) rotation vector [rad]; a = 3, or a = 1 in the plane (the rate about z, e[2]).
    """
    w_cmd = np.empty(a)
    for i in range(a):
        w_cmd[i] = gain * (e[2] if a == 1 else e[i])
    size = norm(w_cmd)
    if size > max_rate:
        for i in range(a):
            w_cmd[i] *= max_rate / size
    return w_cmd


@njit(cache=True, inline="always")
def jd_at(jac: np.ndarray, p: np.ndarray, k: int, out: np.ndarray) -> None:  # pragma: no cover
    """J_D (dim, n) at the world point p (dim,) of a body supported by the first k joints.

    Args:
        jac: (2, r, n): [0] the arm columns, [1] the base columns times G, of the spatial
            Jacobian at the world origin; rows (v_x, v_y, ω_z) in the plane (r = 3), (v, ω)
            in space (r = 6).
        p: The point [m], world frame.
        k: Number of joints that move the point directly (0 for a point on the satellite).
        out: (dim, n) J_D [m/rad], written.
    """
    n = jac.shape[2]
    if p.shape[0] == 2:
        px, py = p[0], p[1]
        for c in range(n):
            out[0, c] = jac[1, 0, c] - py * jac[1, 2, c]
            out[1, c] = jac[1, 1, c] + px * jac[1, 2, c]
        for c in range(k):
            out[0, c] += jac[0, 0, c] - py * jac[0, 2, c]
            out[1, c] += jac[0, 1, c] + px * jac[0, 2, c]
        return
    px, py, pz = p[0], p[1], p[2]
    for s in (1, 0):  # the base term for every column first, then the joints up to k
        for c in range(n if s == 1 else k):
            wx, wy, wz = jac[s, 3, c], jac[s, 4, c], jac[s, 5, c]
            x = jac[s, 0, c] + (wy * pz - wz * py)
            y = jac[s, 1, c] + (wz * px - wx * pz)
            z = jac[s, 2, c] + (wx * py - wy * px)
            if s == 1:
                out[0, c], out[1, c], out[2, c] = x, y, z
            else:
                out[0, c] += x
                out[1, c] += y
                out[2, c] += z


@njit(cache=True, inline="always")
def _gram_into(m: np.ndarray, rows: int, cols: int, g: np.ndarray) -> None:
    # pragma: no cover - compiled
    """g[:cols, :cols] = M^T M for M = m[:rows, :cols], each entry summed in row order."""
    for a in range(cols):
        for b in range(a, cols):
            acc = 0.0
            for r in range(rows):
                acc += m[r, a] * m[r, b]
            g[a, b] = acc
            g[b, a] = acc


@njit(cache=True, inline="always")
def _sym_min_eig(g: np.ndarray, s: int) -> float:  # pragma: no cover - compiled
    """Smallest eigenvalue of the symmetric s x s matrix g (s <= 3), closed forms."""
    if s == 1:
        return g[0, 0]
    if s == 2:
        half = 0.5 * (g[0, 0] + g[1, 1])
        dd = 0.5 * (g[0, 0] - g[1, 1])
        return half - math.sqrt(dd * dd + g[0, 1] * g[0, 1])
    # Trigonometric solution of the characteristic cubic (Smith 1961).
    p1 = g[0, 1] * g[0, 1] + g[0, 2] * g[0, 2] + g[1, 2] * g[1, 2]
    tr3 = (g[0, 0] + g[1, 1] + g[2, 2]) / 3.0
    if p1 == 0.0:
        return min(g[0, 0], min(g[1, 1], g[2, 2]))
    a, b, c = g[0, 0] - tr3, g[1, 1] - tr3, g[2, 2] - tr3
    p2 = a * a + b * b + c * c + 2.0 * p1
    pp = math.sqrt(p2 / 6.0)
    det = a * (b * c - g[1, 2] * g[1, 2]) - g[0, 1] * (g[0, 1] * c - g[1, 2] * g[0, 2])
    det += g[0, 2] * (g[0, 1] * g[1, 2] - b * g[0, 2])
    r = det / (pp * pp * pp) / 2.0
    r = min(1.0, max(-1.0, r))
    phi = math.acos(r) / 3.0
    return tr3 + 2.0 * pp * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True, inline="always")
def _sym_solve(g: np.ndarray, s: int, b: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover
    """x = g^-1 b for a symmetric positive-definite s x s matrix g (s <= 3), closed forms."""
    if s == 1:
        x[0] = b[0] / g[0, 0]
    elif s == 2:
        det = g[0, 0] * g[1, 1] - g[0, 1] * g[0, 1]
        x[0] = (g[1, 1] * b[0] - g[0, 1] * b[1]) / det
        x[1] = (g[0, 0] * b[1] - g[0, 1] * b[0]) / det
    else:
        c00 = g[1, 1] * g[2, 2] - g[1, 2] * g[1, 2]
        c01 = g[0, 2] * g[1, 2] - g[0, 1] * g[2, 2]
        c02 = g[0, 1] * g[1, 2] - g[0, 2] * g[1, 1]
        c11 = g[0, 0] * g[2, 2] - g[0, 2] * g[0, 2]
        c12 = g[0, 1] * g[0, 2] - g[0, 0] * g[1, 2]
        c22 = g[0, 0] * g[1, 1] - g[0, 1] * g[0, 1]
        det = g[0, 0] * c00 + g[0, 1] * c01 + g[0, 2] * c02
        x[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
        x[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
        x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det


#: Scratch floats :func:`pinv_into` needs (dim <= 3): the s x s system, its right side, w.
PINV_WORK = 15


@njit(cache=True)
def pinv_add(
    jac: np.ndarray, k: int, f: np.ndarray, sigma_eps: float, lambda_max: float, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """out[:k] += J^# f for the block J = jac[:, :k] (dim x k), damped near singularities.

    See the module docstring for the damping law. k = 0 adds nothing.

    Args:
        jac: (dim, n) J_D [m/rad].
        k: Number of leading columns (joints) used.
        f: (dim,) the commanded point velocity [m/s].
        sigma_eps: σ_ε [m/rad], the smallest singular value below which damping starts.
        lambda_max: λ_max [m/rad], the damping at a singularity.
        out: (n,) joint rates [rad/s], updated.
    """
    pinv_into(jac, k, f, sigma_eps, lambda_max, out, np.empty(PINV_WORK))


@njit(cache=True)
def field_work(dim: int, n: int) -> np.ndarray:  # pragma: no cover - compiled
    """Scratch of a field's rates (OVF's ``_ovf_rates``, APF's ``_apf_rates``).

    J_D (dim, n), four dim-vectors and :func:`pinv_into`'s.
    """
    return np.empty(dim * n + 4 * dim + PINV_WORK)


@njit(cache=True, inline="always")
def field_parts(
    work: np.ndarray, dim: int, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    # pragma: no cover - compiled
    """The parts of :func:`field_work`: J_D (dim, n), four (dim,) vectors, pinv's scratch."""
    o = dim * n
    return (
        work[:o].reshape((dim, n)),
        work[o : o + dim],
        work[o + dim : o + 2 * dim],
        work[o + 2 * dim : o + 3 * dim],
        work[o + 3 * dim : o + 4 * dim],
        work[o + 4 * dim :],
    )


@njit(cache=True, inline="always")
def add_force_rates(
    jac: np.ndarray,
    point: np.ndarray,
    k: int,
    gain: float,
    direction: np.ndarray,
    sigma_eps: float,
    lambda_max: float,
    parts: tuple,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """out += J_D(point)^# (gain direction): one force's term of eq. (32).

    Args:
        jac: The frame Jacobians of :func:`jd_at`.
        point: Where the force acts (dim,) [m], world frame.
        k: Number of joints that move the point (:func:`jd_at`).
        gain: Scale of the force (g_v times its magnitude).
        direction: The force before scaling (dim,); may be the force part of ``parts``.
        sigma_eps: σ_ε of the damped pseudo-inverse [m/rad].
        lambda_max: λ_max [m/rad].
        parts: :func:`field_parts` of the field's scratch (J_D, the force and pinv's are
            written).
        out: (n,) joint rates [rad/s], updated.
    """
    jd, f, pw = parts[0], parts[1], parts[5]
    for r in range(f.shape[0]):
        f[r] = gain * direction[r]
    jd_at(jac, point, k, jd)
    pinv_into(jd, k, f, sigma_eps, lambda_max, out, pw)


@njit(cache=True, inline="always")
def pinv_into(
    jac: np.ndarray,
    k: int,
    f: np.ndarray,
    sigma_eps: float,
    lambda_max: float,
    out: np.ndarray,
    work: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`pinv_add` with its scratch given: work (>= PINV_WORK,) float64."""
    dim = jac.shape[0]
    if k == 0:
        return
    s = min(k, dim)
    g = work[: s * s].reshape((s, s))
    rhs = work[s * s : s * s + s]
    w = work[s * s + s : s * s + 2 * s]
    if k < dim:  # J^T J (k x k) and J^T f
        _gram_into(jac, dim, k, g)
        for a in range(k):
            acc = 0.0
            for r in range(dim):
                acc += jac[r, a] * f[r]
            rhs[a] = acc
    else:  # J J^T (dim x dim) and f
        _gram_into(jac.T, k, dim, g)
        for a in range(dim):
            rhs[a] = f[a]
    # Damping only near a singularity: a cheap lower bound on σ_min² first.
    eps2 = sigma_eps * sigma_eps
    tr = 0.0
    for a in range(s):
        tr += g[a, a]
    if s == 1:
        low = g[0, 0]
    elif s == 2:
        det = g[0, 0] * g[1, 1] - g[0, 1] * g[0, 1]
        low = det / tr if tr > 0.0 else 0.0
    else:
        det = (
            g[0, 0] * (g[1, 1] * g[2, 2] - g[1, 2] * g[1, 2])
            - g[0, 1] * (g[0, 1] * g[2, 2] - g[1, 2] * g[0, 2])
            + g[0, 2] * (g[0, 1] * g[1, 2] - g[1, 1] * g[0, 2])
        )
        low = 4.0 * det / (tr * tr) if tr > 0.0 else 0.0
    if low < eps2:
        sig2 = max(_sym_min_eig(g, s), 0.0)
        if sig2 < eps2:
            lam2 = lambda_max * lambda_max * (1.0 - sig2 / eps2)
            if sig2 + lam2 <= 0.0:
                return  # no damping asked for at an exact singularity: no motion from it
            for a in range(s):
                g[a, a] += lam2
    _sym_solve(g, s, rhs, w)
    if k < dim:
        for a in range(k):
            out[a] += w[a]
    else:
        for c in range(k):
            acc = 0.0
            for r in range(dim):
                acc += jac[r, c] * w[r]
            out[c] += acc


@njit(cache=True, inline="always")
def segment_blocks(
    a: np.ndarray,
    b: np.ndarray,
    centers: np.ndarray,
    rotations: np.ndarray,
    halves: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """For each box, whether the closed segment a -> b (world) meets it (slab test).

    Args:
        a: (dim,) segment start [m], world frame.
        b: (dim,) segment end [m], world frame.
        centers: (m, dim) box centres [m].
        rotations: (m, dim, dim) box-to-world rotations.
        halves: (m, dim) half sizes [m].
        out: (m,) booleans, written.
    """
    m, dim = centers.shape
    for i in range(m):
        t0, t1 = 0.0, 1.0
        hit = True
        for r in range(dim):
            la = 0.0
            lb = 0.0
            for c in range(dim):
                la += rotations[i, c, r] * (a[c] - centers[i, c])
                lb += rotations[i, c, r] * (b[c] - centers[i, c])
            h = halves[i, r]
            dk = lb - la
            if abs(dk) < 1e-15:
                if abs(la) > h:
                    hit = False
                    break
                continue
            ta = (-h - la) / dk
            tb = (h - la) / dk
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
            if t0 > t1:
                hit = False
                break
        out[i] = hit


@njit(cache=True)
def frame_work(nb: int, n: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """Scratch (float64, int32) for :func:`_frame_algebra` with nb base and n joint columns.

    The int32 scratch ends with dsyevd's workspace sizes (:func:`syevd_work`, asked once).
    """
    lwork, liwork = syevd_work(n)
    iwork = np.empty(max(nb + 5, 4 + liwork) + 2, dtype=np.int32)
    iwork[-2] = lwork
    iwork[-1] = liwork
    return np.empty(nb * nb + nb * n + 2 * n * n + n + lwork), iwork


@njit(cache=True, inline="always")
def _frame_algebra(
    full: np.ndarray,
    M: np.ndarray,
    nb: int,
    rows: np.ndarray,
    jac: np.ndarray,
    work: np.ndarray,
    iwork: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """The Jacobian data of a :class:`Frame` and λ_min(H*), in one compiled pass.

    G = -M_bb^-1 M_bm (eq. 15, LAPACK dgesv as in ``ovf_pin.model._solve``), then for the rows
    ``rows`` of the spatial Jacobian ``full`` (6, nv): jac[0] = J_m and jac[1] = J_b G. The
    sums of J_b G are fused multiply-adds in index order, (((a0 b0) + a1 b1) + a2 b2)... with
    one rounding per term: the arithmetic of OpenBLAS's small-matrix DGEMM, which numpy's
    ``@`` called here before (bit for bit on AVX2/AVX-512 machines, tested); the planar maps
    are chaotic at that level. Then λ_min of H* = M_mm + M_mb G, the joint inertia at zero
    momentum, symmetrised (LAPACK dsyevd, :func:`~ovf_pin.planners._lapack.syevd_min`).

    work, iwork: scratch from :func:`frame_work`. Returns λ_min(H*) [kg m^2].
    """
    n = M.shape[0] - nb
    lu = work[: nb * nb]
    g = work[nb * nb : nb * nb + nb * n]  # G column-major: G[b, c] = g[c * nb + b]
    gesv(M, M[:nb, nb:], nb, n, lu, g, iwork[:-2])
    for i in range(nb * n):
        g[i] = -g[i]
    for a in range(rows.shape[0]):
        row = rows[a]
        for c in range(n):
            jac[0, a, c] = full[row, nb + c]
            acc = full[row, 0] * g[c * nb]
            for b in range(1, nb):
                acc = _fma(full[row, b], g[c * nb + b], acc)
            jac[1, a, c] = acc
    o = nb * nb + nb * n
    h = work[o : o + n * n].reshape((n, n))
    for a in range(n):
        for b in range(n):
            acc = M[nb + a, nb + b]
            for c in range(nb):
                acc += M[nb + a, c] * g[b * nb + c]
            h[a, b] = acc
    for a in range(n):  # symmetrise the round-off
        for b in range(a + 1, n):
            x = 0.5 * (h[a, b] + h[b, a])
            h[a, b] = x
            h[b, a] = x
    return syevd_min(h, n, work[o + n * n :], iwork[:-2], iwork[-2], iwork[-1])


@njit(cache=True, inline="always")
def _project_points(
    p1: np.ndarray, link: np.ndarray, ends: np.ndarray, dim: int, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """P_r per obstacle (m, dim) [m], world frame, into ``out``.

    Coal's nearest point p1 (m, 3), projected back onto the paper's link segment
    ends[k] -> ends[k + 1] where link[i] = k >= 0 (the arithmetic of
    :func:`ovf_pin.geometry.project_to_segment`), else its first dim entries.
    """
    for i in range(p1.shape[0]):
        k = link[i]
        if k < 0:
            for c in range(dim):
                out[i, c] = p1[i, c]
            continue
        ll = 0.0
        for c in range(dim):
            d = ends[k + 1, c] - ends[k, c]
            ll += d * d
        s = 0.0
        if ll > 1e-24:
            acc = 0.0
            for c in range(dim):
                acc += (p1[i, c] - ends[k, c]) * (ends[k + 1, c] - ends[k, c])
            s = acc / ll
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        for c in range(dim):
            out[i, c] = ends[k, c] + s * (ends[k + 1, c] - ends[k, c])


# ---------------------------------------------------------------------- per-step data
class Approach(NamedTuple):
    """The closest approach of the arm to one enlarged obstacle.

    Attributes:
        distance: Signed distance d_i [m] (negative: penetration).
        arm_point: P_r (dim,) [m], world frame (Coal's nearest point on the arm object).
        obstacle_point: P_D (dim,) [m], world frame.
        link: Link index (0..n-1) of the body that carries P_r; -1 for the satellite.
        columns: Number of joints that move P_r directly (link + 1).
        geometry: Index of the arm object in the checker's geometry model.
    """

    distance: float
    arm_point: np.ndarray
    obstacle_point: np.ndarray
    link: int
    columns: int
    geometry: int


class Frame:
    """What the kernel computed at one configuration (arrays owned by the frame).

    Attributes:
        ee: P_ee (dim,) [m], world frame.
        distance: d_i per obstacle (m,) [m].
        arm_point: P_r per obstacle (m, dim) [m], world frame.
        obstacle_point: P_D per obstacle (m, dim) [m], world frame.
        columns: Per obstacle, the number of joints that move P_r directly (m,).
        geometry: Per obstacle, the arm object that carries P_r (m,).
        jac: (2, r, n) Jacobian data for :func:`jd_at` (arm columns, base columns times G).
        ee_columns: Number of joints that move P_ee directly (n).
        inertia_min: λ_min(H*) [kg m^2] of the reduced joint inertia H* = M_mm - M_mb M_bb^-1
            M_bm that the joint torques see (for the stiffness guard of the torque law).
        contact: ``None``, or (object, object, signed distance [m]) of a touching pair that is
            not arm-obstacle (satellite body, self-collision), from the same distance pass.
    """

    __slots__ = (
        "arm_point",
        "columns",
        "contact",
        "distance",
        "ee",
        "ee_columns",
        "geometry",
        "inertia_min",
        "jac",
        "obstacle_point",
    )

    def __init__(self, ee, distance, arm_point, obstacle_point, columns, geometry, jac, ee_cols):
        self.ee = ee
        self.distance = distance
        self.arm_point = arm_point
        self.obstacle_point = obstacle_point
        self.columns = columns
        self.geometry = geometry
        self.jac = jac
        self.ee_columns = ee_cols
        self.inertia_min = math.inf

    @property
    def approaches(self) -> list[Approach]:
        """One :class:`Approach` per obstacle."""
        return [
            Approach(
                float(self.distance[i]),
                self.arm_point[i].copy(),
                self.obstacle_point[i].copy(),
                int(self.columns[i]) - 1,
                int(self.columns[i]),
                int(self.geometry[i]),
            )
            for i in range(self.distance.shape[0])
        ]

    def jd(self, point: np.ndarray, columns: int) -> np.ndarray:
        """J_D (dim, n) at a world point moved directly by the first ``columns`` joints."""
        p = np.asarray(point, dtype=float)
        out = np.empty((p.shape[0], self.jac.shape[2]))
        jd_at(self.jac, p, int(columns), out)
        return out


class FieldKernel:
    """Evaluates a :class:`Frame` at any configuration, for planar and spatial scenarios.

    Args:
        scenario: The planning problem; its checker provides the geometry (see the module
            docstring for the contract used).
    """

    def __init__(self, scenario: Scenario):
        robot = scenario.robot
        checker = scenario.checker
        self.dim = dim = robot.dim
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._cdata = robot.model.createData()
        self._nb = robot.nb
        self._rows = np.array([0, 1, 5] if dim == 2 else [0, 1, 2, 3, 4, 5], dtype=np.int64)
        gmodel = checker.geometry_model
        self._gmodel = gmodel
        self._gdata = checker.geometry_data("all")  # the checker's request settings
        pairs = checker.obstacle_pairs
        self.m = len(pairs)
        # Coal result wrappers are live references: fetch them once (indexing the result
        # vector builds a new wrapper on every access).
        results = list(self._gdata.distanceResults)
        self._results = [[results[p] for p in row] for row in pairs]
        arm = [[gmodel.collisionPairs[p].first for p in row] for row in pairs]
        self._arm_objects = arm
        # Pairs that are not (arm, obstacle): the satellite body against the arm, the arm
        # against itself, the satellite against the obstacles. They repel nothing (the paper's
        # field acts on the arm's closest points to the obstacles), but touching is a collision.
        in_field = {p for row in pairs for p in row}
        objects = gmodel.geometryObjects
        #: (pair index, first object name, second object name) of those pairs.
        self.other_pairs = [
            (p, objects[cp.first].name, objects[cp.second].name)
            for p, cp in enumerate(gmodel.collisionPairs)
            if p not in in_field
        ]
        self._other = [(results[p], a, b) for p, a, b in self.other_pairs]
        # Joints that move a point of body `parentJoint` directly: 2..parentJoint on the
        # serial chain FreeFloatingRobot enforces (0 for the satellite, joint 1).
        self._columns = [
            [max(gmodel.geometryObjects[g].parentJoint - 1, 0) for g in row] for row in arm
        ]
        self._centre_local = []
        for obj in gmodel.geometryObjects:
            shape = obj.geometry.clone()
            shape.computeLocalAABB()
            self._centre_local.append(obj.placement.act(np.asarray(shape.aabb_center, float)))
        self._segment = {g: self._segment_link(robot, gmodel, g) for row in arm for g in row}
        self._segment = {g: k for g, k in self._segment.items() if k is not None}
        # Per obstacle and arm object: its link if it is the paper's segment of that link, else -1.
        self._seg_link = [[self._segment.get(g, -1) for g in row] for row in arm]
        self._n = robot.n_joints
        self._frame_work = frame_work(robot.nb, robot.n_joints)
        self._ends = np.zeros((robot.n_joints + 1, dim))  # joint origins, then P_ee [m], world
        self._joint_ids = [robot.joint_id(k) for k in range(robot.n_joints)]
        self._oMi = self._data.oMi  # a live view of the placements of self._data
        self._ee_joint = robot._ee_joint
        self._ee_local = robot._ee_local
        self.ee_columns = self._ee_joint - 1
        boxes = checker.enlarged
        self.centers = np.array([b.center for b in boxes], dtype=float).reshape(-1, dim)
        self.rotations = np.array([b.rotation for b in boxes], dtype=float).reshape(-1, dim, dim)
        self.halves = np.array([b.half_size for b in boxes], dtype=float).reshape(-1, dim)

    @staticmethod
    def _segment_link(robot: Any, gmodel: pin.GeometryModel, g: int) -> int | None:
        """Link k if arm object g is link k's segment (zero-radius capsule, joint k to k+1)."""
        obj = gmodel.geometryObjects[g]
        shape = obj.geometry
        k = obj.parentJoint - 2
        if not (
            isinstance(shape, coal.Capsule) and shape.radius == 0.0 and 0 <= k < robot.n_joints
        ):
            return None
        axis = obj.placement.rotation[:, 2] * shape.halfLength
        ends = sorted(
            (obj.placement.translation - axis, obj.placement.translation + axis),
            key=lambda e: float(np.linalg.norm(e)),
        )
        far = robot._segment_end_local[k]
        if np.linalg.norm(ends[0]) < 1e-9 and np.linalg.norm(ends[1] - far) < 1e-9:
            return k
        return None

    def reset(self) -> None:
        """Start the next distance queries cold (:func:`~ovf_pin.geometry.reset_warm_start`)."""
        reset_warm_start(self._gdata)

    def evaluate(self, q: np.ndarray) -> Frame:
        """Frame at ``q`` (nq,): P_ee, Jacobian data and the closest approach per obstacle."""
        model, data, dim, nb = self._model, self._data, self.dim, self._nb
        pin.computeJointJacobians(model, data, q)
        M = pin.crba(model, data, q)
        jac = np.empty((2, self._rows.shape[0], self._n))
        inertia_min = _frame_algebra(data.J, M, nb, self._rows, jac, *self._frame_work)
        ee = self._oMi[self._ee_joint].act(self._ee_local)[:dim]
        pin.computeDistances(model, self._cdata, self._gmodel, self._gdata, q)
        m = self.m
        dist = np.empty(m)
        p1 = np.empty((m, 3))
        p_d = np.empty((m, dim))
        cols = np.empty(m, dtype=np.int64)
        geoms = np.empty(m, dtype=np.int64)
        links = np.empty(m, dtype=np.int64)
        seg = self._seg_link
        projected = False
        for i, per_obstacle in enumerate(self._results):
            best_k, best_d, best_r = 0, math.inf, None
            for k, r in enumerate(per_obstacle):
                d = r.min_distance
                if d < best_d:
                    best_k, best_d, best_r = k, d, r
            dist[i] = best_d
            p1[i] = best_r.getNearestPoint1()
            p_d[i] = best_r.getNearestPoint2()[:dim]
            cols[i] = self._columns[i][best_k]
            geoms[i] = self._arm_objects[i][best_k]
            links[i] = link = seg[i][best_k]
            projected = projected or link >= 0
        ends = self._ends
        if projected:  # the paper's link segments: joint origins and P_ee
            oMi = self._oMi
            for k, jid in enumerate(self._joint_ids):
                ends[k] = oMi[jid].translation[:dim]
            ends[-1] = ee
        p_r = np.empty((m, dim))
        _project_points(p1, links, ends, dim, p_r)
        frame = Frame(ee, dist, p_r, p_d, cols, geoms, jac, self.ee_columns)
        frame.inertia_min = inertia_min
        frame.contact = None
        for r, first, second in self._other:
            if r.min_distance <= 0.0:
                frame.contact = (first, second, float(r.min_distance))
                break
        return frame

    def _segment_ends(self, link: int, ee: np.ndarray) -> tuple[list[float], list[float]]:
        """P_link and P_link+1 (the next joint, or P_ee for the last link) after evaluate."""
        oMi, dim, ids = self._oMi, self.dim, self._joint_ids
        a = oMi[ids[link]].translation[:dim].tolist()
        b = oMi[ids[link + 1]].translation[:dim].tolist() if link + 1 < len(ids) else ee.tolist()
        return a, b

    def centre(self, frame: Frame, geometry: int) -> np.ndarray:
        """World centre P_G (dim,) [m] of an arm object (its bounding box's centre).

        Must follow the :meth:`evaluate` that gave ``frame``. For a link segment, its midpoint.
        """
        link = self._segment.get(geometry)
        if link is not None:
            a, b = self._segment_ends(link, frame.ee)
            return 0.5 * (np.array(a) + np.array(b))
        j = self._gmodel.geometryObjects[geometry].parentJoint
        return self._oMi[j].act(self._centre_local[geometry])[: self.dim]

    def blocks(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """For each enlarged obstacle, whether the closed segment a -> b meets it (m,)."""
        out = np.empty(self.m, dtype=np.bool_)
        segment_blocks(
            np.asarray(a, float),
            np.asarray(b, float),
            self.centers,
            self.rotations,
            self.halves,
            out,
        )
        return out


@njit(cache=True)
def add_orientation_task(
    jac: np.ndarray,
    ee: np.ndarray,
    ee_columns: int,
    e_r: np.ndarray,
    gain: float,
    max_rate: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Add to the joint rates ``out`` (n,) the end-effector orientation task, below position.

    θ̇ += (J_ω N)^# ω_cmd with N = I - J_D^+ J_D the null space of the position task (J_D at
    P_ee, generalised: the base reacts), J_ω the generalised angular Jacobian of the
    end-effector frame and ω_cmd = gain e_R, its norm capped at max_rate [rad/s]; (·)^# is
    damped least squares (λ = 0.1). The rotation the position task itself causes is not
    cancelled (cancelling it while the field moves the hand fast throws the arm off its
    path: the Panda then hits the panel); the error it leaves is corrected as it goes, and
    the orientation settles once the position does. An arm without spare joints turns what
    its position task leaves free. In the plane ω is the rate about z (e_R[2]).

    Args:
        jac: (2, r, n) Jacobian data of the slot (:func:`jd_at`).
        ee: P_ee (dim,) [m].
        ee_columns: The joint columns that move the end effector.
        e_r: (3,) orientation error θ u [rad], world frame.
        gain: [1/s].
        max_rate: Cap on |ω_cmd| [rad/s].
        out: (n,) θ̇_cmd [rad/s], updated.
    """
    dim = ee.shape[0]
    n = out.shape[0]
    jp = np.zeros((dim, n))
    jd_at(jac, ee, ee_columns, jp)
    a = 1 if dim == 2 else 3
    jw = np.zeros((a, n))
    for i in range(a):
        row = 2 if dim == 2 else 3 + i
        for c in range(n):
            jw[i, c] = jac[1, row, c] + (jac[0, row, c] if c < ee_columns else 0.0)
    w_cmd = capped_command(e_r, a, gain, max_rate)
    null = np.eye(n) - np.linalg.pinv(jp) @ jp
    m = jw @ null
    gram = m @ m.T
    for i in range(a):
        gram[i, i] += 1e-2
    out += m.T @ np.linalg.solve(gram, w_cmd)
