"""Compare the gaits of study folders run with different controllers (docs/writing-a-controller.md).

    python examples/controllers/compare.py results/trot-quick tutorial/trot_py tutorial/trot_c

prints a Markdown table, one row per folder: the controller FMU, the landings per limb, the stride
period, the duty factor of the right hindlimb, and Δ13 settled over its last 8 RH landings
(circular mean and spread), with plain pandas on each folder's runs.parquet and events.parquet.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def summary(folder: Path) -> dict:
    runs = pd.read_parquet(folder / "runs.parquet")
    ev = pd.read_parquet(folder / "events.parquet")
    man = json.loads((folder / "manifest.json").read_text())
    fmu = next((u["fmu"] for u in man["runs"][0]["config"]["units"] if u["name"] == "controller"), "")
    rh = ev[ev["limb"] == 3]
    last = rh["delta_13"].to_numpy()[-8:]
    mean = math.atan2(np.sin(last).mean(), np.cos(last).mean()) % (2 * math.pi)
    spread = float(np.abs(np.angle(np.exp(1j * (last - mean)))).max())
    period = float(np.diff(rh["t"].to_numpy()[-9:]).mean())
    stance = (rh["t"] - rh["t_prev_land"]).to_numpy()[-8:]  # t_prev_land: this limb's previous landing
    lift = (rh["t_prev_liftoff"] - rh["t_prev_land"]).to_numpy()[-8:]  # stance = lift-off - landing
    duty = float(np.nanmean(lift / stance))
    return {"folder": str(folder), "controller": Path(fmu).name, "status": runs["status"].iloc[0],
            "landings (RF LF RH LH)": " ".join(str((ev["limb"] == i).sum()) for i in range(1, 5)),
            "stride period (s)": round(period, 4), "RH duty factor": round(duty, 3),
            "Δ13 settled (rad)": round(mean, 4), "spread (rad)": round(spread, 4)}


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    rows = [summary(Path(a)) for a in argv]
    cols = list(rows[0])
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
