"""Fine return map near trot/walk for the fig7_* runs: drift binned by 0.06 rad in [2.7, 3.6],
trajectories per release, and a figure in the style of paper Fig. 7a.

usage: python fig7_analysis.py NAME...      -> figures/fig7_maps.png (and the binned drift printed)
"""
from __future__ import annotations

import sys

import matplotlib
import numpy as np
import pandas as pd

from qlib import data, figure

matplotlib.use("Agg")


def main(argv: list[str]) -> int:
    import matplotlib.pyplot as plt
    if not argv:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    fig, axs = plt.subplots(1, len(argv), figsize=(4 * len(argv), 4), squeeze=False)
    for ax, n in zip(axs[0], argv):
        p = pd.read_csv(data(f"rmap_{n}_pairs.csv"))
        edges = np.arange(2.7, 3.62, 0.06)
        p["b"] = np.digitize(p.d_n, edges)
        g = p[(p.d_n > 2.7) & (p.d_n < 3.6)].groupby("b").agg(d=("d_n", "mean"), drift=("drift", "mean"),
                                                                n=("drift", "size"))
        print(n)
        print("  " + " ".join(f"{r.d:.2f}:{r.drift:+.3f}({int(r.n)})" for _, r in g.iterrows()))
        for _, w in p.groupby("target"):
            ax.plot(w.d_n, w.d_next, ".-", ms=4, lw=0.6)
        ax.plot([2.4, 3.7], [2.4, 3.7], "k--", lw=0.8)
        ax.set_xlim(2.4, 3.7)
        ax.set_ylim(2.4, 3.7)
        ax.set_title(n, fontsize=8)
        ax.set_xlabel("Δ13_n")
        ax.set_ylabel("Δ13_n+1")
    fig.tight_layout()
    fig.savefig(figure("fig7_maps.png"), dpi=90)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
