"""MockUnit: a unit defined by a Python step function, so the orchestrator can be tested without FMUs.

Only the orchestrator's own unit tests use it; it never stands in for the body or a controller.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from cosim.unit import Causality, Getter, Setter, Unit, UnitError, Variability, Variable, VarType

StepFn = Callable[[dict, dict, dict, int], None]


class MockUnit(Unit):
    """Variables live in dicts; ``step_fn(inputs, outputs, params, n)`` updates ``outputs`` in place.

    ``fail_at`` makes step number ``fail_at`` raise StepFailed, to test failure handling.
    """

    def __init__(self, name: str, inputs: Mapping[str, VarType] = (), outputs: Mapping[str, VarType] = (),
                 params: Mapping[str, float] = (), step_fn: StepFn | None = None,
                 tunable: tuple[str, ...] = (), fail_at: int | None = None):
        super().__init__(name)
        self._vars: dict[str, Variable] = {}
        vr = 0
        for n, t in dict(inputs).items():
            self._vars[n] = Variable(n, vr, t, Causality.INPUT, Variability.DISCRETE); vr += 1
        for n, t in dict(outputs).items():
            self._vars[n] = Variable(n, vr, t, Causality.OUTPUT, Variability.DISCRETE); vr += 1
        for n, v in dict(params).items():
            var = Variability.TUNABLE if n in tunable else Variability.FIXED
            self._vars[n] = Variable(n, vr, VarType.REAL, Causality.PARAMETER, var, start=float(v)); vr += 1
        self.inputs = {n: 0 for n in dict(inputs)}
        self.outputs = {n: 0 for n in dict(outputs)}
        self.params = {n: float(v) for n, v in dict(params).items()}
        self.step_fn = step_fn or (lambda i, o, p, n: None)
        self.fail_at = fail_at
        self.calls: list[str] = []

    @property
    def variables(self):
        return self._vars

    def _set_parameters_impl(self, values):
        self.calls.append("set_parameters")
        self.params.update({k: float(v) for k, v in values.items()})

    def _initialize_impl(self, step_size):
        self.calls.append("initialize")

    def _step_impl(self):
        from cosim.unit import StepFailed
        self.calls.append("step")
        if self.fail_at is not None and self.n == self.fail_at:
            raise StepFailed(self.name, "mock-failure", f"scripted failure at step {self.n}")
        self.step_fn(self.inputs, self.outputs, self.params, self.n)

    def _store(self, name):
        if name in self.inputs:
            return self.inputs
        if name in self.outputs:
            return self.outputs
        if name in self.params:
            return self.params
        raise UnitError(self.name, "get", f"no value for '{name}'")

    def _make_getter_impl(self, vs, out: np.ndarray) -> Getter:
        stores = [(self._store(v.name), v.name) for v in vs]

        def getter():
            for k, (d, n) in enumerate(stores):
                out[k] = d[n]
        return getter

    def _make_setter_impl(self, vs, buf: np.ndarray) -> Setter:
        names = [v.name for v in vs]
        inputs = self.inputs

        def setter():
            for k, n in enumerate(names):
                inputs[n] = buf[k].item()
        return setter


# ---- mock units a RunConfig can name by import path ("mock:Ramp"): built as Class(name) ----

class Ramp(MockUnit):
    """Output y = slope * t (t = n h after the step); parameter slope (tunable)."""

    def __init__(self, name: str):
        super().__init__(name, outputs={"y": VarType.REAL}, params={"slope": 1.0}, tunable=("slope",),
                         step_fn=self._f)

    def _f(self, i, o, p, n):
        o["y"] = p["slope"] * (n + 1) * self.step_size


class Gain(MockUnit):
    """Output y = k * u (k tunable), the analytic function of core tests."""

    def __init__(self, name: str):
        super().__init__(name, inputs={"u": VarType.REAL}, outputs={"y": VarType.REAL}, params={"k": 2.0},
                         tunable=("k",), step_fn=lambda i, o, p, n: o.update(y=p["k"] * i["u"]))


class Quadratic(MockUnit):
    """No inputs; output y = a x^2 + b x + c with parameters a, b, c, x (a known function of parameters)."""

    def __init__(self, name: str):
        super().__init__(name, outputs={"y": VarType.REAL}, params={"a": 1.0, "b": 0.0, "c": 0.0, "x": 1.0},
                         step_fn=lambda i, o, p, n: o.update(y=p["a"] * p["x"] ** 2 + p["b"] * p["x"] + p["c"]))


class Crasher(MockUnit):
    """Aborts its process (a native crash) on step ``at`` (parameter), for isolation tests."""

    def __init__(self, name: str):
        super().__init__(name, outputs={"y": VarType.REAL}, params={"at": 5.0}, step_fn=self._f)

    def _f(self, i, o, p, n):
        if n == int(p["at"]):
            import os
            import signal
            os.kill(os.getpid(), signal.SIGSEGV)
        o["y"] = float(n)
