"""ContactDelay: a touch-sensor latency between the body and the controller, as a pythonfmu FMU.

A third unit for the quadruped system (docs/architecture.md): it passes the four contact flags
through with a delay of ``delay_steps`` communication steps, as a tactile afferent with a
conduction delay would (the paper's phase resetting, Eq. 7, then acts on late news of a
landing). Inserted by a study file only:

    [units.delay]
    fmu = "ContactDelay.fmu"
    [units.delay.parameters]
    delay_steps = 20                       # 2 ms at h = 0.1 ms
    [study]
    order = ["body", "delay", "controller"]
    [[connections]]
    from = "body.contact_{i}"
    to = "delay.contact_in_{i}"
    limbs = [1, 2, 3, 4]
    [[connections]]
    from = "delay.contact_out_{i}"
    to = "controller.contact_{i}"
    limbs = [1, 2, 3, 4]

Build: ``cosim fmu build --pythonfmu examples/contact_delay.py --out fmus``.
"""
from __future__ import annotations

from collections import deque

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

#: units of the Real variables, for the model description (cosim fmu build --pythonfmu); none here
UNITS: dict[str, str] = {}


class ContactDelay(Fmi2Slave):
    author = "quadruped-cosim examples"
    description = "Delays four Boolean contact flags by delay_steps communication steps (a sensor latency)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.delay_steps = 10
        for i in range(1, 5):
            setattr(self, f"contact_in_{i}", False)
            setattr(self, f"contact_out_{i}", False)
        self._queue: deque = deque()
        self._error = ""
        self.register_variable(Integer("delay_steps", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="delay in communication steps [-], >= 0"))
        for i in range(1, 5):
            self.register_variable(Boolean(f"contact_in_{i}", causality=Fmi2Causality.input,
                                           variability=Fmi2Variability.discrete,
                                           description=f"contact flag of limb {i} as the body reports it"))
        for i in range(1, 5):
            self.register_variable(Boolean(f"contact_out_{i}", causality=Fmi2Causality.output,
                                           variability=Fmi2Variability.discrete,
                                           description=f"contact flag of limb {i}, delay_steps steps later"))

    def exit_initialization_mode(self):
        if not (isinstance(self.delay_steps, int) and self.delay_steps >= 0):
            self._error = f"ContactDelay: delay_steps = {self.delay_steps} must be an integer >= 0"
            self.log(self._error, Fmi2Status.error)
            return
        # before anything has arrived, the delayed flags repeat the first inputs
        first = tuple(bool(getattr(self, f"contact_in_{i}")) for i in range(1, 5))
        self._queue = deque([first] * self.delay_steps)
        self._emit(first)

    def _emit(self, flags) -> None:
        for i, c in enumerate(flags, start=1):
            setattr(self, f"contact_out_{i}", c)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error:
            self.log(f"doStep refused: {self._error}", Fmi2Status.error)
            return False
        self._queue.append(tuple(bool(getattr(self, f"contact_in_{i}")) for i in range(1, 5)))
        self._emit(self._queue.popleft())
        return True
