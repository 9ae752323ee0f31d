"""Overview figure: binned drift per stride against Δ13 for groups of settings.

usage: python fig_overview.py OUT.png NAME [NAME ...]
"""
from __future__ import annotations

import math
import sys

import matplotlib
import numpy as np
import pandas as pd

from qlib import data

matplotlib.use("Agg")


def main(argv: list[str]) -> int:
    import matplotlib.pyplot as plt
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    out, names = argv[0], argv[1:]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for n in names:
        try:
            p = pd.read_csv(data(f"rmap_{n}_pairs.csv"))
        except (FileNotFoundError, pd.errors.EmptyDataError):
            continue
        edges = np.arange(0, 2 * math.pi + 0.2, 0.2)
        p["b"] = np.digitize(p.d_n, edges)
        g = p.groupby("b").agg(d=("d_n", "mean"), drift=("drift", "mean"), n=("drift", "size"))
        ax.plot(g.d, g.drift, ".-", label=n)
    ax.axhline(0, color="k", lw=0.8)
    for x, lab in ((0.6, "pace"), (2.7, "walk"), (3.1, "trot")):
        ax.axvline(x, color="gray", ls=":", lw=0.8)
        ax.text(x, ax.get_ylim()[1] * 0.9, lab, fontsize=8)
    ax.set_xlabel("Δ13_n (rad)")
    ax.set_ylabel("Δ13_{n+1} − Δ13_n (rad/stride)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
