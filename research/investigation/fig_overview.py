"""Overview figure: binned drift per stride vs Δ13 for groups of settings.
usage: python fig_overview.py OUT.png NAME [NAME ...]"""
import sys, math
import numpy as np, pandas as pd
import matplotlib; matplotlib.use("Agg")
import matplotlib.pyplot as plt
out, names = sys.argv[1], sys.argv[2:]
fig, ax = plt.subplots(figsize=(8, 4.5))
for n in names:
    try:
        p = pd.read_csv(f"data/rmap_{n}_pairs.csv")
    except Exception:
        continue
    edges = np.arange(0, 2 * math.pi + 0.2, 0.2)
    p["b"] = np.digitize(p.d_n, edges)
    g = p.groupby("b").agg(d=("d_n", "mean"), drift=("drift", "mean"), n=("drift", "size"))
    ax.plot(g.d, g.drift, ".-", label=n)
ax.axhline(0, color="k", lw=0.8)
for x, lab in ((0.6, "pace"), (2.7, "walk"), (3.1, "trot")):
    ax.axvline(x, color="gray", ls=":", lw=0.8); ax.text(x, ax.get_ylim()[1] * 0.9, lab, fontsize=8)
ax.set_xlabel("Δ13_n (rad)"); ax.set_ylabel("Δ13_{n+1} − Δ13_n (rad/stride)")
ax.legend(fontsize=7); fig.tight_layout(); fig.savefig(out, dpi=100)
