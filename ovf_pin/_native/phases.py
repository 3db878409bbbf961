"""Calling the compiled batch's phase functions from numba, by address (no Python per call).

``batch.cpp`` exports ``ovf_phase_frames``, ``ovf_phase_aba``, ``ovf_phase_stage`` and
``ovf_phase_integrate``: ``int f(void *batch, const int64 *act, int64 n, int64 arg)`` on the
arrays bound to the batch (``Batch.bind``). :func:`call_phase` calls one from nopython code
given its address; the addresses are arguments, not constants, so the callers stay cacheable.
"""

from __future__ import annotations

import ctypes
from types import ModuleType

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["ABA", "FRAMES", "INTEGRATE", "STAGE", "addresses", "call_phase"]

#: Indices of the phases in :func:`addresses`' array.
FRAMES, ABA, STAGE, INTEGRATE = range(4)
_NAMES = ("ovf_phase_frames", "ovf_phase_aba", "ovf_phase_stage", "ovf_phase_integrate")


def addresses(module: ModuleType) -> np.ndarray:
    """The phase functions' addresses (4,) int64 in the loaded ``_batch`` module."""
    lib = ctypes.CDLL(module.__file__)  # the already loaded library: same handle
    return np.array([ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in _NAMES], np.int64)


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
