"""Landing-phase error vs the support state at touchdown (how many other limbs are in commanded
stance when a limb lands).  Tests the 'leading limb lands into a falling body' mechanism.
usage: python support_analysis.py NAME [NAME...]  (uses data/rmap_NAME_{events,ts}.parquet)"""
import sys
import numpy as np, pandas as pd
rows = []
for name in sys.argv[1:]:
    ev = pd.read_parquet(f"data/rmap_{name}_events.parquet")
    ts = pd.read_parquet(f"data/rmap_{name}_ts.parquet").dropna()
    t = ts.t.to_numpy()
    modes = np.stack([ts[f"controller.mode_{i}"].to_numpy() for i in range(1, 5)], 1)
    ev = ev[ev.t > 3.5]
    for _, r in ev.iterrows():
        k = np.searchsorted(t, r.t) - 2          # sample just before the touchdown
        if k < 0: continue
        others = [j for j in range(4) if j != int(r.limb) - 1]
        n_st = int(sum(modes[k, j] == 0 for j in others))
        rows.append({"name": name, "fore": r.limb <= 2, "support_before": n_st, "lpe": r.landing_phase_error})
df = pd.DataFrame(rows)
g = df.groupby(["name", "support_before", "fore"]).lpe.agg(["mean", "count"]).round(3)
print(g.to_string())
df.to_csv("data/support_analysis.csv", index=False)
