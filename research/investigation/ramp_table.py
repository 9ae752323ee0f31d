"""Markdown table of ramp runs: mean Δ13 (range if > 0.05) at RH touchdowns near each f.
usage: python ramp_table.py NAME..."""
import sys
import numpy as np, pandas as pd
fs = (2.0, 2.2, 2.4, 2.6, 2.8, 2.9, 3.0, 3.2)
print("| run | " + " | ".join(f"f = {f}" for f in fs) + " |")
print("|---|" + "---|" * len(fs))
for n in sys.argv[1:]:
    d = pd.read_csv(f"data/ramp_{n}.csv"); d = d[d.t > 5]
    cells = []
    for f in fs:
        s = d[np.abs(d.f - f) < 0.05].delta_13
        c = f"{s.mean():.3f}"
        if s.max() - s.min() > 0.05:
            c += f" ({s.min():.2f} to {s.max():.2f})"
        cells.append(c)
    print(f"| {n} | " + " | ".join(cells) + " |")
