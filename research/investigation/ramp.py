"""f-ramp (paper Fig. 5 protocol) or β-ramp (Fig. 6): clamp Δ13 at a start value through the stride
ramp, release at t_release, hold t_hold, change f (or β) linearly over t_ramp, hold t_end_hold, and
record Δ13 at every RH touchdown.

usage: python ramp.py NAME '{"body": {...}, "k0scale": c, "f0": 2.0, "f1": 3.2, "delta0": 3.1,
        "t_release": 5, "t_hold": 10, "t_ramp": 60, "t_end_hold": 10}'      -> data/ramp_NAME.csv / .json
       python ramp.py NAME '{"body": {...}, "k0scale": c, "f": 2.6, "b0": 0.745, "b1": 0.756, ...}'   (β)
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from cosim.master import Manipulator
from qlib import ClampRelease, data, save, simulate_obs
from quadruped.paper import stance_duration_values


class FRamp(Manipulator):
    def __init__(self, c, f0, f1, t0, t1, zeta0=1.0, period=100):
        self.c, self.f0, self.f1, self.t0, self.t1, self.z = c, f0, f1, t0, t1, zeta0
        self.period = period

    def on_start(self, view):
        self.on_period(view)

    def f_now(self, t):
        if t <= self.t0: return self.f0
        if t >= self.t1: return self.f1
        return self.f0 + (self.f1 - self.f0) * (t - self.t0) / (self.t1 - self.t0)

    def on_period(self, view):
        f = self.f_now(view.time)
        view.set_parameters("body", {"f": f * math.sqrt(self.c), "zeta0": self.z * math.sqrt(self.c)})


class BetaRamp(Manipulator):
    """Linear ramp of the duty factor beta (via T_st = beta T_sw / (1 - beta)) between t0 and t1."""
    def __init__(self, b0, b1, t0, t1, T_sw=0.1, period=100):
        self.b0, self.b1, self.t0, self.t1, self.T_sw, self.period = b0, b1, t0, t1, T_sw, period

    def on_start(self, view):
        self.on_period(view)

    def b_now(self, t):
        if t <= self.t0: return self.b0
        if t >= self.t1: return self.b1
        return self.b0 + (self.b1 - self.b0) * (t - self.t0) / (self.t1 - self.t0)

    def on_period(self, view):
        b = self.b_now(view.time)
        view.set_parameters("controller", stance_duration_values(b, self.T_sw))


def run_beta(name, spec):
    c = spec.get("k0scale", 1.0)
    t_rel = spec.get("t_release", 5.0)
    t0 = t_rel + spec.get("t_hold", 10.0)
    t1 = t0 + spec.get("t_ramp", 60.0)
    dur = t1 + spec.get("t_end_hold", 10.0)
    cr = ClampRelease([spec.get("delta0", 3.1)], K=15.0, hold=t_rel - 3.0, free=dur, t_ramp=3.0)
    br = BetaRamp(spec["b0"], spec["b1"], t0, t1)
    body = dict(spec.get("body", {}), f=spec["f"] * math.sqrt(c), zeta0=math.sqrt(c))
    st, reason, ev, ts, wall = simulate_obs(dur, [br, cr], body, spec.get("ctrl"), delta13=spec.get("delta0", 3.1),
                                            ts_names=None)
    e3 = ev[ev.limb == 3].copy()
    e3["beta"] = [br.b_now(t) for t in e3.t]
    e3[["t", "beta", "delta_13", "landing_phase_error", "theta_w", "euler_1", "euler_2"]].to_csv(data(f"ramp_{name}.csv"), index=False)
    save({"name": name, "spec": spec, "status": st, "reason": reason, "wall": wall}, data(f"ramp_{name}.json"))
    print(name, st, reason[:100])
    e = e3[e3.t > t_rel]
    for a in np.linspace(spec["b0"], spec["b1"], 12):
        s_ = e[np.abs(e.beta - a) < abs(spec["b1"] - spec["b0"]) / 22]
        if len(s_):
            print(f"  beta={a:.4f}: Δ13 mean {s_.delta_13.mean():.3f} (min {s_.delta_13.min():.2f}, max {s_.delta_13.max():.2f}, n={len(s_)})")


def run(name, spec):
    if "b0" in spec:
        return run_beta(name, spec)
    c = spec.get("k0scale", 1.0)
    f0, f1 = spec["f0"], spec["f1"]
    t_rel = spec.get("t_release", 5.0)
    t0 = t_rel + spec.get("t_hold", 10.0)
    t1 = t0 + spec.get("t_ramp", 60.0)
    dur = t1 + spec.get("t_end_hold", 10.0)
    cr = ClampRelease([spec.get("delta0", 3.1)], K=15.0, hold=t_rel - 3.0, free=dur, t_ramp=3.0)
    fr = FRamp(c, f0, f1, t0, t1)
    body = dict(spec.get("body", {}))
    st, reason, ev, ts, wall = simulate_obs(dur, [fr, cr], body, spec.get("ctrl"), delta13=spec.get("delta0", 3.1),
                                            ts_names=None)
    e3 = ev[ev.limb == 3].copy()
    e3["f"] = [fr.f_now(t) for t in e3.t]
    e3[["t", "f", "delta_13", "landing_phase_error", "theta_w", "euler_1", "euler_2"]].to_csv(data(f"ramp_{name}.csv"), index=False)
    save({"name": name, "spec": spec, "status": st, "reason": reason, "wall": wall}, data(f"ramp_{name}.json"))
    print(name, st, reason[:100])
    e = e3[e3.t > t_rel]
    for a in np.arange(f0, f1 + 1e-9 if f1 > f0 else f1 - 1e-9, 0.1 if f1 > f0 else -0.1):
        s = e[np.abs(e.f - a) < 0.05]
        if len(s):
            print(f"  f={a:.1f}: Δ13 mean {s.delta_13.mean():.3f} (min {s.delta_13.min():.2f}, max {s.delta_13.max():.2f}, n={len(s)})")


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().split("usage: ")[1].splitlines()[0], file=sys.stderr)
        return 2
    run(argv[0], json.loads(argv[1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
