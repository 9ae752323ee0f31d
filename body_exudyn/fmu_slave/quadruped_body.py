"""QuadrupedBody: the Exudyn body (body_exudyn.BodyUnit) as an FMI 2.0 co-simulation FMU, through pythonfmu.

Every variable of BodyUnit, with its name, type, causality, variability, unit and start value; a fixed
communication step of 0.1 ms (canHandleVariableCommunicationStepSize = false; the body's explicit RK4 is
established stable at that step, docs/body.md). The FMU carries this script, body_exudyn and cosim in
resources/; the importing machine needs a Python 3.11 with exudyn (1.13), numba and numpy (docs/body.md,
"The body as an FMU"): a Python host's own, else, in a host that is not Python, the one the FMU's binary
(quadruped/native/pythonfmu_shim.c) starts: QUADRUPED_BODY_PYTHON, else the interpreter that built the FMU.
Built by `cosim fmu build --name QuadrupedBody` (quadruped/body_fmu.py).
"""
from __future__ import annotations

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from body_exudyn.unit import BodyUnit
from cosim.unit import Causality, StepFailed, UnitError, Variability, VarType

#: the body's only communication step (s)
STEP_S = 1e-4
_CAUSALITY = {Causality.PARAMETER: Fmi2Causality.parameter, Causality.CALCULATED_PARAMETER:
              Fmi2Causality.calculatedParameter, Causality.INPUT: Fmi2Causality.input,
              Causality.OUTPUT: Fmi2Causality.output}
_VARIABILITY = {Variability.FIXED: Fmi2Variability.fixed, Variability.TUNABLE: Fmi2Variability.tunable,
                Variability.CONTINUOUS: Fmi2Variability.continuous, Variability.DISCRETE: Fmi2Variability.discrete}


class QuadrupedBody(Fmi2Slave):
    author = "quadruped-cosim"
    description = ("15-DOF two-body quadruped of Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011), in Exudyn: "
                   "waist roll spring-damper (Eq. 8), PD legs (Eq. 4), anchored viscoelastic tip contact (Eq. A8), "
                   "RK4 at 0.1 ms")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=STEP_S)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._unit = BodyUnit("body")
        self._pending: dict[str, float] = {}
        self._error = ""
        self._n = 0
        variables = self._unit.variables
        self._inputs = [v.name for v in variables.values() if v.causality is Causality.INPUT]
        self._reals = [v.name for v in variables.values() if v.causality is Causality.OUTPUT and v.type is VarType.REAL]
        self._bools = [v.name for v in variables.values() if v.causality is Causality.OUTPUT
                       and v.type is VarType.BOOLEAN]
        self._values: dict[str, float] = {}
        self._targets = [float(variables[n].start) for n in self._inputs]
        self._real_buf = self._bool_buf = None
        for v in variables.values():
            self._values[v.name] = (float(v.start) if v.start is not None else math.nan) if v.type is VarType.REAL \
                else bool(v.start)
            kind = Real if v.type is VarType.REAL else Boolean
            start_needed = v.causality in (Causality.PARAMETER, Causality.INPUT)
            self.register_variable(kind(v.name, causality=_CAUSALITY[v.causality],
                                        variability=_VARIABILITY[v.variability], description=v.description,
                                        getter=self._getter(v.name),
                                        setter=self._setter(v) if start_needed else None))

    # ---- variable access -------------------------------------------------
    def _getter(self, name: str):
        """Outputs read the unit's output buffers (filled by one compiled copy per step); the rest the
        values set or computed."""
        if name in self._reals:
            k = self._reals.index(name)
            return lambda: float(self._real_buf[k]) if self._real_buf is not None else self._values[name]
        if name in self._bools:
            k = self._bools.index(name)
            return lambda: bool(self._bool_buf[k]) if self._bool_buf is not None else self._values[name]
        return lambda: self._values[name]

    def _setter(self, v):
        name = v.name
        if v.causality is Causality.INPUT:
            k = self._inputs.index(name)

            def set_input(value):
                self._targets[k] = float(value)
            return set_input

        def set_parameter(value):
            self._values[name] = float(value)
            if self._unit.state.value == "initialized":  # a tunable parameter between steps
                try:
                    self._unit.set_parameters({name: float(value)})
                    self._read_calculated()
                except UnitError as e:
                    self._error = str(e)
                    self.log(self._error, Fmi2Status.error)
            else:
                self._pending[name] = float(value)
        return set_parameter

    def _read_outputs(self) -> None:
        self._get_reals()
        self._get_bools()

    def _read_calculated(self) -> None:
        for n, v in self._unit.variables.items():
            if v.causality is Causality.CALCULATED_PARAMETER:
                self._values[n] = self._unit.get(n)

    # ---- lifecycle ---------------------------------------------------------
    def exit_initialization_mode(self):
        try:
            if self._pending:
                self._unit.set_parameters(self._pending)
            self._unit.initialize(STEP_S)
        except (UnitError, StepFailed) as e:
            self._error = str(e)
            self.log(self._error, Fmi2Status.error)
            return
        self._set_targets, self._target_buf = self._unit.make_setter(self._inputs)
        self._get_reals, self._real_buf = self._unit.make_getter(self._reals)
        self._get_bools, self._bool_buf = self._unit.make_getter(self._bools)
        self._n = 0
        self._read_outputs()
        self._read_calculated()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error:
            self.log(f"doStep refused: {self._error}", Fmi2Status.error)
            return False
        if abs(step_size - STEP_S) > 1e-12 or abs(current_time - self._n * STEP_S) > 1e-3 * STEP_S:
            self.log(f"QuadrupedBody steps only by {STEP_S:g} s from its own clock (t = {self._n * STEP_S:.6g} "
                     f"s); got doStep({current_time!r}, {step_size!r})", Fmi2Status.error)
            return False
        self._target_buf[:] = self._targets
        self._set_targets()
        try:
            self._unit.step()
        except StepFailed as e:
            self._error = str(e)
            self.log(self._error, Fmi2Status.error)
            return False
        self._n += 1
        self._read_outputs()
        return True

    def terminate(self):
        self._unit.terminate()
