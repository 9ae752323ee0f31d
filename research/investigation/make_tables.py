"""Markdown tables for docs/calibration.md from data/summary.csv and data/roll_*.json."""
import glob, json, math
import pandas as pd
s = pd.read_csv("data/summary.csv")
s = s[s.status != "roll"]
cols = ["name", "status", "fixed_points", "drift@0.6", "drift@2.4", "drift@2.7", "drift@3.1", "drift@3.4",
        "lpe_fore-hind@2.5", "hipz_fore-hind_mm@2.5", "twist_abs@2.5", "stance_in_contact", "duty_contact"]
cols = [c for c in cols if c in s.columns]
t = s[cols].copy()
t["status"] = [st if st == "ok" else "FELL" for st in t.status]
def fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"
    return str(v) if v == v else ""
print("| " + " | ".join(cols) + " |")
print("|" + "---|" * len(cols))
for _, r in t.iterrows():
    print("| " + " | ".join(fmt(r[c]) for c in cols) + " |")
print()
print("| setting | f | stand: twist 1/e time (ms) | diag support: twist at 50 ms (rad) | at 100 ms | lateral support: touchdown after (ms) |")
print("|---|---|---|---|---|---|")
for p in sorted(glob.glob("data/roll_*.json")):
    d = json.load(open(p))
    for f in (2.0, 2.6, 3.2):
        st, dg, la = d.get(f"stand_f{f}"), d.get(f"diag_f{f}"), d.get(f"lat_f{f}")
        if not st: continue
        lt = la["touch"].get("2", [float("nan")])[0] * 1000 if la and la["touch"] else float("nan")
        print(f"| {d['name']} | {f} | {1000*st['t_1e_s']:.0f} | {dg['theta_w_50ms']:.4f} | {dg['theta_w_100ms']:.4f} | {lt:.0f} |")
