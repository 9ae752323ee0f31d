"""Tables and figures from data/rmap_*.json / *_pairs.csv: one row per setting (fixed points, drift
per stride at the gaits' Δ13, fore/hind landing bias and hip heights in the clamped windows, contact
statistics) and each setting's return map and drift.

usage: python summarize.py [NAME ...]      -> data/summary.csv, figures/rmap_NAME.png
"""
from __future__ import annotations

import json
import math
import sys

import matplotlib
import numpy as np
import pandas as pd

from qlib import data, data_dir, figure, fit_map

matplotlib.use("Agg")


def names_in_data() -> list[str]:
    """Every setting with a data/rmap_NAME.json."""
    return sorted(p.name[len("rmap_"):-len(".json")] for p in data_dir().glob("rmap_*.json"))


def summary_row(n: str) -> tuple[dict | None, pd.DataFrame, pd.DataFrame, list]:
    """(row, pairs, binned drift, fixed points) of setting ``n``; row None for a roll/ramp job."""
    d = json.loads(data(f"rmap_{n}.json").read_text())
    if d.get("status") == "roll":
        return None, pd.DataFrame(), pd.DataFrame(), []
    try:
        p = pd.read_csv(data(f"rmap_{n}_pairs.csv"))
    except (FileNotFoundError, pd.errors.EmptyDataError):
        p = pd.DataFrame()
    g, fps = fit_map(p, nbins=21) if len(p) else (pd.DataFrame(), [])
    cd = pd.DataFrame(d.get("clamped_diag", []))
    r = {"name": n, "status": d["status"], "t_end_reason": d["reason"][:40],
         "fixed_points": "; ".join(f"{f['fp']:.2f} (slope {f['slope']:.2f}, "
                                   f"{'stable' if f['stable'] else 'unstable'})" for f in fps)}
    for x in ("0.6", "2.4", "2.7", "3.1", "3.4"):
        v = d["drift"][x]
        r[f"drift@{x}"] = round(v[0], 3) if v[0] == v[0] else None
        r[f"n@{x}"] = v[1]
    if len(cd):
        for x in (2.5, 2.8, 3.1):
            c = cd[np.isclose(cd.target, x)]
            if len(c) == 2 and c.n.min() > 0:
                f_, h_ = c[c.fore].iloc[0], c[~c.fore].iloc[0]
                r[f"lpe_fore-hind@{x}"] = round(f_.lpe - h_.lpe, 3)
                r[f"hipz_fore-hind_mm@{x}"] = round(1000 * (f_.hip_z - h_.hip_z), 2)
                r[f"twist_abs@{x}"] = round((f_.tw_abs + h_.tw_abs) / 2, 3)
    if "contact" in d:
        r["stance_in_contact"] = round(np.mean([v["stance_in_contact"] for v in d["contact"].values()]), 3)
        r["duty_contact"] = round(np.mean([v["duty_contact"] for v in d["contact"].values()]), 3)
    return r, p, g, fps


def map_figure(n: str, p: pd.DataFrame, g: pd.DataFrame, fps: list) -> None:
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(9, 4))
    ax[0].scatter(p.d_n, p.d_next, s=10, c=p.n, cmap="viridis")
    ax[0].plot([0, 2 * math.pi], [0, 2 * math.pi], "k--", lw=0.8)
    ax[0].set_xlabel("Δ13_n")
    ax[0].set_ylabel("Δ13_n+1")
    ax[0].set_title(n, fontsize=9)
    ax[1].scatter(p.d_n, p.drift, s=10, alpha=0.6)
    if len(g):
        ax[1].plot(g.d, g.drift, "r.-")
    ax[1].axhline(0, color="k", lw=0.8)
    for f in fps:
        ax[1].plot(f["fp"], 0, "o", mfc="k" if f["stable"] else "w", mec="k")
    ax[1].set_xlabel("Δ13_n")
    ax[1].set_ylabel("drift per stride (rad)")
    fig.tight_layout()
    fig.savefig(figure(f"rmap_{n}.png"), dpi=90)
    plt.close(fig)


def main(argv: list[str]) -> int:
    rows = []
    for n in argv or names_in_data():
        r, p, g, fps = summary_row(n)
        if r is None:
            continue
        rows.append(r)
        if len(p):
            map_figure(n, p, g, fps)
    df = pd.DataFrame(rows)
    df.to_csv(data("summary.csv"), index=False)
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 40)
    print(df.drop(columns=[c for c in df.columns if c.startswith("n@")]).to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
