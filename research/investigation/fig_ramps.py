"""Figure: Δ13 at RH touchdown against the ramped parameter (f or beta), up and down (paper Figs. 5, 6).

usage: python fig_ramps.py OUT.png NAME_UP NAME_DOWN [f|beta]      (reads data/ramp_NAME.csv)
"""
from __future__ import annotations

import sys

import matplotlib
import pandas as pd

from qlib import data

matplotlib.use("Agg")


def main(argv: list[str]) -> int:
    import matplotlib.pyplot as plt
    if len(argv) < 3:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    out, up, down = argv[:3]
    x = argv[3] if len(argv) > 3 else "f"
    fig, ax = plt.subplots(figsize=(6, 4))
    for n, c, lab in ((up, "tab:red", "increasing"), (down, "tab:blue", "decreasing")):
        d = pd.read_csv(data(f"ramp_{n}.csv"))
        d = d[d.t > 5]
        ax.plot(d[x], d.delta_13, ".", ms=3, color=c, label=lab)
    ax.set_xlabel(x)
    ax.set_ylabel("Δ13 at RH touchdown (rad)")
    ax.legend()
    ax.set_title(f"{up} / {down}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
