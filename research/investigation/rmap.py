"""Clamp-and-release return map of Δ13 for one setting (docs/calibration.md, section 2).

usage: python rmap.py NAME '{"body": {...}, "ctrl": {...}, "targets": [...], "duration": 32,
                            "hold": 0.6, "free": 2.0, "fmu": "path.fmu"}'
writes data/rmap_NAME_pairs.csv, data/rmap_NAME_events.parquet, data/rmap_NAME_ts.parquet,
data/rmap_NAME.json. A NAME ramp_* runs ramp.py's job, roll_* rollmode.py's (so that runner.sh
queues all three kinds).
"""
from __future__ import annotations

import json
import sys

import pandas as pd

from qlib import (FMU_BASE, HERE, ClampRelease, data, drift_at, fit_map, landing_diag, return_pairs, save,
                  simulate_obs, stance_contact_stats)

TARGETS = [3.1, 2.8, 2.5, 2.2, 1.8, 1.3, 0.8, 0.4, 3.4, 3.7]


def run(name: str, spec: dict) -> dict:
    targets = spec.get("targets", TARGETS)
    cr = ClampRelease(targets, K=spec.get("K_clamp", 15.0), hold=spec.get("hold", 0.6), free=spec.get("free", 2.0))
    dur = spec.get("duration", 32.0)
    fmu = HERE / spec["fmu"] if "fmu" in spec else FMU_BASE
    # the run starts from Δ13 = 3.1 whatever the targets (as every job of jobs.txt was run); the clamp then
    # holds the first target from t = 0
    st, reason, ev, ts, wall = simulate_obs(dur, [cr], spec.get("body"), spec.get("ctrl"), delta13=TARGETS[0],
                                            fmu=fmu)
    windows = cr.windows
    pairs = return_pairs(ev, windows) if len(ev) else pd.DataFrame()
    g, fps = fit_map(pairs, nbins=21)
    out = {"name": name, "spec": spec, "status": st, "reason": reason, "wall_s": wall,
           "fixed_points": fps,
           "drift": {str(x): drift_at(pairs, x) for x in (0.6, 2.4, 2.7, 3.1, 3.4)},
           "reached": {str(x): float(pairs[pairs.target == x].reached.iloc[0])
                       if len(pairs) and (pairs.target == x).any() else None for x in targets}}
    if len(ev):
        d = landing_diag(ev)
        # diagnostics in the clamped windows only (Δ13 held near the target)
        rows = []
        t_hold = [(w[1] - cr.hold, w[1], w[0]) for w in windows]
        for a, b, x in t_hold:
            s = d[(d.t > a) & (d.t <= b)]
            for fore in (True, False):
                q = s[s.fore == fore]
                rows.append({"target": x, "fore": fore, "lpe": q.landing_phase_error.mean(),
                             "hip_z": q.hip_own_z.mean(), "roll_abs": q.euler_1.abs().mean(),
                             "pitch": q.euler_2.mean(), "tw_abs": q.theta_w.abs().mean(), "n": len(q)})
        out["clamped_diag"] = rows
    if ts is not None:
        out["contact"] = stance_contact_stats(ts)
    pairs.to_csv(data(f"rmap_{name}_pairs.csv"), index=False)
    ev.to_parquet(data(f"rmap_{name}_events.parquet"))
    if ts is not None:
        ts.iloc[::5].to_parquet(data(f"rmap_{name}_ts.parquet"))
    save(out, data(f"rmap_{name}.json"))
    print(name, st, reason[:80], f"wall {wall:.0f}s")
    print(" fixed points:", [(round(f['fp'], 2), round(f['slope'], 2), f['stable']) for f in fps])
    print(" drift:", {k: (round(v[0], 3), v[1]) for k, v in out["drift"].items()})
    print(" reached:", {k: (round(v, 2) if v is not None else None) for k, v in out["reached"].items()})
    if "clamped_diag" in out:
        print(pd.DataFrame(out["clamped_diag"]).round(4).to_string())
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    name, spec = argv[0], (json.loads(argv[1]) if len(argv) > 1 else {})
    if name.startswith("ramp_"):       # f-ramp or β-ramp job (ramp.py)
        import ramp
        ramp.run(name[5:], spec)
        save({"name": name, "status": "roll", "reason": "", "drift": {}}, data(f"rmap_{name}.json"))
    elif name.startswith("roll_"):     # body-only roll-mode job (rollmode.py), queued through the same runner
        import rollmode
        rollmode.measure(name[5:], spec)
        save({"name": name, "status": "roll", "reason": "", "drift": {}}, data(f"rmap_{name}.json"))
    else:
        run(name, spec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
