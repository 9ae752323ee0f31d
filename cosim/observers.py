"""Generic observers: thinned time series, parameter schedules, a wall-clock limit, progress.

Application observers (the quadruped's landing recorder and fall detector) live with the
application; a run names them by import path (cosim.config.ObserverSpec).
"""
from __future__ import annotations

import bisect
import importlib
import time
from typing import Callable, Sequence

import numpy as np

from .config import Ramp, ScheduleEvent
from .master import (ManipulatorView, Manipulator, Observer, RunStatus, RunView, Stopper, StopRun,
                     first_nonfinite)
from .unit import StepFailed


def resolve(path: str) -> Callable:
    """'module:attribute' -> the attribute (how studies name unit types, observers and value maps)."""
    mod, sep, name = path.partition(":")
    if not sep or not mod or not name:
        raise ValueError(f"{path!r} is not an import path 'module:name'")
    try:
        obj = importlib.import_module(mod)
    except ImportError as e:
        raise ValueError(f"{path!r}: cannot import module '{mod}' ({e})") from None
    for part in name.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"{path!r}: module '{mod}' has no '{name}'") from None
    return obj


class TimeseriesRecorder(Observer):
    """Every ``every`` steps, the chosen 'unit.variable' values into a preallocated array.

    Produces the table ``timeseries`` (column t in s, then one column per name). A non-finite value
    fails the run (reason 'nan') naming the unit, the variable and t."""

    def __init__(self, names: Sequence[str], every: int, n_steps: int):
        self.names = list(names)
        self.period = int(every)
        self._rows = n_steps // self.period + 1
        self.data = np.full((self._rows, len(self.names) + 1), np.nan)
        self._k = 0
        self._h = float("nan")

    def on_start(self, view: RunView) -> None:
        self._h = view.h
        by_unit: dict[str, list[str]] = {}
        for full in self.names:
            u, v = full.split(".", 1)
            by_unit.setdefault(u, []).append(v)
        self._gets = []
        for u, vs in by_unit.items():
            variables = view.variables(u)
            groups: dict = {}  # mixed types within a unit: one getter per type
            for v in vs:
                if v not in variables:
                    raise StepFailed(u, "setup", f"no variable '{v}' to record")
                groups.setdefault(variables[v].type, []).append(v)
            for group in groups.values():
                g, buf = view.getter(u, group)
                cols = [self.names.index(f"{u}.{v}") + 1 for v in group]
                self._gets.append((g, buf, np.array(cols)))
        self.on_period(view)

    def on_period(self, view: RunView) -> None:
        if self._k >= self._rows:
            return
        row = self.data[self._k]
        row[0] = view.n
        for g, buf, cols in self._gets:
            g()
            if buf.dtype == np.float64:
                k = first_nonfinite(buf)
                if k >= 0:
                    name = self.names[cols[k] - 1]
                    raise StepFailed(name.split(".", 1)[0], "nan", f"output '{name.split('.', 1)[1]}' = "
                                     f"{buf[k]!r} at t = {view.time:.4f} s (recorded as a time series)")
            row[cols] = buf
        self._k += 1

    def frame(self, h: float | None = None):
        import pandas as pd
        d = self.data[: self._k]
        df = pd.DataFrame(d[:, 1:], columns=self.names)
        df.insert(0, "t", d[:, 0] * (self._h if h is None else h))
        return df

    def tables(self) -> dict:
        return {"timeseries": self.frame()}


class ParameterSchedule(Manipulator):
    """Sets tunable parameters at integer steps: events (staircases, releases) and linear ramps
    (cosim.config). Each applied value is annotated for observers under its record key."""

    def __init__(self, events: Sequence[ScheduleEvent] = (), ramps: Sequence[Ramp] = ()):
        self.events = sorted(events, key=lambda e: e.step)
        self.ramps = list(ramps)
        self._via = {r.via: resolve(r.via) for r in self.ramps if r.via}
        self._i = 0
        self._steps = sorted({e.step for e in self.events}
                             | {s for r in self.ramps for s in range(r.start_step, r.end_step + 1, r.every_steps)}
                             | {r.end_step for r in self.ramps})

    def next_step(self, n: int) -> int | None:
        k = bisect.bisect_right(self._steps, n)
        return self._steps[k] if k < len(self._steps) else None

    def on_start(self, view: ManipulatorView) -> None:
        self._apply(view)

    def on_period(self, view: ManipulatorView) -> None:
        self._apply(view)

    def _apply(self, view: ManipulatorView) -> None:
        n = view.n
        while self._i < len(self.events) and self.events[self._i].step <= n:
            e = self.events[self._i]
            view.set_parameters(e.unit, e.values)
            for k, v in (e.record or {f"{e.unit}.{k}": v for k, v in e.values.items()}).items():
                view.annotate(k, v)
            self._i += 1
        for r in self.ramps:
            if r.start_step <= n <= r.end_step and ((n - r.start_step) % r.every_steps == 0 or n == r.end_step):
                v = r.value(n)
                values = self._via[r.via](v, **r.via_args) if r.via else {r.parameter: v}
                view.set_parameters(r.unit, values)
                view.annotate(r.record_key, v)


class WallClockLimit(Stopper):
    """Fails a run that takes longer than ``limit_s`` of wall time (reason 'timeout', retried on a rerun)."""

    period = 1000

    def __init__(self, limit_s: float):
        self.limit_s = limit_s

    def on_start(self, view: RunView) -> None:
        self._t0 = time.perf_counter()

    def check(self, view: RunView) -> StopRun | None:
        if time.perf_counter() - self._t0 > self.limit_s:
            return StopRun(f"timeout: more than {self.limit_s:g} s of wall time at t = {view.time:.2f} s",
                           RunStatus.FAILED)
        return None


class ProgressEmitter(Observer):
    """Calls ``emit(("progress", run_id, n, steps))`` once per ``period`` steps (a simulated second)."""

    period = 10000

    def __init__(self, emit: Callable, run_id: str, steps: int):
        self.emit, self.run_id, self.steps = emit, run_id, steps

    def on_period(self, view: RunView) -> None:
        self.emit(("progress", self.run_id, view.n, self.steps))
