"""The field law of a field planner: the compiled function the lock-step engine calls per step.

A field planner (OVF, APF, or one of your own) is a :class:`~ovf_pin.planners._field.
FieldPlanner` subclass with a :attr:`~ovf_pin.planners._field.FieldPlanner.law`: a function
of :data:`LAW_SIGNATURE`, compiled by :func:`field_law`. At every step of every run the
engine (:mod:`ovf_pin.planners._lockstep`) evaluates the kinematics, the distances and the
stopping rules common to all field planners (contact, joint limits, success, step count),
then calls the law with the step's quantities; the law writes the commanded joint rates
θ̇_cmd (n,) [rad/s] into ``out`` and returns :data:`GO`, or returns a stop code of its own
(at least :data:`LAW_STOP`, e.g. APF's stall test), which the planner's
:meth:`~ovf_pin.planners._field.FieldPlanner.law_stop` turns into a status and message. The
engine then applies the torque law u = g_u (θ̇_cmd - θ̇) (eq. 33) and the RKMK4 step.

Arguments of a law, in order (world frame, SI units; ``s`` indexes the slot (run) of the
batch, dim is 2 (planar) or 3, m the obstacles, n the joints):

============  ======================  ====================================================
s             int                     the slot
j             int                     the step index (0 at the initial state)
jac           (slots, 2, r, n)        per slot: the generalised Jacobian J* of the joint
                                      frames, as :func:`~ovf_pin.planners._kernel.jd_at`
                                      reads it (``jac[s]``)
ee            (slots, dim)            P_ee [m]
target        (slots, dim)            P_T [m]
error         (dim,)                  P_T - P_ee [m]
dist          float                   |P_T - P_ee| [m]
m_d           (m,)                    distance from the arm to each (enlarged) obstacle [m]
p_r           (m, dim)                P_r: the arm point nearest each obstacle [m]
p_d           (slots, m, dim)         P_D: the obstacle point nearest the arm [m]
columns       (m,)                    the joint columns of J* that move P_r
best          (slots, m)              the collision pair chosen per obstacle
pair_link     (pairs,)                a pair's link segment (-1: a real-geometry object)
ends          (slots, n + 1, dim)     the joint positions and P_ee (segment arms) [m]
centres_g     (slots, pairs, 3)       P_G: the centre of each pair's arm object [m]
                                      (filled when the planner sets ``law_centres``)
centers       (m, dim)                the obstacles' centres [m]
rotations     (m, dim, dim)           their rotations (world from box)
halves        (m, dim)                their half sizes [m]
gammas        (slots, m)              the run's γ set (planners with ``law_runs`` sets)
axes          (slots, m, 3)           the run's rotation axes â_i
v             (slots, nv)             the generalised velocity (base then joints)
nb            int                     base velocity dimension (3 planar, 6 spatial)
ee_columns    int                     the joint columns of J* that move P_ee
par           (k,)                    the planner's parameters (its ``_par``)
ratio         float                   g_u t_RK / λ_min(H*) (the stiffness ratio)
rec_ee        (slots, k_step + 1, dim)  P_ee at every step so far [m]
rec_dist      (slots, k_step + 1)     scratch per step the law may keep (e.g. |P_T - P_ee|)
aux           (slots,)                a number for the stop message (``law_stop``)
out           (n,)                    θ̇_cmd [rad/s], written by the law
work          (k,)                    scratch of :func:`~ovf_pin.planners._kernel.field_work`
============  ======================  ====================================================
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from numba import njit, types
from numba.core.errors import NumbaExperimentalFeatureWarning

__all__ = ["GO", "LAW_SIGNATURE", "LAW_STOP", "FieldLaw", "field_law"]

# Laws reach the engine as numba first-class functions (stable since numba 0.49, still
# flagged experimental): the engine's kernels compile once for all laws.
warnings.filterwarnings("ignore", "First-class function type", NumbaExperimentalFeatureWarning)

#: A law's return value to go on with the step.
GO = 0
#: The smallest stop code a law may return (the engine's own codes are below it).
LAW_STOP = 100

_f1, _f2, _f3, _f4 = (types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1],
                      types.float64[:, :, :, ::1])  # fmt: skip
_i1, _i2 = types.int64[::1], types.int64[:, ::1]
_i, _f = types.int64, types.float64

#: The numba signature of a field law (argument table in the module docstring).
LAW_SIGNATURE = types.int64(
    _i, _i, _f4, _f2, _f2, _f1, _f, _f1, _f2, _f3, _i1, _i2, _i1, _f3, _f3, _f2, _f3, _f2, _f2,
    _f3, _f2, _i, _i, _f1, _f, _f3, _f2, _f1, _f1, _f1,
)  # fmt: skip


class FieldLaw:
    """A compiled field law, passed to the engine's compiled code as a function value.

    Made by :func:`field_law`. It carries the address of its compiled code (numba's
    first-class function protocol), so the engine's kernels are compiled once for every law
    and stay in numba's cache.

    Attributes:
        name: The Python function's name.
        function: The numba dispatcher (callable from Python and from compiled code).
    """

    def __init__(self, function: Any):
        self.function = function
        self.name = function.py_func.__name__
        self._numba_type_ = types.FunctionType(LAW_SIGNATURE)
        result = function.get_compile_result(LAW_SIGNATURE)
        self._address = result.library.get_pointer_to_function(
            result.fndesc.llvm_cfunc_wrapper_name
        )

    def __wrapper_address__(self) -> int:
        """The address of the compiled law (numba's wrapper address protocol)."""
        return self._address

    def __repr__(self) -> str:
        return f"FieldLaw({self.name})"


def field_law(fn: Callable[..., int]) -> FieldLaw:
    """Compile ``fn`` as a field law (:data:`LAW_SIGNATURE`; cached by numba on disk).

    Raises:
        numba.core.errors.TypingError: ``fn`` does not compile for the signature (wrong
            arguments, or a body numba cannot type).
    """
    return FieldLaw(njit(LAW_SIGNATURE, cache=True)(fn))
