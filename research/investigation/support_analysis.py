"""Landing-phase error against the support state at touchdown (how many other limbs are in commanded
stance when a limb lands): tests the 'leading limb lands into a falling body' mechanism.

usage: python support_analysis.py NAME [NAME...]   (reads data/rmap_NAME_{events,ts}.parquet)
       -> data/support_analysis.csv (and the table printed)
"""
from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from qlib import data

T_MIN_S = 3.5  # after the stride ramp


def main(argv: list[str]) -> int:
    rows = []
    for name in argv:
        ev = pd.read_parquet(data(f"rmap_{name}_events.parquet"))
        ts = pd.read_parquet(data(f"rmap_{name}_ts.parquet")).dropna()
        t = ts.t.to_numpy()
        modes = np.stack([ts[f"controller.mode_{i}"].to_numpy() for i in range(1, 5)], 1)
        for _, r in ev[ev.t > T_MIN_S].iterrows():
            k = np.searchsorted(t, r.t) - 2          # sample just before the touchdown
            if k < 0:
                continue
            others = [j for j in range(4) if j != int(r.limb) - 1]
            n_st = int(sum(modes[k, j] == 0 for j in others))
            rows.append({"name": name, "fore": r.limb <= 2, "support_before": n_st, "lpe": r.landing_phase_error})
    df = pd.DataFrame(rows, columns=["name", "fore", "support_before", "lpe"])
    print(df.groupby(["name", "support_before", "fore"]).lpe.agg(["mean", "count"]).round(3).to_string())
    df.to_csv(data("support_analysis.csv"), index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
