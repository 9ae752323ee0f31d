"""The co-simulation unit contract shared by FMUs, the Exudyn body and test mocks.

Call order (enforced by :class:`Unit`, like the FMI state machine):

1. construct the unit (it is INSTANTIATED);
2. ``set_parameters({...})`` any number of times: every parameter may be set;
3. ``initialize(step_size_s)``: the unit is INITIALIZED at step count n = 0;
4. repeatedly: call setters (inputs), ``step()`` (n -> n+1), call getters
   (outputs); ``set_parameters`` may change *tunable* parameters between steps;
5. ``terminate()``.

A call out of this order raises :class:`UnitStateError`. A step that cannot be
completed (NaN, fall, FMU error) raises :class:`StepFailed` with a reason and
leaves the unit FAILED; the caller decides what to record.

The hot path is the pair ``make_getter`` / ``make_setter``: each binds a fixed
list of variables once and returns a zero-argument callable plus the numpy
buffer it reads from or writes into, so a macro step allocates nothing.
Buffers are float64 for Real variables and int32 for Boolean and Integer
variables (the width of fmi2Boolean and fmi2Integer).

A unit may offer compiled forms of its step (:meth:`Unit.native_step`) and of its
getters and setters (their ``native`` attribute): the master then runs whole steps in
one compiled call (cosim.native) on the same buffers, with the same results.

Time is the integer step count ``n`` times the step size; it is never
accumulated.
"""
from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import numpy as np

from .errors import StepFailed, UnitError, UnitStateError  # noqa: F401  (the contract's errors)

if TYPE_CHECKING:
    from .native import NativeOp


class VarType(str, enum.Enum):
    REAL = "Real"
    BOOLEAN = "Boolean"
    INTEGER = "Integer"

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(np.float64) if self is VarType.REAL else np.dtype(np.int32)


class Causality(str, enum.Enum):
    PARAMETER = "parameter"
    CALCULATED_PARAMETER = "calculatedParameter"
    INPUT = "input"
    OUTPUT = "output"
    LOCAL = "local"
    INDEPENDENT = "independent"


class Variability(str, enum.Enum):
    CONSTANT = "constant"
    FIXED = "fixed"
    TUNABLE = "tunable"
    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


@dataclass(frozen=True)
class Variable:
    """One named variable of a unit, as a modelDescription.xml describes it."""

    name: str
    vr: int
    type: VarType
    causality: Causality
    variability: Variability
    unit: str = ""
    start: float | int | bool | None = None
    description: str = ""


class UnitState(enum.Enum):
    INSTANTIATED = "instantiated"
    INITIALIZED = "initialized"
    FAILED = "failed"
    TERMINATED = "terminated"


Getter = Callable[[], None]
Setter = Callable[[], None]


class Unit(ABC):
    """Base class: checks the call order, then delegates to the ``_*_impl`` methods."""

    def __init__(self, name: str):
        self.name = name
        self.state = UnitState.INSTANTIATED
        self.n = 0  # steps taken since initialize
        self.step_size = float("nan")

    # ---- description -------------------------------------------------
    @property
    @abstractmethod
    def variables(self) -> Mapping[str, Variable]:
        """All variables by name."""

    def variable(self, name: str) -> Variable:
        try:
            return self.variables[name]
        except KeyError:
            raise UnitError(self.name, "variable", f"no variable named '{name}'") from None

    @property
    def time(self) -> float:
        return self.n * self.step_size

    def identity(self) -> dict:
        """Everything about this unit that determines its results (hashed into the run id,
        cosim.identity): its class and every parameter's current value, defaults included.
        A unit with code of its own adds its version and a hash of its source."""
        values = {n: self.get(n) for n, v in self.variables.items() if v.causality is Causality.PARAMETER}
        return {"kind": "python", "class": f"{type(self).__module__}:{type(self).__qualname__}",
                "parameters": values}

    # ---- lifecycle ---------------------------------------------------
    def set_parameters(self, values: Mapping[str, float]) -> None:
        if self.state not in (UnitState.INSTANTIATED, UnitState.INITIALIZED):
            raise UnitStateError(self.name, "set_parameters", f"not allowed in state {self.state.value}")
        for name in values:
            v = self.variable(name)
            if v.causality is not Causality.PARAMETER:
                raise UnitError(self.name, "set_parameters", f"'{name}' is a {v.causality.value}, not a parameter")
            if self.state is UnitState.INITIALIZED and v.variability is not Variability.TUNABLE:
                raise UnitError(self.name, "set_parameters",
                                f"'{name}' is {v.variability.value}, so it cannot change after initialize")
        self._set_parameters_impl(dict(values))

    def initialize(self, step_size: float) -> None:
        if self.state is not UnitState.INSTANTIATED:
            raise UnitStateError(self.name, "initialize", f"not allowed in state {self.state.value}")
        if not step_size > 0:
            raise UnitError(self.name, "initialize", f"step size must be > 0, got {step_size}")
        self.step_size = float(step_size)
        self._initialize_impl(self.step_size)
        self.n = 0
        self.state = UnitState.INITIALIZED

    def step(self) -> None:
        """Advance n -> n+1 with the inputs last set."""
        if self.state is not UnitState.INITIALIZED:
            raise UnitStateError(self.name, "step", f"not allowed in state {self.state.value}")
        try:
            self._step_impl()
        except StepFailed:
            self.state = UnitState.FAILED
            raise
        self.n += 1

    def native_step(self) -> "NativeOp | None":
        """The step as a compiled op (cosim.native), or None (the master then calls :meth:`step`).

        The master runs it instead of :meth:`step` and moves ``n`` with :meth:`advance_to`; its
        handler leaves the unit FAILED and raises the StepFailed :meth:`step` would raise."""
        if self.state is not UnitState.INITIALIZED:
            return None
        op = self._native_step_impl()
        if op is None:
            return None
        from .native import NativeOp

        def on_nonzero(value: int) -> None:
            self.state = UnitState.FAILED
            op.on_nonzero(value)
            raise StepFailed(self.name, "error", f"the compiled step returned {value} at step {self.n + 1}")
        return NativeOp(op.fn, op.ctx, on_nonzero, op.keep)

    def advance_to(self, n: int) -> None:
        """The master ran this unit's :meth:`native_step` up to step count ``n``."""
        if self.state is not UnitState.INITIALIZED and n != self.n:
            raise UnitStateError(self.name, "advance_to", f"not allowed in state {self.state.value}")
        self.n = int(n)

    def terminate(self) -> None:
        if self.state is UnitState.TERMINATED:
            return
        self._terminate_impl()
        self.state = UnitState.TERMINATED

    # ---- data exchange -----------------------------------------------
    def _bind(self, names: Sequence[str], causalities: tuple[Causality, ...], what: str) -> list[Variable]:
        vs = [self.variable(n) for n in names]
        for v in vs:
            if v.causality not in causalities:
                raise UnitError(self.name, what, f"'{v.name}' is a {v.causality.value}")
        types = {v.type for v in vs}
        if len(types) > 1:
            raise UnitError(self.name, what, f"variables of mixed types {sorted(t.value for t in types)}")
        return vs

    def make_getter(self, names: Sequence[str], out: np.ndarray | None = None) -> tuple[Getter, np.ndarray]:
        """Bind outputs (or parameters) `names`; the callable fills `out` with their current values."""
        vs = self._bind(names, (Causality.OUTPUT, Causality.PARAMETER, Causality.CALCULATED_PARAMETER,
                                Causality.LOCAL, Causality.INPUT), "make_getter")
        out = self._buffer(vs, out, "make_getter")
        return self._make_getter_impl(vs, out), out

    def make_setter(self, names: Sequence[str], buf: np.ndarray | None = None) -> tuple[Setter, np.ndarray]:
        """Bind inputs `names`; the callable sends the values the caller wrote into `buf`.

        Without a ``buf`` the unit may hand out a buffer of its own (``_input_buffer``), e.g. the very
        array its model reads, so that filling the buffer is already the sending."""
        vs = self._bind(names, (Causality.INPUT,), "make_setter")
        if buf is None:
            buf = self._input_buffer(vs)
        buf = self._buffer(vs, buf, "make_setter")
        return self._make_setter_impl(vs, buf), buf

    def _input_buffer(self, vs: list[Variable]) -> np.ndarray | None:
        """A buffer of the unit's own for these inputs, or None (a new one is made)."""
        return None

    def _buffer(self, vs: list[Variable], buf: np.ndarray | None, what: str) -> np.ndarray:
        dtype = vs[0].type.dtype if vs else np.dtype(np.float64)
        if buf is None:
            return np.zeros(len(vs), dtype=dtype)
        if buf.shape != (len(vs),) or buf.dtype != dtype or not buf.flags.c_contiguous:
            raise UnitError(self.name, what, f"buffer must be a contiguous {dtype} array of length {len(vs)}")
        return buf

    def get(self, name: str):
        """Read one variable (slow path, for setup and tests)."""
        g, out = self.make_getter([name])
        g()
        v = out[0]
        t = self.variable(name).type
        return float(v) if t is VarType.REAL else (bool(v) if t is VarType.BOOLEAN else int(v))

    # ---- to implement ------------------------------------------------
    @abstractmethod
    def _set_parameters_impl(self, values: dict[str, float]) -> None: ...

    @abstractmethod
    def _initialize_impl(self, step_size: float) -> None: ...

    @abstractmethod
    def _step_impl(self) -> None: ...

    @abstractmethod
    def _make_getter_impl(self, vs: list[Variable], out: np.ndarray) -> Getter: ...

    @abstractmethod
    def _make_setter_impl(self, vs: list[Variable], buf: np.ndarray) -> Setter: ...

    def _terminate_impl(self) -> None:
        pass

    def _native_step_impl(self) -> "NativeOp | None":
        """The step n -> n + 1 as a compiled op: ``fn(ctx, n)`` returns 0, or a status for which
        ``on_nonzero`` raises StepFailed (unit.n is n then). None: no compiled step."""
        return None
