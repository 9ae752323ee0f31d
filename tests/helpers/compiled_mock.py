"""CompiledMock: a unit whose step is a compiled op (cosim.native), for the master's own tests of
its compiled loop against its Python loop. Only the core's tests use it.

State X = [y, u, fail_at, nan_at]; the step is y <- 0.5 y + u + 1 (exact in binary floating point
for the small integers the tests use), the same arithmetic in Python and compiled; step
``fail_at`` fails (status 7), step ``nan_at`` delivers y = NaN.
"""
from __future__ import annotations

import numba
import numpy as np

from cosim import native
from cosim.ccall import as_voidptr
from cosim.unit import Causality, StepFailed, Unit, Variability, Variable, VarType


def _step_op(ctx, n):
    X = numba.carray(as_voidptr(numba.carray(as_voidptr(ctx), (1,), np.int64)[0]), (4,), np.float64)
    if n == X[2]:
        return 7
    X[0] = np.nan if n == X[3] else 0.5 * X[0] + X[1] + 1.0
    return 0


def _every_op(ctx, n):
    """A step hook's op: 1 + n // k on every k-th step (ctx = [k]), else 0."""
    k = numba.carray(as_voidptr(ctx), (1,), np.int64)[0]
    return 1 + n // k if n % k == 0 else 0


class CompiledMock(Unit):
    def __init__(self, name: str, fail_at: int = -1, nan_at: int = -1, compiled: bool = True):
        super().__init__(name)
        self._vars = {"u": Variable("u", 0, VarType.REAL, Causality.INPUT, Variability.DISCRETE),
                      "y": Variable("y", 1, VarType.REAL, Causality.OUTPUT, Variability.DISCRETE)}
        self.X = np.array([0.0, 0.0, float(fail_at), float(nan_at)])
        self.compiled = compiled

    @property
    def variables(self):
        return self._vars

    def _set_parameters_impl(self, values):
        pass

    def _initialize_impl(self, step_size):
        pass

    def _fail(self, status: int) -> None:
        raise StepFailed(self.name, "scripted", f"status {status} at step {self.n + 1}")

    def _step_impl(self):
        X = self.X
        if self.n == X[2]:
            self._fail(7)
        X[0] = np.nan if self.n == X[3] else 0.5 * X[0] + X[1] + 1.0

    def _native_step_impl(self):
        if not self.compiled:
            return None
        return native.NativeOp(native.cfunc_address(_step_op), native.context(self.X.ctypes.data), self._fail,
                               (self.X,))

    def _make_getter_impl(self, vs, out):
        X = self.X

        def getter():
            out[0] = X[0]
        getter.native = lambda: (native.copy(X, np.array([0]), out, np.array([0])),)
        return getter

    def _make_setter_impl(self, vs, buf):
        X = self.X

        def setter():
            X[1] = buf[0]
        setter.native = lambda: (native.copy(buf, np.array([0]), X, np.array([1])),)
        return setter


def every_op(k: int, on_nonzero) -> native.NativeOp:
    return native.NativeOp(native.cfunc_address(_every_op), native.context(k), on_nonzero)
