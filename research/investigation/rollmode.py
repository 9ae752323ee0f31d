"""Body-only instruments for the waist/roll dynamics (no CPG).

(A) four-foot stance, initial waist twist theta_w0 = 0.03 rad: free response of theta_w ->
    damped frequency and decay (the on-ground roll/twist mode);
(B) two-foot support: at t = 0.2 s the targets of two legs are raised by 15 mm (tip up), the
    body then stands on the other two; we measure how fast the unsupported side falls:
    time until a raised tip touches the ground, and twist/roll at that instant.
    diagonal (trot-like: LF+RH raised) and lateral (pace-like: LF+LH raised).
usage: python rollmode.py NAME '{"body": {...}, "k0scale": c, "fs": [2.0, 2.6, 3.2]}'   -> data/roll_NAME.json
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from body_exudyn import BodyUnit
from qlib import INVESTIGATION_BASE, data, save

H = 1e-4
NAMES = [f"theta_ref_{i}_{j}" for i in (1, 2, 3, 4) for j in (1, 2)]


def ik(x, z, kd, l1=0.08, l2=0.08):
    c = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    q2 = kd * math.acos(max(-1, min(1, c)))
    return math.atan2(-x, -z) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2)), q2


def run(body, theta_w0=0.0, raise_limbs=(), t_end=0.6, depth=0.14, lift=0.015):
    u = BodyUnit("body", **body, theta_w0=theta_w0) if theta_w0 else BodyUnit("body", **body)
    u.initialize(H)
    kf, kh = u.p.knee_dir_fore, u.p.knee_dir_hind
    set_ref, ref = u.make_setter(NAMES)
    get, y = u.make_getter(["theta_w", "euler_1", "euler_2", "tip_1_z", "tip_2_z", "tip_3_z", "tip_4_z",
                            "hip_1_z", "hip_2_z", "hip_3_z", "hip_4_z", "x_3"])
    base = [ik(0.0, -depth, kf if i < 2 else kh) for i in range(4)]
    up = [ik(0.0, -(depth - lift), kf if i < 2 else kh) for i in range(4)]
    for i in range(4):
        ref[2 * i], ref[2 * i + 1] = base[i]
    set_ref()
    rec = []
    n = int(t_end / H)
    touched = {}
    for k in range(n):
        t = k * H
        if raise_limbs and abs(t - 0.2) < H / 2:
            for i in raise_limbs:
                ref[2 * (i - 1)], ref[2 * (i - 1) + 1] = up[i - 1]
            set_ref()
        try:
            u.step()
        except Exception as e:
            rec.append([t, *[np.nan] * 12])
            break
        get()
        rec.append([t + H, *y])
        if raise_limbs and t > 0.25:
            for i in raise_limbs:
                if i not in touched and y[2 + i] <= 0.0:
                    touched[i] = (t + H - 0.2, float(y[0]), float(y[1]))
    u.terminate()
    return np.array(rec), touched


def free_response(r):
    t, w = r[:, 0], r[:, 1]
    # zero crossings of theta_w (after t = 0.005)
    s = np.sign(w)
    zc = [t[k] for k in range(1, len(t)) if s[k] != s[k - 1] and t[k] > 0.005]
    peaks = np.abs(w)
    out = {"theta_w_max_abs_after_50ms": float(np.max(np.abs(w[t > 0.05]))),
           "theta_w_at_20ms": float(w[np.argmin(np.abs(t - 0.02))]),
           "theta_w_at_50ms": float(w[np.argmin(np.abs(t - 0.05))]),
           "zero_crossings": zc[:6]}
    if len(zc) >= 3:
        out["f_damped_hz"] = float(1 / (2 * np.mean(np.diff(zc[:5]))))
    # 1/e time of the envelope
    env = np.maximum.accumulate(np.abs(w)[::-1])[::-1]
    k = np.argmax(env < abs(w[0]) / math.e)
    out["t_1e_s"] = float(t[k]) if k > 0 else float("nan")
    return out


def measure(name, spec):
    """The job: both tests at each f of ``spec["fs"]``, into data/roll_NAME.json."""
    body = {**INVESTIGATION_BASE, **spec.get("body", {})}
    res = {"name": name, "spec": spec}
    c = spec.get("k0scale", 1.0)   # kappa0 -> c kappa0 == f -> f sqrt(c), zeta0 -> zeta0 sqrt(c) (Eq. 8)
    for f in spec.get("fs", [2.0, 2.6, 3.2]):
        b = dict(body, f=f * math.sqrt(c), zeta0=body.get("zeta0", 1.0) * math.sqrt(c))
        r, _ = run(b, theta_w0=0.03, t_end=0.4)
        res[f"stand_f{f}"] = free_response(r)
        for lab, limbs in (("diag", (2, 3)), ("lat", (2, 4))):
            r, touched = run(b, raise_limbs=limbs, t_end=0.5)
            k = np.searchsorted(r[:, 0], 0.25)
            res[f"{lab}_f{f}"] = {"touch": touched,
                                  "theta_w_50ms": float(r[k, 1]), "roll_50ms": float(r[k, 2]),
                                  "theta_w_100ms": float(r[np.searchsorted(r[:, 0], 0.3), 1])}
    save(res, data(f"roll_{name}.json"))
    for k, v in res.items():
        if k not in ("name", "spec"):
            print(k, json.dumps(v, default=float)[:300])


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().split("usage: ")[1].splitlines()[0], file=sys.stderr)
        return 2
    measure(argv[0], json.loads(argv[1]) if len(argv) > 1 else {})
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
