"""The quadruped's observers: landing events, falls, distance travelled.

They are attached to a run by import path (quadruped/system.toml) and read the run through the
core's read-only view (cosim.master.RunView).
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numba
import numpy as np

from cosim import native
from cosim.ccall import as_voidptr, entry_point
from cosim.master import Observer, RunResult, RunStatus, RunView, Stopper, StopRun, first_nonfinite
from cosim.unit import StepFailed

from .paper import TWO_PI, phi_aep

LIMBS = (1, 2, 3, 4)
#: how often a run that stops when settled checks its Δ13 (steps: 0.1 s at h = 0.1 ms)
SETTLE_CHECK_STEPS = 1000
CONTACTS = [f"contact_{i}" for i in LIMBS]
PHASES = [f"phase_{i}" for i in LIMBS]
COUNTERS = [f"landings_{i}" for i in LIMBS]
LAND_PHASES = [f"phi_land_{i}" for i in LIMBS]
#: the body's 15 coordinates in its own order (body_exudyn.model): what the motion table holds
MOTION_COORDINATES = ("x_1", "x_2", "x_3", "euler_3", "euler_1", "euler_2", "theta_w") + \
    tuple(f"theta_{i}_{j}" for i in LIMBS for j in (1, 2))
DIAGNOSTICS = ("euler_1", "euler_2", "theta_w", "x_1", "v_x", "hip_1_z", "hip_2_z", "hip_3_z", "hip_4_z")


@numba.njit(cache=True)
def track_contacts(contact, prev, off_steps, last_fall, last_rise, n, min_off_steps):
    """Follow the four contact flags after step n; bit i set when limb i touched down: a rising
    contact after >= min_off_steps steps off the ground.

    Chatter at lift-off and grazing early in swing reset the off counter, so they never count;
    the last falling edge before a landing is that stride's lift-off, the last rising edge its
    touchdown (both in the contact signal's own time).
    """
    mask = 0
    for i in range(contact.shape[0]):
        c = contact[i] != 0
        if c:
            if prev[i] == 0:
                last_rise[i] = n
                if off_steps[i] >= min_off_steps:
                    mask |= 1 << i
            off_steps[i] = 0
        else:
            if prev[i] != 0:
                last_fall[i] = n
            off_steps[i] += 1
        prev[i] = 1 if c else 0
    return mask


@numba.njit(cache=True)
def count_changes(counts, prev_counts):
    """Bit i set when limb i's landing counter moved since the last call (the counter is the
    controller's own report of a landing, read after every step whatever the stepping scheme)."""
    mask = 0
    for i in range(counts.shape[0]):
        if counts[i] != prev_counts[i]:
            mask |= 1 << i
            prev_counts[i] = counts[i]
    return mask


@numba.njit(cache=True)
def _scan_at(ac, aprev, aoff, afall, arise, acount, apcount, n, min_off_steps):
    """One compiled call per step on the buffers at these addresses (its entry point: no array
    unboxing per step): the contacts are followed, and the landings returned as a bit mask, from
    the controller's counters when ``acount`` is not 0, else from the touchdowns."""
    four = (4,)
    touched = track_contacts(numba.carray(as_voidptr(ac), four, np.int32),
                              numba.carray(as_voidptr(aprev), four, np.int64),
                              numba.carray(as_voidptr(aoff), four, np.int64),
                              numba.carray(as_voidptr(afall), four, np.int64),
                              numba.carray(as_voidptr(arise), four, np.int64), n, min_off_steps)
    if acount == 0:
        return touched
    return count_changes(numba.carray(as_voidptr(acount), four, np.int32),
                          numba.carray(as_voidptr(apcount), four, np.int64))


def _scan_op(ctx, n):
    """:func:`_scan_at` as a cosim.native op: ctx = its seven addresses and min_off_steps."""
    c = numba.carray(as_voidptr(ctx), (8,), np.int64)
    return _scan_at(c[0], c[1], c[2], c[3], c[4], c[5], c[6], n, c[7])


def _nothing() -> None:
    """The contacts' getter when the master publishes them already."""


_nothing.native = lambda: ()


def wrap_2pi(x):
    """Wrap to [0, 2π) (Eq. 5's convention for phase differences)."""
    return np.mod(x, TWO_PI)


class LandingRecorder(Stopper):
    """One row per landing (the table ``events``), checked after every macro step.

    A landing is the controller's own event when it publishes landing counters (``landings_1..4``,
    as PhaseResetCPG does: each count is one phase reset, Eq. 7, which is what the paper plots). The
    counters are read after every macro step, and a landing is recorded on the step its counter
    moved: the step the controller reports it, whatever the stepping scheme and whatever the delay
    between the body and the controller (Gauss-Seidel, body first: the step the contact rose;
    Jacobi: one step later; a sensor-delay unit in between: later still). ``touchdown_step`` is the
    step of that limb's last rising contact flag (the body's touchdown, in the flag's own time).

    For a controller without counters a landing is a rising contact flag after at least
    ``min_off_s`` off the ground (default 20 ms, a fifth of T_sw), recorded on the step the flag
    rose, so swapped controllers are still recorded. Lift-off times always come from the contact
    flags. Each row holds the controller's phases after the step (so for the phase-resetting CPG
    the landed limb shows φ_AEP), the phase differences of Eq. 5 after this step's resets
    (``delta_13``) and just before them (``delta_13_before_reset``: each limb that landed on this
    step at its ``phi_land``; Fig. 5 reads Δ13 "at foot contact", which is either), the landing phase, per-landing
    body diagnostics, the previous stance interval (for footprint diagrams and duty factors), the
    current value of every swept quantity (the run's annotations) and the ``constant`` values of
    the run's fixed sweep coordinates.

    ``stop_when_settled`` ({n_strides, tol_rad, after_s, min_s}) ends the run, as a success, once Δ13 at the
    right hindlimb's landings has settled by the analysis rule (quadruped.analysis.convergence: the
    last n_strides landings after ``after_s`` within tol_rad of their circular mean), checked every
    0.1 s and not before ``min_s``: a run that lasts until its attractor is reached (``[study]
    until_settled``, ``settle_min_s``), its duration the cap.

    ``contacts`` names the four signals the controller's ``contact_i`` inputs receive ('unit.var';
    default the body's ``contact_i``): with a unit in between (a sensor delay), touchdowns and
    lift-offs are those of the signal the controller is sent.
    """

    def __init__(self, body: str = "body", controller: str = "controller", min_off_s: float = 0.02,
                 diagnostics: Sequence[str] = DIAGNOSTICS, constant: Mapping[str, float] | None = None,
                 contacts: Sequence[str] | None = None, stop_when_settled: Mapping[str, float] | None = None):
        self.body, self.controller = body, controller
        self.stop_rule = dict(stop_when_settled) if stop_when_settled else None
        self.period = SETTLE_CHECK_STEPS if self.stop_rule else 0
        self.min_off_s = float(min_off_s)
        self.diagnostics = list(diagnostics)
        self.constant = dict(constant or {})
        self.contacts = list(contacts) if contacts else [f"{body}.{c}" for c in CONTACTS]
        units = {c.split(".", 1)[0] for c in self.contacts}
        if len(self.contacts) != 4 or len(units) != 1:
            raise ValueError(f"contacts must name 4 outputs of one unit, got {self.contacts!r}")
        self._contact_unit = units.pop()
        self._contact_names = [c.split(".", 1)[1] for c in self.contacts]
        self.rows: list[dict] = []

    def on_start(self, view: RunView) -> None:
        self._view = view
        bvars, cvars = view.variables(self.body), view.variables(self.controller)
        pub = view.published(self._contact_unit, self._contact_names)
        if pub is not None:  # the master refreshes it every step already
            self._contact_get, self._contact = _nothing, pub
        else:
            self._contact_get, self._contact = view.getter(self._contact_unit, self._contact_names)
        self._counted = all(c in cvars for c in COUNTERS)
        if self._counted:
            self._count_get, self._count = view.getter(self.controller, COUNTERS)
            self._count_get()
            self._prev_count = self._count.astype(np.int64)  # landings before t = 0 are not events
        self._phase_get, self._phase = view.getter(self.controller, PHASES)
        self._has_land = all(n in cvars for n in LAND_PHASES)
        if self._has_land:
            self._land_get, self._land = view.getter(self.controller, LAND_PHASES)
        self._timing = None
        if "T_sw" in cvars and "T_st" in cvars:  # φ_AEP from the controller's current parameters
            self._timing = view.getter(self.controller, ["T_sw", "T_st"])
        self._diag_names = [d for d in self.diagnostics if d in bvars]
        self._diag_get, self._diag = view.getter(self.body, self._diag_names)
        self._prev = np.zeros(4, np.int64)
        self._off = np.full(4, 10**9, np.int64)  # the first touchdown of a swinging leg counts
        self._last_fall = np.full(4, -1, np.int64)
        self._last_rise = np.full(4, -1, np.int64)
        self._last_land = np.full(4, -1, np.int64)
        self._min_off = int(round(self.min_off_s / view.h))
        self._contact_get()
        self._prev[:] = self._contact != 0
        self._off[self._contact != 0] = 0

    def step_hook(self, view: RunView):
        contact, get, record = self._contact, self._contact_get, self._record
        assert contact.dtype == np.int32 and contact.flags.c_contiguous  # Boolean buffers (cosim.unit)
        scan = entry_point(_scan_at, "int64(intp, intp, intp, intp, intp, intp, intp, int64, int64)")
        bufs = (contact, self._prev, self._off, self._last_fall, self._last_rise)
        if self._counted:
            # The controller's counters are read after every step, whatever the scheme: a landing
            # is recorded on the step the controller reports it (under Gauss-Seidel the step its
            # contact rose; under Jacobi, where it sees each contact one step later, the next one).
            counts = self._count
            assert counts.dtype == np.int32 and counts.flags.c_contiguous  # Integer buffers
            cget = self._count_get
            args = tuple(b.ctypes.data for b in bufs) + (counts.ctypes.data, self._prev_count.ctypes.data)

            def hook():
                get()
                cget()
                mask = scan(*args, view.n, 0)
                if mask:
                    record(view, mask)
            return self._with_native(hook, view, (get, cget), args + (0,), bufs + (counts, self._prev_count))
        args = tuple(b.ctypes.data for b in bufs) + (0, 0)
        min_off = self._min_off

        def hook():
            get()
            mask = scan(*args, view.n, min_off)
            if mask:
                record(view, mask)
        return self._with_native(hook, view, (get,), args + (min_off,), bufs)

    def _with_native(self, hook, view: RunView, getters, scan_args, keep):
        """The hook with its compiled form (cosim.native): its getters, then the scan, whose landing
        mask (when not 0) the master hands to ``_record`` at the step the Python hook would."""
        def compiled():
            nats = [native.native_of(g) for g in getters]
            if any(n is None for n in nats):
                return None
            scan = native.NativeOp(native.cfunc_address(_scan_op), native.context(*scan_args),
                                   lambda mask: self._record(view, mask), keep)
            return tuple(op for n in nats for op in n) + (scan,)
        hook.native = compiled
        return hook

    def _aep(self) -> float:
        if self._timing is None:
            return float("nan")
        g, buf = self._timing
        g()
        return phi_aep(float(buf[0]), float(buf[1]))

    def _record(self, view: RunView, mask: int) -> None:
        self._phase_get()
        self._diag_get()
        if self._has_land:
            self._land_get()
        n, h = view.n, view.h
        for unit, names, buf in ((self.controller, PHASES, self._phase), (self.body, self._diag_names, self._diag)):
            k = first_nonfinite(buf)
            if k >= 0:  # a recorder never stores a non-finite value silently
                raise StepFailed(unit, "nan", f"output '{names[k]}' = {buf[k]!r} at t = {n * h:.4f} s "
                                              f"(recorded at a landing)")
        ph = self._phase
        sweep = {**self.constant, **view.annotations}
        aep = self._aep()
        # the phases just before this step's resets (Eq. 7): each limb that landed at its phi_land
        pre = [float(self._land[k]) if self._has_land and mask & (1 << k) else float(ph[k]) for k in range(4)]
        for i in range(4):
            if not mask & (1 << i):
                continue
            land_phase = float(self._land[i]) if self._has_land else float(ph[i])
            row = {"step": n, "t": n * h, "limb": i + 1,
                   "phase_1": float(ph[0]), "phase_2": float(ph[1]), "phase_3": float(ph[2]),
                   "phase_4": float(ph[3]),
                   "delta_12": float(wrap_2pi(ph[0] - ph[1])), "delta_13": float(wrap_2pi(ph[0] - ph[2])),
                   "delta_34": float(wrap_2pi(ph[2] - ph[3])),
                   "delta_12_before_reset": float(wrap_2pi(pre[0] - pre[1])),
                   "delta_13_before_reset": float(wrap_2pi(pre[0] - pre[2])),
                   "delta_34_before_reset": float(wrap_2pi(pre[2] - pre[3])),
                   "phi_land": land_phase,
                   "landing_phase_error": float((land_phase - aep + math.pi) % TWO_PI - math.pi),
                   "touchdown_step": int(self._last_rise[i]),
                   "t_prev_land": self._last_land[i] * h if self._last_land[i] >= 0 else float("nan"),
                   "t_prev_liftoff": self._last_fall[i] * h if self._last_fall[i] >= 0 else float("nan")}
            for k, name in enumerate(self._diag_names):
                row[name] = float(self._diag[k])
            row.update(sweep)
            self.rows.append(row)
            self._last_land[i] = n

    def check(self, view: RunView) -> StopRun | None:
        """With ``stop_when_settled``: a StopRun (a success) once Δ13 at RH landings has settled."""
        rule = self.stop_rule
        if rule is None:
            return None
        n, tol, after = int(rule["n_strides"]), float(rule["tol_rad"]), float(rule.get("after_s", 0.0))
        if view.time < float(rule.get("min_s", 0.0)) - 1e-9:
            return None
        col = "delta_13_before_reset" if rule.get("reading") == "before_reset" else "delta_13"
        d = [r[col] for r in self.rows if r["limb"] == 3 and r["t"] >= after]
        if len(d) < n:
            return None
        from .analysis import convergence
        c = convergence(d, n, tol)
        if not c.converged:
            return None
        return StopRun(f"settled: Δ13 = {c.value:.4f} rad (spread {c.spread:.4f}) over the last {n} right-hindlimb "
                       f"landings at t = {view.time:.3f} s", RunStatus.OK)

    def tables(self) -> dict:
        import pandas as pd
        return {"events": pd.DataFrame(self.rows)}


class FallDetector(Stopper):
    """Ends the run as failed if the front body's COM drops below ``min_height_m``."""

    def __init__(self, body: str = "body", min_height_m: float = 0.05, period: int = 100):
        self.body, self.min_height_m, self.period = body, float(min_height_m), int(period)

    def on_start(self, view: RunView) -> None:
        self._get, self._z = view.getter(self.body, ["x_3"])

    def check(self, view: RunView) -> StopRun | None:
        self._get()
        if not self._z[0] >= self.min_height_m:
            return StopRun(f"fall: body height {self._z[0]:.4f} m < {self.min_height_m} m at t = "
                           f"{view.time:.3f} s", RunStatus.FAILED)
        return None


class Odometry(Observer):
    """The distance the front body travelled (m) and its mean speed (m/s), as run columns."""

    def __init__(self, body: str = "body"):
        self.body = body
        self._x0 = self._x1 = float("nan")
        self._t = 0.0

    def on_start(self, view: RunView) -> None:
        self._x0 = view.get(self.body, "x_1")

    def on_end(self, view: RunView, result: RunResult) -> None:
        try:
            self._x1 = view.get(self.body, "x_1")
        except Exception:
            self._x1 = float("nan")
        self._t = result.sim_time_s

    def columns(self) -> dict:
        d = self._x1 - self._x0
        return {"distance_m": d, "mean_speed_m_s": d / self._t if self._t > 0 else float("nan")}


class MotionRecorder(Observer):
    """The body's motion for the animation (quadruped.animation): its 15 coordinates and four contact
    flags every ``every_steps`` steps (default 20: 2 ms at h = 0.1 ms, 50 frames per simulated
    second after thinning, 200 samples a stride). The table ``motion``: t, then the coordinates by
    the body's names (x_1 ... theta_4_2) and contact_1..4."""

    def __init__(self, body: str = "body", every_steps: int = 20):
        self.body = body
        self.period = int(every_steps)
        if self.period < 1:
            raise ValueError(f"every_steps must be >= 1, got {every_steps!r}")
        self._names, self._contact_names = list(MOTION_COORDINATES), list(CONTACTS)
        self._rows: list[np.ndarray] = []

    def on_start(self, view: RunView) -> None:
        variables = view.variables(self.body)
        missing = [n for n in self._names + self._contact_names if n not in variables]
        if missing:
            raise StepFailed(self.body, "setup", f"no variable {', '.join(repr(m) for m in missing)} to record the "
                                                 f"motion (record.motion needs the quadruped body's outputs)")
        self._qget, self._q = view.getter(self.body, self._names)
        self._cget, self._c = view.getter(self.body, self._contact_names)
        self.on_period(view)

    def on_period(self, view: RunView) -> None:
        self._qget()
        self._cget()
        k = first_nonfinite(self._q)
        if k >= 0:
            raise StepFailed(self.body, "nan", f"output '{self._names[k]}' = {self._q[k]!r} at t = "
                                               f"{view.time:.4f} s (recorded as motion)")
        row = np.empty(1 + len(self._names) + 4)
        row[0] = view.n * view.h
        row[1:1 + len(self._names)] = self._q
        row[1 + len(self._names):] = self._c
        self._rows.append(row)

    def tables(self) -> dict:
        import pandas as pd
        data = np.array(self._rows) if self._rows else np.zeros((0, 1 + len(self._names) + 4))
        df = pd.DataFrame(data, columns=["t"] + self._names + self._contact_names)
        for c in self._contact_names:
            df[c] = df[c].astype(np.int8)
        return {"motion": df}
