"""The master algorithm: a fixed macro step, Gauss-Seidel or Jacobi, observers.

Delay semantics (h = macro step, units in the system's order, e.g. body then controller):

* Gauss-Seidel (default). For macro step n -> n+1 each unit in turn takes its
  inputs, steps, and publishes its outputs before the next unit steps. The
  controller therefore sees the body's contacts of t_{n+1} (no delay), and the
  body steps t_n -> t_{n+1} with the targets the controller computed at t_n:
  a delay of one macro step on the controller -> body path only.
* Jacobi. Every unit steps t_n -> t_{n+1} from the outputs of t_n; each
  direction of the loop sees a delay of one macro step.

The loop allocates no numpy arrays: every exchange goes through buffers bound
once in :meth:`Master.initialize`; where a source's outputs map one-to-one onto
a destination's inputs the getter writes straight into the setter's buffer.

Three roles watch a run (libcosim's observer/manipulator split):

* an :class:`Observer` only reads, through a :class:`RunView` (time, variable
  descriptions, getters of outputs and parameters, the master's published
  buffers, the annotations manipulators made);
* a :class:`Manipulator` also writes, through a :class:`ManipulatorView`:
  tunable parameters between steps, and annotations (e.g. the current value
  of a swept quantity) that observers record;
* a :class:`Stopper` may end the run: its ``check`` returns a :class:`StopRun`
  (a fall, a timeout) or None.

Per macro step: each unit's setters, step and getters (in the scheme's
order), n -> n + 1, then the observers' step hooks; every ``period`` steps,
the manipulators, observers and stoppers with that period, in that order.
"""
from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numba
import numpy as np

from . import native
from .errors import CosimError
from .system import System
from .unit import StepFailed, Unit, UnitError, Variable, VarType


class Scheme(str, enum.Enum):
    GAUSS_SEIDEL = "gauss-seidel"
    JACOBI = "jacobi"


class RunStatus(str, enum.Enum):
    OK = "ok"
    FAILED = "failed"


class StopRun(CosimError):
    """Raised by an observer to end a run early; ``status`` says whether that is a success. Not an
    error (a stopper's verdict), but under the core's root like everything the core raises."""

    def __init__(self, reason: str, status: RunStatus = RunStatus.OK):
        self.reason, self.status = reason, status
        super().__init__(reason)


@dataclass
class RunResult:
    status: RunStatus
    reason: str
    steps: int
    wall_time_s: float
    step_size_s: float

    @property
    def sim_time_s(self) -> float:
        return self.steps * self.step_size_s


class RunView:
    """What an observer may see of a running master: it reads, it never changes the run."""

    def __init__(self, master: "Master"):
        self._m = master
        self.annotations: Mapping[str, float] = MappingProxyType(master._annotations)

    @property
    def n(self) -> int:
        """Macro steps completed (t = n h)."""
        return self._m.n

    @property
    def h(self) -> float:
        return self._m.h

    @property
    def time(self) -> float:
        return self._m.n * self._m.h

    @property
    def unit_names(self) -> list[str]:
        return list(self._m.system.units)

    def variables(self, unit: str) -> Mapping[str, Variable]:
        return self._m.units[unit].variables

    def getter(self, unit: str, names: Sequence[str]) -> tuple[Callable[[], None], np.ndarray]:
        """A bound getter (zero-argument callable) of outputs or parameters, and the buffer it fills."""
        return self._m.units[unit].make_getter(names)

    def get(self, unit: str, name: str):
        return self._m.units[unit].get(name)

    def published(self, unit: str, names: Sequence[str]) -> np.ndarray | None:
        """The buffer the master refreshes after every step with exactly these outputs, if any
        (read it instead of binding a getter of your own: no extra call per step)."""
        return self._m.published(unit, names)


class ManipulatorView(RunView):
    """A manipulator's view: it may also change tunable parameters and annotate the run."""

    def set_parameters(self, unit: str, values: Mapping[str, float]) -> None:
        self._m.units[unit].set_parameters(values)

    def annotate(self, key: str, value: float) -> None:
        self._m._annotations[key] = float(value)


class Observer:
    """Watches a run through a read-only :class:`RunView`. ``period`` > 0: ``on_period`` is called every
    ``period`` steps. ``step_hook(view)`` returns a zero-argument callable run after every macro step,
    or None; keep it cheap, and give it a compiled form (its ``native``, cosim.native) so that the
    master's compiled loop need not return to Python for it every step."""

    period: int = 0

    def next_step(self, n: int) -> int | None:
        """The next step after ``n`` at which ``on_period`` runs (default: multiples of ``period``)."""
        return (n // self.period + 1) * self.period if self.period > 0 else None

    def on_start(self, view: RunView) -> None: ...
    def step_hook(self, view: RunView) -> Callable[[], None] | None: return None
    def on_period(self, view: RunView) -> None: ...
    def on_end(self, view: RunView, result: RunResult) -> None: ...

    def tables(self) -> dict:
        """Result tables this observer produced (name -> pandas DataFrame), e.g. {'events': ...}."""
        return {}

    def columns(self) -> dict:
        """Scalars for the run's row (runs.parquet), e.g. a distance travelled."""
        return {}


class Manipulator(Observer):
    """Changes the run between steps, through a :class:`ManipulatorView` (parameter schedules, clamps)."""


class Stopper(Observer):
    """May end the run: ``check(view)`` is called every ``period`` steps (after the step)."""

    def check(self, view: RunView) -> StopRun | None:
        return None


_CONVERT = {
    "bool_to_real": lambda src, dst: np.copyto(dst, src, casting="unsafe"),
    "int_to_real": lambda src, dst: np.copyto(dst, src, casting="unsafe"),
    "bool_to_int": lambda src, dst: np.copyto(dst, src, casting="unsafe"),
    "int_to_bool": lambda src, dst: np.copyto(dst, src != 0, casting="unsafe"),
    "real_to_bool": lambda src, dst: np.copyto(dst, src > 0.5, casting="unsafe"),
}


def _after(k: int | None, n: int) -> int | None:
    """An observer's next call, only if it lies ahead (a step in the past is never)."""
    return k if k is not None and k > n else None


@numba.njit(cache=True)
def first_nonfinite(buf) -> int:
    """Index of the first NaN or infinite value of a float64 buffer, or -1 (one compiled call per step)."""
    for k in range(buf.shape[0]):
        if not np.isfinite(buf[k]):
            return k
    return -1


def _finite_check(unit: str, names: Sequence[str], buf: np.ndarray, master: "Master") -> Callable[[], None]:
    """An op that fails the run (reason 'nan') when ``unit`` delivered a non-finite output, naming it."""
    from .ccall import first_nonfinite_at
    names = list(names)
    first, addr, n = first_nonfinite_at(), buf.ctypes.data, len(buf)

    def check() -> None:
        k = first(addr, n)
        if k >= 0:
            t = (master.n + 1) * master.h if master._ready else master.n * master.h
            raise StepFailed(unit, "nan", f"output '{names[k]}' = {buf[k]!r} at t = {t:.4f} s "
                                          f"(a non-finite value delivered to another unit)")
    check.native = lambda: (native.finite_check(buf, lambda _k: check()),)
    return check


@dataclass
class _Group:
    unit: str
    type: VarType
    names: list[str] = field(default_factory=list)


class Master:
    """Steps a validated :class:`System` with a fixed macro step ``step_size`` (s)."""

    def __init__(self, system: System, step_size: float = 1e-4, scheme: Scheme | str = Scheme.GAUSS_SEIDEL,
                 observers: Sequence[Observer] = (), compiled: bool = True):
        self.system = system
        #: run the steps in cosim.native's compiled loop when every op offers a compiled form (the same
        #: ops on the same buffers: the same bits); False keeps the Python loop (tests compare the two)
        self.compiled = bool(compiled)
        #: whether the last run() stepped in the compiled loop
        self.ran_compiled = False
        self.h = float(step_size)
        self.scheme = Scheme(scheme)
        self.observers = list(observers)
        self.n = 0
        self._ready = False
        self._annotations: dict[str, float] = {}

    @property
    def time(self) -> float:
        return self.n * self.h

    @property
    def units(self) -> dict[str, Unit]:
        return self.system.units

    # ---- binding ---------------------------------------------------------
    def initialize(self) -> None:
        """Initialise every unit, bind the exchange buffers and propagate the initial outputs."""
        self.system.validate()
        for name in self.system.order:
            self.units[name].initialize(self.h)
        src_groups: dict[tuple[str, VarType], _Group] = {}
        dst_groups: dict[tuple[str, VarType], _Group] = {}
        for c in self.system.connections:
            s = self.units[c.src_unit].variable(c.src_var)
            d = self.units[c.dst_unit].variable(c.dst_var)
            g = src_groups.setdefault((c.src_unit, s.type), _Group(c.src_unit, s.type))
            if c.src_var not in g.names:
                g.names.append(c.src_var)
            dst_groups.setdefault((c.dst_unit, d.type), _Group(c.dst_unit, d.type)).names.append(c.dst_var)

        self._published: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
        self._setters: dict[str, list] = {u: [] for u in self.system.order}
        self._getters: dict[str, list] = {u: [] for u in self.system.order}
        self._copies: dict[str, list] = {u: [] for u in self.system.order}
        dst_bufs = {}
        for key, g in dst_groups.items():
            setter, buf = self.units[g.unit].make_setter(g.names)
            self._setters[g.unit].append(setter)
            dst_bufs[key] = buf
        for key, g in src_groups.items():
            conns = [c for c in self.system.connections if (c.src_unit, self.units[c.src_unit].variable(c.src_var).type) == key]
            dkeys = {(c.dst_unit, self.units[c.dst_unit].variable(c.dst_var).type) for c in conns}
            share = None
            if len(dkeys) == 1 and all(c.convert is None for c in conns):
                dk = next(iter(dkeys))
                dg = dst_groups[dk]
                if len(conns) == len(dg.names) == len(g.names) and \
                        [c.dst_var for c in conns] == dg.names and [c.src_var for c in conns] == g.names:
                    share = dst_bufs[dk]
            getter, sbuf = self.units[g.unit].make_getter(g.names, out=share)
            self._getters[g.unit].append(getter)
            if g.type is VarType.REAL:  # every value that crosses to another unit is checked as finite
                self._getters[g.unit].append(_finite_check(g.unit, g.names, sbuf, self))
            self._published[(g.unit, tuple(g.names))] = sbuf
            if share is not None:
                continue
            for dk in dkeys:
                dg = dst_groups[dk]
                sel = [c for c in conns if (c.dst_unit, self.units[c.dst_unit].variable(c.dst_var).type) == dk]
                sidx = np.array([g.names.index(c.src_var) for c in sel], dtype=np.intp)
                didx = np.array([dg.names.index(c.dst_var) for c in sel], dtype=np.intp)
                conv = sel[0].convert
                self._copies[g.unit].append(self._copy_op(sbuf, sidx, dst_bufs[dk], didx, conv))
        # Propagate initial outputs so every unit starts from its partners' values at t = 0.
        for u in self.system.order:
            for op in self._getters[u] + self._copies[u]:
                op()
        self._ready = True

    def published(self, unit: str, names: Sequence[str]) -> np.ndarray | None:
        """The buffer the master refreshes after every step with exactly these outputs, if any.

        Observers read it instead of binding a getter of their own (no extra call per step).
        """
        return self._published.get((unit, tuple(names)))

    @staticmethod
    def _copy_op(src: np.ndarray, sidx: np.ndarray, dst: np.ndarray, didx: np.ndarray, conv: str | None):
        tmp_src = np.empty(len(sidx), dtype=src.dtype)
        tmp_dst = np.empty(len(didx), dtype=dst.dtype)
        whole = np.array_equal(didx, np.arange(len(dst)))
        fn = _CONVERT[conv] if conv else None

        def op():
            np.take(src, sidx, out=tmp_src)
            if fn is None:
                if whole:
                    dst[:] = tmp_src
                else:
                    dst[didx] = tmp_src
            else:
                fn(tmp_src, tmp_dst)
                dst[didx] = tmp_dst
        if fn is None and src.dtype == dst.dtype and src.dtype in (np.float64, np.int32):
            op.native = lambda: (native.copy(src, sidx, dst, didx),)
        return op

    def _ops(self) -> list[Callable[[], None]]:
        order = self.system.order
        if self.scheme is Scheme.GAUSS_SEIDEL:
            ops = []
            for u in order:
                ops += self._setters[u] + [self.units[u].step] + self._getters[u] + self._copies[u]
        else:
            ops = [op for u in order for op in self._setters[u] + [self.units[u].step]]
            ops += [op for u in order for op in self._getters[u] + self._copies[u]]
        return ops

    #: most ops per step without a compiled form for which the compiled loop still pays: each one is
    #: a return to Python (about a microsecond), the Python loop one call per op
    MAX_PYTHON_OPS = 1

    def _program(self, ops: list[Callable[[], None]], hooks: list[Callable[[], None]]) -> native.Program | None:
        """The same step as compiled ops (cosim.native), an op without a compiled form run from it in
        Python; None when more than MAX_PYTHON_OPS ops have none."""
        steps = {self.units[u].step: u for u in self.system.order}
        unit_ops, hook_ops, step_index = [], [], {}
        in_python = 0

        def compiled(op) -> tuple[native.NativeOp, ...]:
            nonlocal in_python
            if op in steps:
                nat = self.units[steps[op]].native_step()
                step_index[steps[op]] = len(unit_ops)
                nat = None if nat is None else (nat,)
            else:
                nat = native.native_of(op)
            if nat is None:
                in_python += 1
                nat = (native.in_python(op),)
            return nat
        for op in ops:
            unit_ops += compiled(op)
        for hook in hooks:
            hook_ops += compiled(hook)
        if in_python > self.MAX_PYTHON_OPS:
            return None
        return native.Program(unit_ops, hook_ops, step_index)

    #: most steps per compiled call (0.2 s of wall time for the twin: Ctrl-C is seen between calls)
    _NATIVE_CHUNK = 20000

    def _run_compiled(self, program: native.Program, stop: int) -> None:
        """Steps self.n -> stop in the compiled loop. An op that stops it has its handler called at
        the op's moment: the master's step count as the Python loop would have it, and the op's own
        unit's when it is a unit's step; every unit's when the handler raises and at the end."""
        run, ops, n_unit_ops, last = program.run, program.ops, program.n_unit_ops, len(program.ops)
        units = [(u, program.step_index[name]) for name, u in self.units.items()]
        stepping = {k: u for u, k in units}  # op index -> the unit whose step it is
        n, j, j0 = self.n, -1, 0
        try:
            while self.n < stop:
                end = min(stop, self.n + self._NATIVE_CHUNK)
                hit = run(self.n, end, j0)
                if hit is None:
                    self.n, j0 = end, 0
                    continue
                n, j, value = hit
                self.n = n + 1 if j >= n_unit_ops else n  # a step hook's op: the step count has moved
                u = stepping.get(j)
                if u is not None:
                    u.advance_to(n)
                ops[j].on_nonzero(value)  # raises, or returns: go on with the next op
                self.n, j0 = (n, j + 1) if j + 1 < last else (n + 1, 0)
        except BaseException:
            for u, k in units:  # the units stepped before op j
                u.advance_to(n + 1 if k < j else n)
            raise
        for u, _ in units:
            u.advance_to(self.n)

    # ---- running ---------------------------------------------------------
    def _views(self) -> tuple[RunView, ManipulatorView]:
        return RunView(self), ManipulatorView(self)

    def run(self, n_steps: int) -> RunResult:
        """Advance ``n_steps`` macro steps (or until a stopper stops or a unit fails)."""
        if not self._ready:
            self.initialize()
        view, mview = self._views()
        views = [mview if isinstance(ob, Manipulator) else view for ob in self.observers]
        status, reason = RunStatus.OK, "completed"
        end = self.n + int(n_steps)
        t0 = time.perf_counter()
        try:
            ops = self._ops()
            for ob, v in zip(self.observers, views):
                ob.on_start(v)
            hooks = [h for h in (ob.step_hook(v) for ob, v in zip(self.observers, views)) if h is not None]
            # at the same step: manipulators, then observers, then stoppers
            order = {Manipulator: 0, Stopper: 2}
            timed = sorted(((ob, v) for ob, v in zip(self.observers, views)),
                           key=lambda p: next((k for c, k in order.items() if isinstance(p[0], c)), 1))
            nxt = [_after(ob.next_step(self.n), self.n) for ob, _ in timed]
            program = self._program(ops, hooks) if self.compiled else None
            self.ran_compiled = program is not None
            while self.n < end:
                stop = min([end] + [k for k in nxt if k is not None])
                if program is not None:
                    self._run_compiled(program, stop)
                while self.n < stop:
                    for op in ops:
                        op()
                    self.n += 1
                    for hook in hooks:
                        hook()
                for i, (ob, v) in enumerate(timed):
                    if nxt[i] == self.n:
                        ob.on_period(v)
                        if isinstance(ob, Stopper):
                            halt = ob.check(v)
                            if halt is not None:
                                raise halt
                        nxt[i] = _after(ob.next_step(self.n), self.n)
        except StopRun as e:
            status, reason = e.status, e.reason
            self.n = min(u.n for u in self.units.values())
        except StepFailed as e:
            status, reason = RunStatus.FAILED, f"{e.reason}: {e}"
            self.n = min(u.n for u in self.units.values())
        except UnitError as e:
            status, reason = RunStatus.FAILED, f"unit-error: {e}"
            self.n = min(u.n for u in self.units.values())
        except (ArithmeticError, RuntimeError, ValueError) as e:
            status, reason = RunStatus.FAILED, f"error: {type(e).__name__}: {e}"
            self.n = min(u.n for u in self.units.values())
        result = RunResult(status, reason, self.n, time.perf_counter() - t0, self.h)
        for ob, v in zip(self.observers, views):
            ob.on_end(v, result)
        return result

    def terminate(self) -> None:
        for u in self.units.values():
            u.terminate()
