"""Figure: Δ13 at RH touchdown vs the ramped parameter (f or beta), up and down (paper Figs. 5, 6).
usage: python fig_ramps.py OUT.png NAME_UP NAME_DOWN [x-column f|beta]"""
import sys
import pandas as pd
import matplotlib; matplotlib.use("Agg")
import matplotlib.pyplot as plt
out, up, down = sys.argv[1:4]
x = sys.argv[4] if len(sys.argv) > 4 else "f"
fig, ax = plt.subplots(figsize=(6, 4))
for n, c, lab in ((up, "tab:red", "increasing"), (down, "tab:blue", "decreasing")):
    d = pd.read_csv(f"data/ramp_{n}.csv")
    d = d[d.t > 5]
    ax.plot(d[x], d.delta_13, ".", ms=3, color=c, label=lab)
ax.set_xlabel(x); ax.set_ylabel("Δ13 at RH touchdown (rad)"); ax.legend(); ax.set_title(f"{up} / {down}", fontsize=8)
fig.tight_layout(); fig.savefig(out, dpi=100)
