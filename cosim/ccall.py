"""Calls into native code at the cost of a C call: compiled functions taking integer addresses.

A ctypes call costs about a microsecond (argument conversion, releasing and taking the GIL); a
numba dispatcher call a few hundred nanoseconds (type resolution, unboxing every array). The
master makes several such calls per 0.1 ms step. Here a function compiled once takes plain
integers (addresses of buffers, C function pointers) and is called through its compiled entry
point, which skips both.

* :func:`fmi_get_set` / :func:`fmi_do_step`: an FMI 2.0 ``fmi2Get*``/``fmi2Set*`` or
  ``fmi2DoStep`` through its C function pointer;
* :func:`call_getset` / :func:`call_dostep`: the same two FMI calls as intrinsics, for other
  compiled code (cosim.native's ops);
* :func:`first_nonfinite_at`: the first NaN or infinity of a float64 buffer;
* :func:`entry_point`: the entry point of any such numba function (or the dispatcher itself when
  this numba has no entry point: slower, same results).
"""
from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


@intrinsic
def as_voidptr(typingctx, addr):
    """An integer address as void*."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))
    return types.voidptr(types.intp), codegen


@intrinsic
def call_getset(typingctx, fn, comp, vr, n, buf):
    """int32 fn(void* comp, const unsigned* vr, size_t n, void* buf): fmi2GetReal and its kin."""
    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [vp, vp, ir.IntType(64), vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp), args[3],
                                builder.inttoptr(args[4], vp)])
    return types.int32(types.intp, types.intp, types.intp, types.intp, types.intp), codegen


@intrinsic
def call_dostep(typingctx, fn, comp, t, h, flag):
    """int32 fn(void* comp, double t, double h, int32 noSetFMUStatePriorToCurrentPoint): fmi2DoStep."""
    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [vp, ir.DoubleType(), ir.DoubleType(), ir.IntType(32)])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], vp), args[2], args[3], args[4]])
    return types.int32(types.intp, types.intp, types.float64, types.float64, types.int32), codegen


@numba.njit(cache=True)
def _fmi_get_set(fn, comp, vr, n, buf):
    return call_getset(fn, comp, vr, n, buf)


@numba.njit(cache=True)
def _fmi_do_step(fn, comp, n, h):
    """fmi2DoStep(comp, n h, h, true): the communication point from the integer step count."""
    return call_dostep(fn, comp, n * h, h, 1)


@numba.njit(cache=True)
def _first_nonfinite_at(addr, n):
    buf = numba.carray(as_voidptr(addr), (n,), np.float64)
    for k in range(n):
        if not np.isfinite(buf[k]):
            return k
    return -1


def entry_point(fn, sig: str):
    """The compiled function's C entry point (called with Python ints and floats, no dispatcher);
    the dispatcher itself if this numba has none."""
    if not fn.signatures:
        fn.compile(sig)
    try:
        return fn.overloads[fn.signatures[0]].entry_point
    except (AttributeError, KeyError, IndexError):  # pragma: no cover - another numba
        return fn


def fmi_get_set():
    """call(fn, comp, vr_addr, n, buf_addr) -> FMI status, for fmi2Get*/fmi2Set*."""
    return entry_point(_fmi_get_set, "int32(intp, intp, intp, intp, intp)")


def fmi_do_step():
    """call(fn, comp, n, h) -> FMI status of fmi2DoStep(comp, n h, h, true)."""
    return entry_point(_fmi_do_step, "int32(intp, intp, int64, float64)")


def first_nonfinite_at():
    """call(buf_addr, n) -> index of the first non-finite float64, or -1."""
    return entry_point(_first_nonfinite_at, "int64(intp, int64)")
