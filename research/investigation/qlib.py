"""Instruments for issue 7: closed-loop runs, clamp-and-release return maps, per-landing diagnostics.

Runs against the installed package (public APIs only: cosim.run.execute on a RunConfig of the
default quadruped system, manipulators for the clamps and ramps). The investigation was made with
the body defaults of its day (INVESTIGATION_BASE below, pinned here so that every job of jobs.txt
reproduces), before the calibrated defaults of docs/calibration.md were adopted. Everything is
deterministic. Importing this module runs nothing.

Outputs go to data/, figures/ and logs/ under this folder, or under $INVESTIGATION_OUT when set
(the smoke test, tests/test_research.py, writes there).
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.config import ObserverSpec, Record, RunConfig, ScheduleEvent, UnitSpec
from cosim.master import Manipulator
from cosim.run import execute
from quadruped.analysis import circ_diff as cdiff
from quadruped.paper import initial_phases
from quadruped.study import default_system

HERE = Path(__file__).resolve().parent
TWO_PI = 2 * math.pi
#: the body defaults when the investigation ran: stiff legs and the free-free kappa0 (kappa0 x c is
#: emulated with f -> f sqrt(c), zeta0 -> zeta0 sqrt(c), Eq. 8). Job specs override them.
INVESTIGATION_BASE = {"kappa0_mode": 0.0, "kappa_leg": 100.0, "sigma_leg": 0.3}
FMU_BASE = HERE.parents[1] / "fmus" / "PhaseResetCPG.fmu"  # built by `cosim fmu build`
H = 1e-4

TS_NAMES = (["body.x_1", "body.x_3", "body.euler_1", "body.euler_2", "body.theta_w", "body.dtheta_w"]
            + [f"body.contact_{i}" for i in range(1, 5)]
            + [f"body.grf_{i}_z" for i in range(1, 5)]
            + [f"body.hip_{i}_z" for i in range(1, 5)]
            + [f"body.tip_{i}_z" for i in range(1, 5)]
            + [f"controller.phase_{i}" for i in range(1, 5)]
            + [f"controller.mode_{i}" for i in range(1, 5)]
            + [f"controller.tip_ref_{i}_z" for i in range(1, 5)])


def out_dir() -> Path:
    """Where data/, figures/ and logs/ are: this folder, or $INVESTIGATION_OUT."""
    return Path(os.environ.get("INVESTIGATION_OUT") or HERE)


def data_dir() -> Path:
    """data/ (made on first use)."""
    d = out_dir() / "data"
    d.mkdir(parents=True, exist_ok=True)
    return d


def data(name: str) -> Path:
    """data/NAME."""
    return data_dir() / name


def figure(name: str) -> Path:
    """figures/NAME (the folder made on first use)."""
    d = out_dir() / "figures"
    d.mkdir(parents=True, exist_ok=True)
    return d / name


def wrap(x):
    return np.mod(x, TWO_PI)


def clamp_values(x: float, K: float) -> dict:
    """Controller parameters that hold Δ13 = Δ24 = x with gain K (Eq. 6); K = 0 releases."""
    return {"K_1_3": K, "K_3_1": K, "K_2_4": K, "K_4_2": K,
            "Delta_1_3": x, "Delta_3_1": -x, "Delta_2_4": x, "Delta_4_2": -x}


def simulate(duration: float, body: dict | None = None, ctrl: dict | None = None, delta13: float = 3.1,
             schedule: list | None = None, ts_every: int = 10, ts_names=TS_NAMES, fmu: Path = FMU_BASE,
             phase_1: float = math.pi, extra_obs=()):
    """One closed-loop run of the default quadruped system through the public run API (cosim.run);
    returns (status, reason, events DataFrame, timeseries DataFrame, wall s). ``schedule``: (step, unit,
    values) items; ``extra_obs``: observer objects (e.g. ClampRelease)."""
    body = {**INVESTIGATION_BASE, **(body or {})}
    c = {"T_sw": 0.1, "T_st": 0.3, "D": 0.056}
    c.update(initial_phases(delta13, phase_1))
    c.update(ctrl or {})
    sysd = default_system()
    cfg = RunConfig("investigation", 0, int(round(duration / H)), H, "gauss-seidel",
                    (UnitSpec("body", type="body_exudyn:BodyUnit", parameters=body),
                     UnitSpec("controller", fmu=str(fmu), parameters=c)),
                    tuple(sysd.connections), tuple(sysd.order),
                    tuple(ScheduleEvent(int(e[0]), e[1], dict(e[2])) for e in (schedule or [])), (),
                    Record(tuple(ts_names or ()), ts_every),
                    (ObserverSpec("quadruped.recorders:LandingRecorder", {"min_off_s": 0.02}),
                     ObserverSpec("quadruped.recorders:FallDetector")))
    t0 = time.perf_counter()
    out = execute(cfg, extra_observers=list(extra_obs))
    return out.row["status"], out.row["reason"], out.tables.get("events", pd.DataFrame()), \
        out.tables.get("timeseries"), time.perf_counter() - t0


# ---------------------------------------------------------------- clamp and release
def clamp_release_schedule(targets, t_ramp=3.0, hold=1.2, free=2.4, K=40.0):
    """Clamp from t = 0 at targets[0] through the stride ramp; then per target: clamp `hold` s,
    release for `free` s.  Returns (schedule, windows[(x, t_release, t_end)], duration)."""
    sched = [(0, "controller", clamp_values(targets[0], K))]
    windows = []
    t = t_ramp
    for k, x in enumerate(targets):
        if k > 0:
            sched.append((int(round(t / H)), "controller", clamp_values(x, K)))
        t += hold
        sched.append((int(round(t / H)), "controller", clamp_values(x, 0.0)))
        windows.append((x, t, t + free))
        t += free
    return sched, windows, t


def return_pairs(ev: pd.DataFrame, windows, limb: int = 3) -> pd.DataFrame:
    """(Δ13_n, Δ13_{n+1}) pairs at consecutive landings of `limb` inside each free window.
    n = 0 is the first landing after the release (the Δ13 actually reached)."""
    rows = []
    e3 = ev[ev.limb == limb].sort_values("t")
    for x, t0, t1 in windows:
        w = e3[(e3.t > t0) & (e3.t <= t1)]
        d = w.delta_13.to_numpy()
        for n in range(len(d) - 1):
            rows.append({"target": x, "n": n, "t": w.t.iloc[n], "d_n": d[n], "d_next": d[n + 1],
                         "drift": float(cdiff(d[n + 1], d[n])), "reached": d[0]})
    return pd.DataFrame(rows)


def fit_map(pairs: pd.DataFrame, lo=0.0, hi=TWO_PI, nbins=24):
    """Binned mean drift vs Δ13 and the zero crossings (fixed points) with local slopes of the map."""
    if pairs.empty:
        return pd.DataFrame(), []
    p = pairs.copy()
    edges = np.linspace(lo, hi, nbins + 1)
    p["bin"] = np.digitize(p.d_n, edges) - 1
    g = p.groupby("bin").agg(d=("d_n", "mean"), drift=("drift", "mean"), n=("drift", "size")).reset_index()
    g = g[g.n >= 1].sort_values("d")
    fps = []
    d, r = g.d.to_numpy(), g.drift.to_numpy()
    for k in range(len(d) - 1):
        if r[k] == 0 or r[k] * r[k + 1] < 0:
            if d[k + 1] - d[k] > 0.6:
                continue
            x = d[k] - r[k] * (d[k + 1] - d[k]) / (r[k + 1] - r[k])
            dslope = (r[k + 1] - r[k]) / (d[k + 1] - d[k])
            fps.append({"fp": float(x), "slope": float(1 + dslope), "stable": bool(abs(1 + dslope) < 1)})
    return g, fps


def drift_at(pairs: pd.DataFrame, x: float, half=0.12):
    """Mean drift per stride of pairs with Δ13_n within ±half of x (NaN if none)."""
    if pairs.empty:
        return float("nan"), 0
    s = pairs[np.abs(cdiff(pairs.d_n, x)) <= half]
    return (float(s.drift.mean()) if len(s) else float("nan")), int(len(s))


# ---------------------------------------------------------------- per-landing diagnostics
def landing_diag(ev: pd.DataFrame, t_min=3.5) -> pd.DataFrame:
    """Per landing: limb, Δ13, landing phase error, own hip height, roll, pitch, waist twist."""
    e = ev[ev.t >= t_min].copy()
    e["hip_own_z"] = [r[f"hip_{int(r.limb)}_z"] for _, r in e.iterrows()]
    e["fore"] = e.limb <= 2
    return e


def stance_contact_stats(ts: pd.DataFrame, t_min=3.5, dt=1e-3):
    """Duty factor from the body's contacts, fraction of commanded stance in contact, and the
    number of contact losses longer than 20 ms inside commanded stance, per limb."""
    t = ts[ts.t >= t_min]
    out = {}
    for i in range(1, 5):
        c = t[f"body.contact_{i}"].to_numpy() > 0.5
        st = t[f"controller.mode_{i}"].to_numpy() == 0
        # contact losses within stance lasting > 20 ms
        loss = st & ~c
        runs, k = [], 0
        for v in loss:
            if v:
                k += 1
            elif k:
                runs.append(k)
                k = 0
        nlong = sum(1 for r in runs if r * dt > 0.02)
        out[i] = {"duty_contact": float(c.mean()), "duty_cmd": float(st.mean()),
                  "stance_in_contact": float(c[st].mean()) if st.any() else float("nan"),
                  "losses_gt20ms": nlong}
    return out


def save(obj, path):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, default=float)


# ---------------------------------------------------------------- adaptive clamp and release

class ClampRelease(Manipulator):
    """Holds Δ13 = Δ24 near each target in turn with a gentle Eq.-6 clamp, then releases it.

    Per target: at the clamp start the desired Δ is set to the *current* Δ13 (Δ24) and moved to
    the target at `rate` rad/s (no phase jump, so the legs never jerk), held for `hold` s, then
    all fore-hind gains are set to 0 for `free` s.  The first phase runs from t = 0 through the
    stride ramp (`t_ramp`).  windows: (target, t_release, t_end)."""

    def __init__(self, targets, K=15.0, rate=1.0, hold=0.6, free=2.0, t_ramp=3.0, period=10):
        self.targets, self.K, self.rate, self.hold, self.free, self.t_ramp = list(targets), K, rate, hold, free, t_ramp
        self.period = period
        self.windows = []
        self.current = {}

    def on_start(self, view):
        self.view = view
        self._g, self._ph = view.getter("controller", [f"phase_{i}" for i in range(1, 5)])
        self.k = -1
        self._next_target(view, first=True)

    def _next_target(self, view, first=False):
        self.k += 1
        if self.k >= len(self.targets):
            self.state = "done"
            return
        self._g()
        x = self.targets[self.k]
        d13 = float(np.mod(self._ph[0] - self._ph[2], TWO_PI))
        if first:
            d13 = x
        # move along the shorter arc
        self.x0 = d13
        self.dx = float(cdiff(x, d13))
        self.t0 = view.time
        self.t_ramp_end = self.t0 + abs(self.dx) / self.rate
        self.t_hold_end = max(self.t_ramp_end, self.t_ramp if first else 0.0) + self.hold
        self.state = "clamp"

    def _set(self, x, K):
        self.view.set_parameters("controller", clamp_values(float(np.mod(x, TWO_PI)), K))

    def on_period(self, view):
        t = view.time
        if self.state == "clamp":
            frac = 1.0 if self.t_ramp_end <= self.t0 else min(1.0, (t - self.t0) / (self.t_ramp_end - self.t0))
            self._set(self.x0 + self.dx * frac, self.K)
            if t >= self.t_hold_end:
                self._set(self.targets[self.k], 0.0)
                self.state = "free"
                self.t_free_end = t + self.free
                self.windows.append((self.targets[self.k], t, self.t_free_end))
        elif self.state == "free" and t >= self.t_free_end:
            self._next_target(view)


def simulate_obs(duration, extra_obs, body=None, ctrl=None, delta13=3.1, ts_every=10, ts_names=TS_NAMES,
                 fmu=FMU_BASE, phase_1=math.pi):
    """simulate() with observer objects of its own (the clamp starts released)."""
    return simulate(duration, body, ctrl, delta13, [(0, "controller", clamp_values(0, 0))], ts_every, ts_names,
                    fmu, phase_1, extra_obs)
