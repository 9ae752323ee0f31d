"""Fine return-map analysis in the walk/trot band: drift per stride binned by 0.1 rad in [2.0, 3.6],
zero crossings (fixed points) with slope 1 + d(drift)/dΔ.  usage: python fine_map.py NAME..."""
import sys, json
import numpy as np, pandas as pd
sys.path.insert(0, ".")
from qlib import fit_map
rows = []
for n in sys.argv[1:]:
    try:
        p = pd.read_csv(f"data/rmap_{n}_pairs.csv")
    except Exception:
        continue
    d = json.load(open(f"data/rmap_{n}.json"))
    g, fps = fit_map(p[(p.d_n > 1.9) & (p.d_n < 3.7)], lo=1.9, hi=3.7, nbins=9)
    fp = "; ".join(f"{f['fp']:.2f}({'S' if f['stable'] else 'U'},{f['slope']:.2f})" for f in fps)
    prof = " ".join(f"{r.d:.2f}:{r.drift:+.3f}" for _, r in g.iterrows())
    rows.append({"name": n, "status": d["status"], "t_end": d["reason"].split("at t=")[-1][:7] if d["status"] != "ok" else "", "fixed_points(1.9-3.7)": fp, "binned drift (Δ13: drift)": prof})
df = pd.DataFrame(rows)
pd.set_option("display.width", 300); pd.set_option("display.max_colwidth", 200)
print(df.to_string())
df.to_csv("data/fine_map.csv", index=False)
