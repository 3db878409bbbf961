"""Calling the compiled batch's functions from numba, by address (no Python per call).

``batch.cpp`` exports ``ovf_phase_frames``, ``ovf_phase_aba``, ``ovf_phase_stage`` and
``ovf_phase_integrate``: ``int f(void *batch, const int64 *act, int64 n, int64 arg)`` on the
arrays bound to the batch (``Batch.bind``). :func:`call_phase` calls one from nopython code
given its address; the addresses are arguments, not constants, so the callers stay cacheable.
``ovf_rrt_crba``, ``ovf_rrt_integrate``, ``ovf_rrt_clearance`` and ``ovf_rrt_witness`` (``int
f(void *calls, const double *a, const double *b, double *out)``) are the calls of an RRT
sub-step, for :func:`call_buffers`.
"""

from __future__ import annotations

import ctypes
from types import ModuleType

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = [
    "ABA",
    "FRAMES",
    "INTEGRATE",
    "RRT_CLEARANCE",
    "RRT_CRBA",
    "RRT_INTEGRATE",
    "RRT_WITNESS",
    "STAGE",
    "addresses",
    "call_buffers",
    "call_phase",
    "rrt_addresses",
]

#: Indices of the phases in :func:`addresses`' array.
FRAMES, ABA, STAGE, INTEGRATE = range(4)
_NAMES = ("ovf_phase_frames", "ovf_phase_aba", "ovf_phase_stage", "ovf_phase_integrate")


#: Indices of the RRT sub-step calls in :func:`rrt_addresses`' array.
RRT_CRBA, RRT_INTEGRATE, RRT_CLEARANCE, RRT_WITNESS = range(4)
_RRT_NAMES = ("ovf_rrt_crba", "ovf_rrt_integrate", "ovf_rrt_clearance", "ovf_rrt_witness")


def _addresses(module: ModuleType, names: tuple[str, ...]) -> np.ndarray:
    lib = ctypes.CDLL(module.__file__)  # the already loaded library: same handle
    return np.array([ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in names], np.int64)


def addresses(module: ModuleType) -> np.ndarray:
    """The phase functions' addresses (4,) int64 in the loaded ``_batch`` module."""
    return _addresses(module, _NAMES)


def rrt_addresses(module: ModuleType) -> np.ndarray:
    """The RRT sub-step calls' addresses (4,) int64 (``RrtCalls`` of ``batch.cpp``)."""
    return _addresses(module, _RRT_NAMES)


@intrinsic
def call_phase(typingctx, fn, batch, act, arg):  # pragma: no cover - compiled
    """``fn(batch, act.ctypes, len(act), arg)``: fn, batch and arg int64, act int64 (n,)."""
    if not (isinstance(act, types.Array) and act.dtype == types.int64 and act.ndim == 1):
        return None
    sig = types.int32(types.int64, types.int64, act, types.int64)

    def codegen(context, builder, signature, args):
        fn_v, batch_v, act_v, arg_v = args
        ary = context.make_array(signature.args[2])(context, builder, act_v)
        i8p = ir.IntType(8).as_pointer()
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i8p, i64.as_pointer(), i64, i64])
        fptr = builder.inttoptr(fn_v, fnty.as_pointer())
        n = builder.extract_value(ary.shape, 0)
        return builder.call(fptr, [builder.inttoptr(batch_v, i8p), ary.data, n, arg_v])

    return sig, codegen


@intrinsic
def call_buffers(typingctx, fn, obj, a, b, out):  # pragma: no cover - compiled
    """``fn(obj, a.ctypes, b.ctypes, out.ctypes)``: fn and obj int64; a, b, out float64 arrays.

    The callee reads a and b and writes out (C-contiguous, of the sizes it expects).
    """
    for arr in (a, b, out):
        if not (isinstance(arr, types.Array) and arr.dtype == types.float64 and arr.layout == "C"):
            return None
    sig = types.int32(types.int64, types.int64, a, b, out)

    def codegen(context, builder, signature, args):
        fn_v, obj_v, a_v, b_v, out_v = args
        f8p = ir.DoubleType().as_pointer()
        i8p = ir.IntType(8).as_pointer()
        data = [
            context.make_array(t)(context, builder, v).data
            for t, v in zip(signature.args[2:], (a_v, b_v, out_v), strict=True)
        ]
        fnty = ir.FunctionType(ir.IntType(32), [i8p, f8p, f8p, f8p])
        fptr = builder.inttoptr(fn_v, fnty.as_pointer())
        return builder.call(fptr, [builder.inttoptr(obj_v, i8p), *data])

    return sig, codegen
