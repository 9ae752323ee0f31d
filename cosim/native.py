"""The compiled macro-step loop: every op of a step as a C call, many steps per Python call.

Why: with a compiled body (a ~7 µs step) the master's Python loop, one Python call per getter,
setter, step, finite check and step hook, costs ~5 µs per macro step more, i.e. most of what a
second body would save. When every op of a run's step offers a compiled form, the master runs
the step sequence here instead: the same ops, in the same order, on the same buffers, so the
results are the same bits; only Python's dispatch between them is gone.

The op ABI: ``int64 fn(intp ctx, int64 n)``, a C function (a numba ``cfunc``) called with the
address of its own int64 context block and the master's step count ``n`` (the step n -> n + 1 in
progress for a unit's ops; n after the increment for a step hook's). It returns 0 to go on; any
other value stops the loop there, and the master calls the op's Python ``on_nonzero(value)``:
it raises (a failed step, a non-finite output, an FMU error: the same error the Python op raises)
or returns, and the loop resumes with the next op (a landing hook records its row in Python).

A :class:`NativeOp` carries the function's address, its context block (kept alive with the
buffers it points into) and that handler. A callable the master runs per step (a getter, a
setter, a hook) declares its compiled form as ``callable.native``, a function that makes its
NativeOps (a tuple; empty: nothing to do; None: none after all), called only when the master
builds its loop, so that a getter made for one read costs nothing more. A unit declares its
step's with :meth:`cosim.unit.Unit.native_step`. An op without a compiled form runs in Python from
the loop (:func:`in_python`): worth it while there is at most one per step (the Exudyn body's step,
with the exchange around it compiled); with more the master keeps its Python loop
(docs/architecture.md, The master).

The generic ops are here: FMI 2.0 get/set and doStep through their function pointers, a gather
copy between buffers, the finite check of values that cross units. A unit with compiled code of its
own (body_numba) defines its step's cfunc beside that code.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .ccall import as_voidptr, call_dostep, call_getset, entry_point

#: the op signature: int64 fn(intp ctx, int64 n)
OP_SIG = types.int64(types.intp, types.int64)


@dataclass(frozen=True)
class NativeOp:
    """One compiled op: ``fn(ctx.ctypes.data, n)``; ``on_nonzero(value)`` in Python when it returns
    value != 0 (raise, or return to go on). ``keep`` holds what ctx's addresses point into."""

    fn: int
    ctx: np.ndarray
    on_nonzero: Callable[[int], None]
    keep: tuple = field(default=(), repr=False)


def _unexpected(what: str) -> Callable[[int], None]:
    def fail(value: int) -> None:  # pragma: no cover - the ops below only return 0 or a status
        raise RuntimeError(f"{what} returned {value}")
    return fail


def context(*values: int | float) -> np.ndarray:
    """An op's int64 context block; floats are stored by their bits (read back with :func:`f64_at`)."""
    ctx = np.zeros(len(values), dtype=np.int64)
    for k, v in enumerate(values):
        ctx[k] = np.array([v], dtype=np.float64).view(np.int64)[0] if isinstance(v, float) else int(v)
    return ctx


@numba.njit(cache=True, inline="always")
def i64_block(ctx, n):
    return numba.carray(as_voidptr(ctx), (n,), np.int64)


@numba.njit(cache=True, inline="always")
def f64_at(ctx, k):
    """The float64 stored by :func:`context` in slot k."""
    return numba.carray(as_voidptr(ctx + 8 * k), (1,), np.float64)[0]


# ---------------------------------------------------------------- the generic ops

def _fmi_get_set_op(ctx, n):
    c = i64_block(ctx, 5)  # fn, comp, vr, n, buf
    st = call_getset(c[0], c[1], c[2], c[3], c[4])
    return 0 if st <= 1 else st  # fmi2Warning goes on, like the Python getter


def _fmi_do_step_op(ctx, n):
    c = i64_block(ctx, 2)  # fn, comp; slot 2: h
    h = f64_at(ctx, 2)
    st = call_dostep(c[0], c[1], n * h, h, 1)  # t = n h: the communication point from the step count
    return 0 if st <= 1 else st


@numba.njit(cache=True, inline="always")
def _gather(c, src, dst):
    """dst[didx[k]] = src[sidx[k]] for the context c = [src, sidx, count, dst, didx]."""
    m = c[2]
    si = numba.carray(as_voidptr(c[1]), (m,), np.int64)
    di = numba.carray(as_voidptr(c[4]), (m,), np.int64)
    for k in range(m):
        dst[di[k]] = src[si[k]]
    return 0


_ANY = (1 << 30,)  # the buffers' lengths are not needed: copy() checked the indices against them


def _copy_f64_op(ctx, n):
    c = i64_block(ctx, 5)
    f64 = np.float64
    return _gather(c, numba.carray(as_voidptr(c[0]), _ANY, f64), numba.carray(as_voidptr(c[3]), _ANY, f64))


def _copy_i32_op(ctx, n):
    c = i64_block(ctx, 5)
    i32 = np.int32
    return _gather(c, numba.carray(as_voidptr(c[0]), _ANY, i32), numba.carray(as_voidptr(c[3]), _ANY, i32))


def _finite_op(ctx, n):
    c = i64_block(ctx, 2)  # buf, count
    buf = numba.carray(as_voidptr(c[0]), (c[1],), np.float64)
    for k in range(c[1]):
        if not np.isfinite(buf[k]):
            return k + 1
    return 0


def _python_op(ctx, n):
    return 1  # always back to Python, whose handler runs the op


@functools.cache
def cfunc_address(pyfunc: Callable) -> int:
    """The C address of ``pyfunc`` compiled as an op (``OP_SIG``), compiled once per process (and
    cached on disk by numba); module-level functions only, so that the cache finds them."""
    return numba.cfunc(OP_SIG, cache=True)(pyfunc).address


def fmi_get_set(fn: int, comp: int, vr: np.ndarray, buf: np.ndarray, on_nonzero) -> NativeOp:
    """fmi2Get*/fmi2Set* (``fn``) of the variables ``vr`` (uint32) into/from ``buf``."""
    return NativeOp(cfunc_address(_fmi_get_set_op), context(fn, comp, vr.ctypes.data, len(vr), buf.ctypes.data),
                    on_nonzero, (vr, buf))


def fmi_do_step(fn: int, comp: int, h: float, on_nonzero) -> NativeOp:
    """fmi2DoStep(comp, n h, h, fmi2True) at the master's step n."""
    return NativeOp(cfunc_address(_fmi_do_step_op), context(fn, comp, float(h)), on_nonzero)


def copy(src: np.ndarray, sidx: np.ndarray, dst: np.ndarray, didx: np.ndarray) -> NativeOp:
    """dst[didx] = src[sidx] for two float64 or two int32 buffers of the same type."""
    if src.dtype != dst.dtype or src.dtype not in (np.float64, np.int32) or not (
            src.flags.c_contiguous and dst.flags.c_contiguous):
        raise TypeError(f"no compiled copy from {src.dtype} to {dst.dtype}")
    si = np.ascontiguousarray(sidx, dtype=np.int64)
    di = np.ascontiguousarray(didx, dtype=np.int64)
    inside = not len(si) or (si.max() < len(src) and di.max() < len(dst) and min(si.min(), di.min()) >= 0)
    if len(si) != len(di) or not inside:
        raise IndexError("copy indices out of the buffers' bounds")
    fn = _copy_f64_op if src.dtype == np.float64 else _copy_i32_op
    return NativeOp(cfunc_address(fn), context(src.ctypes.data, si.ctypes.data, len(si), dst.ctypes.data,
                                              di.ctypes.data), _unexpected("copy"), (src, si, dst, di))


def finite_check(buf: np.ndarray, on_nonzero) -> NativeOp:
    """Returns 1 + the index of the first non-finite value of the float64 ``buf`` (0: all finite)."""
    return NativeOp(cfunc_address(_finite_op), context(buf.ctypes.data, len(buf)), on_nonzero, (buf,))


# ---------------------------------------------------------------- the loop

@intrinsic
def _call_op(typingctx, fn, ctx, n):
    """int64 fn(intp ctx, int64 n) through its address."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [ir.IntType(64), ir.IntType(64)])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [args[1], args[2]])
    return types.int64(types.intp, types.intp, types.int64), codegen


@numba.njit(cache=True)
def _run(afns, actxs, n_ops, n_unit_ops, n, stop, j0, aout):
    """Steps n -> stop, op j0 first (resuming inside a step). Returns 0 when stop was reached, else
    1 with out = [n, j, value] of the op that returned value != 0."""
    fns = numba.carray(as_voidptr(afns), (n_ops,), np.int64)
    ctxs = numba.carray(as_voidptr(actxs), (n_ops,), np.int64)
    out = numba.carray(as_voidptr(aout), (3,), np.int64)
    j = j0
    while n < stop:
        while j < n_ops:
            v = _call_op(fns[j], ctxs[j], n + 1 if j >= n_unit_ops else n)
            if v != 0:
                out[0] = n
                out[1] = j
                out[2] = v
                return 1
            j += 1
        j = 0
        n += 1
    out[0] = n
    return 0


class Program:
    """A macro step's ops in order: the units' (before the step count moves) then the step hooks'."""

    def __init__(self, unit_ops: Sequence[NativeOp], hook_ops: Sequence[NativeOp],
                 step_index: dict[str, int]):
        self.ops = list(unit_ops) + list(hook_ops)
        self.n_unit_ops = len(unit_ops)
        #: unit name -> index of its step op (a unit whose step op lies before a stop has stepped)
        self.step_index = dict(step_index)
        self.fns = np.array([o.fn for o in self.ops], dtype=np.int64)
        self.ctxs = np.array([o.ctx.ctypes.data for o in self.ops], dtype=np.int64)
        self.out = np.zeros(3, dtype=np.int64)
        self._out = self.out.tolist
        self._run = entry_point(_run, "int64(intp, intp, int64, int64, int64, int64, int64, intp)")
        # the addresses once (ndarray.ctypes builds an object per access: microseconds per call)
        self._args = (self.fns.ctypes.data, self.ctxs.ctypes.data, len(self.ops), self.n_unit_ops)
        self._aout = self.out.ctypes.data

    def run(self, n: int, stop: int, j0: int) -> list[int] | None:
        """Run from step n (op j0) to stop; None when stop was reached, else [n, j, value] of the op
        that stopped the loop."""
        afns, actxs, n_ops, n_unit_ops = self._args
        if self._run(afns, actxs, n_ops, n_unit_ops, n, stop, j0, self._aout) == 0:
            return None
        return self._out()


def in_python(op: Callable[[], None]) -> NativeOp:
    """An op without a compiled form, in the compiled loop: it hands control back to Python, whose
    handler calls ``op`` (the Exudyn body's step between the compiled exchange around it)."""
    return NativeOp(cfunc_address(_python_op), context(0), lambda _value: op())


def native_of(op: Callable) -> tuple[NativeOp, ...] | None:
    """The compiled form a per-step callable declares (``op.native()``), or None."""
    make = getattr(op, "native", None)
    ops = None if make is None else make()
    return None if ops is None else tuple(ops)
