"""Markdown table of f-ramp runs: the mean Δ13 (and its range where wider than 0.05 rad) at the RH
touchdowns near each f.

usage: python ramp_table.py NAME...      (reads data/ramp_NAME.csv; prints the table)
"""
from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from qlib import data

FS = (2.0, 2.2, 2.4, 2.6, 2.8, 2.9, 3.0, 3.2)


def main(argv: list[str]) -> int:
    print("| run | " + " | ".join(f"f = {f}" for f in FS) + " |")
    print("|---|" + "---|" * len(FS))
    for n in argv:
        d = pd.read_csv(data(f"ramp_{n}.csv"))
        d = d[d.t > 5]
        cells = []
        for f in FS:
            s = d[np.abs(d.f - f) < 0.05].delta_13
            c = f"{s.mean():.3f}" if len(s) else ""
            if len(s) and s.max() - s.min() > 0.05:
                c += f" ({s.min():.2f} to {s.max():.2f})"
            cells.append(c)
        print(f"| {n} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
