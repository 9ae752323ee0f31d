"""MockUnit: a unit defined by a Python step function, so the orchestrator can be tested without FMUs.

Only the orchestrator's own unit tests use it; it never stands in for the body or a controller.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from .unit import Causality, Getter, Setter, Unit, UnitError, Variability, Variable, VarType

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
        from .unit import StepFailed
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
