"""Fine return map near trot/walk for the fig7_* runs: drift binned by 0.06 rad in [2.7, 3.6],
trajectories per release, and a figure in the style of paper Fig. 7a.
usage: python fig7_analysis.py NAME...   -> figures/fig7_maps.png"""
import sys, math
import numpy as np, pandas as pd
import matplotlib; matplotlib.use("Agg")
import matplotlib.pyplot as plt
names = sys.argv[1:]
fig, axs = plt.subplots(1, len(names), figsize=(4 * len(names), 4), squeeze=False)
for ax, n in zip(axs[0], names):
    p = pd.read_csv(f"data/rmap_{n}_pairs.csv")
    edges = np.arange(2.7, 3.62, 0.06)
    p["b"] = np.digitize(p.d_n, edges)
    g = p[(p.d_n > 2.7) & (p.d_n < 3.6)].groupby("b").agg(d=("d_n", "mean"), drift=("drift", "mean"), n=("drift", "size"))
    print(n); print("  " + " ".join(f"{r.d:.2f}:{r.drift:+.3f}({int(r.n)})" for _, r in g.iterrows()))
    for x, w in p.groupby("target"):
        ax.plot(w.d_n, w.d_next, ".-", ms=4, lw=0.6)
    ax.plot([2.4, 3.7], [2.4, 3.7], "k--", lw=0.8)
    ax.set_xlim(2.4, 3.7); ax.set_ylim(2.4, 3.7)
    ax.set_title(n, fontsize=8); ax.set_xlabel("Δ13_n"); ax.set_ylabel("Δ13_n+1")
fig.tight_layout(); fig.savefig("figures/fig7_maps.png", dpi=90)
