"""Fine return-map analysis in the walk/trot band: drift per stride binned by 0.2 rad in [1.9, 3.7],
zero crossings (fixed points) with slope 1 + d(drift)/dΔ.

usage: python fine_map.py NAME...      -> data/fine_map.csv (and printed)
"""
from __future__ import annotations

import json
import sys

import pandas as pd

from qlib import data, fit_map


def main(argv: list[str]) -> int:
    rows = []
    for n in argv:
        try:
            p = pd.read_csv(data(f"rmap_{n}_pairs.csv"))
        except (FileNotFoundError, pd.errors.EmptyDataError):
            continue
        d = json.loads(data(f"rmap_{n}.json").read_text())
        g, fps = fit_map(p[(p.d_n > 1.9) & (p.d_n < 3.7)], lo=1.9, hi=3.7, nbins=9) if len(p) else (pd.DataFrame(), [])
        fp = "; ".join(f"{f['fp']:.2f}({'S' if f['stable'] else 'U'},{f['slope']:.2f})" for f in fps)
        prof = " ".join(f"{r.d:.2f}:{r.drift:+.3f}" for _, r in g.iterrows())
        rows.append({"name": n, "status": d["status"],
                     "t_end": d["reason"].split("at t=")[-1][:7] if d["status"] != "ok" else "",
                     "fixed_points(1.9-3.7)": fp, "binned drift (Δ13: drift)": prof})
    df = pd.DataFrame(rows, columns=["name", "status", "t_end", "fixed_points(1.9-3.7)", "binned drift (Δ13: drift)"])
    pd.set_option("display.width", 300)
    pd.set_option("display.max_colwidth", 200)
    print(df.to_string())
    df.to_csv(data("fine_map.csv"), index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
