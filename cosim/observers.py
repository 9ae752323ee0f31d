"""Observers: per-landing events, thinned time series, parameter schedules, progress."""
from __future__ import annotations

import math
import sys
import time
from typing import Callable, Sequence

import numba
import numpy as np

from .master import Master, Observer, RunResult, RunStatus, StopRun, first_nonfinite
from .unit import StepFailed

TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def _detect_landings(contact, prev, off_steps, last_fall, n, min_off_steps):
    """Bit i set when limb i lands: a rising contact after >= min_off_steps steps off the ground.

    Chatter at lift-off and grazing early in swing reset the off counter, so they never count;
    the last falling edge before a landing is that stride's lift-off.
    """
    mask = 0
    for i in range(contact.shape[0]):
        c = contact[i] != 0
        if c:
            if prev[i] == 0 and off_steps[i] >= min_off_steps:
                mask |= 1 << i
            off_steps[i] = 0
        else:
            if prev[i] != 0:
                last_fall[i] = n
            off_steps[i] += 1
        prev[i] = 1 if c else 0
    return mask


@numba.njit(cache=True)
def _rising_contacts(contact, prev, off_steps, last_fall, n):
    """Bit i set when contact i rose on this step; tracks lift-off times like _detect_landings."""
    return _detect_landings(contact, prev, off_steps, last_fall, n, 0)


def _counter_changes(counts, prev_counts) -> int:
    mask = 0
    for i in range(len(counts)):
        if counts[i] != prev_counts[i]:
            mask |= 1 << i
            prev_counts[i] = counts[i]
    return mask


def wrap_2pi(x):
    """Wrap to [0, 2π) (Eq. 5's convention for phase differences)."""
    return np.mod(x, TWO_PI)


class LandingRecorder(Observer):
    """One row per landing, checked after every macro step.

    A landing is the controller's own event when it publishes landing counters
    (``landings_1..4``, as PhaseResetCPG does: each count is one phase reset, Eq. 7, which is
    what the paper plots). For a controller without them it is a rising body contact after at
    least ``min_off_s`` off the ground (default 20 ms, a fifth of T_sw), so swapped controllers
    are still recorded. Lift-off times always come from the body's contact flags. Each row holds the controller's phases after the step (so for the
    phase-resetting CPG the landed limb shows φ_AEP), the phase differences of Eq. 5, the
    landing phase, per-landing body diagnostics, the previous stance interval (for
    footprint diagrams and duty factors) and the current value of every swept parameter.
    """

    def __init__(self, body: str = "body", controller: str = "controller", min_off_s: float = 0.02,
                 diagnostics: Sequence[str] = ("euler_1", "euler_2", "theta_w", "x_1", "v_x",
                                               "hip_1_z", "hip_2_z", "hip_3_z", "hip_4_z"),
                 swept: Callable[[], dict] | None = None, phi_aep: Callable[[], float] | None = None):
        self.body, self.controller = body, controller
        self.min_off_s = min_off_s
        self.diagnostics = list(diagnostics)
        self.swept = swept or (lambda: {})
        self.phi_aep = phi_aep
        self.rows: list[dict] = []

    def on_start(self, master: Master) -> None:
        body, ctrl = master.units[self.body], master.units[self.controller]
        names = [f"contact_{i}" for i in range(1, 5)]
        pub = master.published(self.body, names)
        if pub is not None:  # the master refreshes it every step already
            self._contact_get, self._contact = (lambda: None), pub
        else:
            self._contact_get, self._contact = body.make_getter(names)
        counters = [f"landings_{i}" for i in range(1, 5)]
        self._counted = all(c in ctrl.variables for c in counters)
        if self._counted:
            self._count_get, self._count = ctrl.make_getter(counters)
            self._count_get()
            self._prev_count = self._count.astype(np.int64)
        self._phase_get, self._phase = ctrl.make_getter([f"phase_{i}" for i in range(1, 5)])
        land = [f"phi_land_{i}" for i in range(1, 5)]
        self._has_land = all(n in ctrl.variables for n in land)
        if self._has_land:
            self._land_get, self._land = ctrl.make_getter(land)
        diag = [d for d in self.diagnostics if d in body.variables]
        self._diag_names = diag
        self._diag_get, self._diag = body.make_getter(diag)
        self._prev = np.zeros(4, np.int64)
        self._off = np.full(4, 10**9, np.int64)  # the first touchdown of a swinging leg counts
        self._last_fall = np.full(4, -1, np.int64)
        self._last_land = np.full(4, -1, np.int64)
        self._min_off = int(round(self.min_off_s / master.h))
        self._contact_get()
        self._prev[:] = self._contact != 0
        self._off[self._contact != 0] = 0

    def step_hook(self, master: Master):
        contact, prev, off, fall = self._contact, self._prev, self._off, self._last_fall
        get, min_off, unit, record = self._contact_get, self._min_off, master.units[self.body], self._record
        if self._counted:
            # A controller's landing (touchdown) counter only moves on a step where that contact rose
            # (docs/controller-contract.md), so the counters are read only on such steps.
            cget, counts, pcounts, rising = self._count_get, self._count, self._prev_count, _rising_contacts

            def hook():
                get()
                if rising(contact, prev, off, fall, unit.n):
                    cget()
                    mask = _counter_changes(counts, pcounts)
                    if mask:
                        record(master, mask)
            return hook
        detect = _detect_landings

        def hook():
            get()
            mask = detect(contact, prev, off, fall, unit.n, min_off)
            if mask:
                record(master, mask)
        return hook

    def _record(self, master: Master, mask: int) -> None:
        self._phase_get()
        self._diag_get()
        if self._has_land:
            self._land_get()
        n = master.units[self.body].n
        for unit, names, buf in ((self.controller, [f"phase_{i}" for i in range(1, 5)], self._phase),
                                 (self.body, self._diag_names, self._diag)):
            k = first_nonfinite(buf)
            if k >= 0:  # a recorder never stores a non-finite value silently
                raise StepFailed(unit, "nan", f"output '{names[k]}' = {buf[k]!r} at t = {n * master.h:.4f} s "
                                              f"(recorded at a landing)")
        ph = self._phase
        sweep = self.swept()
        aep = self.phi_aep() if self.phi_aep else float("nan")
        for i in range(4):
            if not mask & (1 << i):
                continue
            land_phase = float(self._land[i]) if self._has_land else float(ph[i])
            row = {"step": n, "t": n * master.h, "limb": i + 1,
                   "phase_1": float(ph[0]), "phase_2": float(ph[1]), "phase_3": float(ph[2]),
                   "phase_4": float(ph[3]),
                   "delta_12": float(wrap_2pi(ph[0] - ph[1])), "delta_13": float(wrap_2pi(ph[0] - ph[2])),
                   "delta_34": float(wrap_2pi(ph[2] - ph[3])),
                   "phi_land": land_phase,
                   "landing_phase_error": float((land_phase - aep + math.pi) % TWO_PI - math.pi),
                   "t_prev_land": self._last_land[i] * master.h if self._last_land[i] >= 0 else float("nan"),
                   "t_prev_liftoff": self._last_fall[i] * master.h if self._last_fall[i] >= 0 else float("nan")}
            for k, name in enumerate(self._diag_names):
                row[name] = float(self._diag[k])
            row.update(sweep)
            self.rows.append(row)
            self._last_land[i] = n


class TimeseriesRecorder(Observer):
    """Every ``every`` steps, the chosen 'unit.variable' values into a preallocated array."""

    def __init__(self, names: Sequence[str], every: int, n_steps: int):
        self.names = list(names)
        self.period = int(every)
        self._rows = n_steps // self.period + 1
        self.data = np.full((self._rows, len(self.names) + 1), np.nan)
        self._k = 0

    def on_start(self, master: Master) -> None:
        by_unit: dict[str, list[str]] = {}
        for full in self.names:
            u, v = full.split(".", 1)
            by_unit.setdefault(u, []).append(v)
        self._gets = []
        for u, vs in by_unit.items():
            unit = master.units[u]
            # mixed types within a unit: one getter per type
            groups: dict = {}
            for v in vs:
                groups.setdefault(unit.variable(v).type, []).append(v)
            for t, group in groups.items():
                g, buf = unit.make_getter(group)
                cols = [self.names.index(f"{u}.{v}") + 1 for v in group]
                self._gets.append((g, buf, np.array(cols)))
        self.on_period(master)

    def on_period(self, master: Master) -> None:
        if self._k >= self._rows:
            return
        row = self.data[self._k]
        row[0] = master.n
        for g, buf, cols in self._gets:
            g()
            if buf.dtype == np.float64:
                k = first_nonfinite(buf)
                if k >= 0:
                    name = self.names[cols[k] - 1]
                    raise StepFailed(name.split(".", 1)[0], "nan", f"output '{name.split('.', 1)[1]}' = "
                                     f"{buf[k]!r} at t = {master.time:.4f} s (recorded as a time series)")
            row[cols] = buf
        self._k += 1

    def frame(self, h: float):
        import pandas as pd
        d = self.data[: self._k]
        df = pd.DataFrame(d[:, 1:], columns=self.names)
        df.insert(0, "t", d[:, 0] * h)
        return df


class ParameterSchedule(Observer):
    """Sets tunable parameters during a run, at integer steps.

    ``events``: ``[step, unit, {name: value}, {record_key: value}]`` items (staircases, releases);
    ``ramps``: linear segments ``{unit, name, start_step, end_step, from, to, every_steps, record_key}``
    evaluated at integer steps as from + (to − from)(n − start)/(end − start), so a continuous
    ramp is reproducible bit for bit. ``current`` holds the latest recorded values (for events).
    """

    def __init__(self, events: list = (), ramps: list = (), period: int = 100, beta_t_sw: float = 0.1):
        self.events = sorted((list(e) for e in events), key=lambda e: e[0])
        self.ramps = [dict(r) for r in ramps]
        steps = [int(r["every_steps"]) for r in self.ramps]
        self.period = math.gcd(period, *steps) if steps else period
        self.beta_t_sw = beta_t_sw
        self._i = 0
        self.current: dict[str, float] = {}

    def on_start(self, master: Master) -> None:
        self._apply(master)

    def on_period(self, master: Master) -> None:
        self._apply(master)

    def _apply(self, master: Master) -> None:
        n = master.n
        while self._i < len(self.events) and self.events[self._i][0] <= n:
            _, unit, values, record = (self.events[self._i] + [{}])[:4]
            master.units[unit].set_parameters(values)
            self.current.update({k: float(v) for k, v in (record or
                                 {f"{unit}.{k}": v for k, v in values.items()}).items()})
            self._i += 1
        for r in self.ramps:
            if r["start_step"] <= n <= r["end_step"] and (n - r["start_step"]) % r["every_steps"] == 0:
                frac = (n - r["start_step"]) / (r["end_step"] - r["start_step"])
                v = r["from"] + (r["to"] - r["from"]) * frac
                if (r["unit"], r["name"]) == ("controller", "beta"):  # β -> T_st (Eq. 3)
                    values = {"T_st": v * self.beta_t_sw / (1.0 - v)}
                else:
                    values = {r["name"]: v}
                master.units[r["unit"]].set_parameters(values)
                self.current[r["record_key"]] = float(v)


class WallClockLimit(Observer):
    """Fails a run that takes longer than ``limit_s`` of wall time (reason 'timeout', retried on a rerun)."""

    period = 1000

    def __init__(self, limit_s: float):
        self.limit_s = limit_s

    def on_start(self, master: Master) -> None:
        self._t0 = time.perf_counter()

    def on_period(self, master: Master) -> None:
        if time.perf_counter() - self._t0 > self.limit_s:
            raise StopRun(f"timeout: more than {self.limit_s:g} s of wall time at t = {master.time:.2f} s",
                          RunStatus.FAILED)


class FallDetector(Observer):
    """Ends the run as failed if the front body's COM drops below ``min_height_m``."""

    def __init__(self, body: str = "body", min_height_m: float = 0.05, period: int = 100):
        self.body, self.min_height_m, self.period = body, min_height_m, period

    def on_start(self, master: Master) -> None:
        self._get, self._z = master.units[self.body].make_getter(["x_3"])

    def on_period(self, master: Master) -> None:
        self._get()
        if not self._z[0] >= self.min_height_m:
            raise StopRun(f"fall: body height {self._z[0]:.4f} m < {self.min_height_m} m at t = "
                          f"{master.time:.3f} s", RunStatus.FAILED)


class Progress(Observer):
    """A text progress bar of simulated time, on stderr, for runs longer than a few seconds."""

    def __init__(self, n_steps: int, label: str = "", period: int = 2000, stream=None):
        self.n_steps, self.label, self.period = n_steps, label, period
        self.stream = stream or sys.stderr

    def on_start(self, master: Master) -> None:
        self._t0 = time.perf_counter()
        self._n0 = master.n
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_decile = -1

    def on_period(self, master: Master) -> None:
        done = (master.n - self._n0) / max(1, self.n_steps)
        if not self._tty:  # a log file gets one line per 10 %
            decile = int(10 * done)
            if decile == self._last_decile:
                return
            self._last_decile = decile
        el = time.perf_counter() - self._t0
        eta = el / done * (1 - done) if done > 0 else float("nan")
        bar = "#" * int(30 * done)
        head, tail = ("\r", "") if self._tty else ("", "\n")
        self.stream.write(f"{head}{self.label} [{bar:<30}] {100 * done:5.1f}%  "
                          f"t={master.time:7.2f} s  ETA {eta:5.0f} s{tail}")
        self.stream.flush()

    def on_end(self, master: Master, result: RunResult) -> None:
        if self._tty:
            self.on_period(master)
        self.stream.write(f"  {self.label}: {result.status.value}\n")
        self.stream.flush()
