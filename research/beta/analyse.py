"""What carries the β effect in our model (issue 14): the duty factor or the stride period?

Reads the results of research/beta/beta_mechanism.toml (a grid over T_sw and β at f = 2.6, from a
trot and a walk start) and prints, per run, the settled Δ13 with the support pattern measured from
the recorded contacts; then, per start, the least-squares fit

    Δ13 = a + b β + c T        (T = T_sw + T_st, the stride period)

over the runs that end in the walk/trot band, so that b is the effect of the duty factor at a fixed period (stance overlap and load transfer)
and c the effect of the period at a fixed duty factor (the frequency argument), and the share of
each in the change from β = 0.745 to 0.756 at T_sw = 0.1 s (the paper's Fig. 6 interval).

Usage: python research/beta/analyse.py RESULTS_DIR   (cosim run research/beta/beta_mechanism.toml --out DIR)
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.results import read_manifest
from quadruped.analysis import gait_summary
from quadruped.paper import WALK_TROT_BAND


def support_pattern(ts: pd.DataFrame, skip_s: float) -> dict[str, float]:
    """Shares of time with 2, 3 and 4 feet down, the ipsilateral (1 & 3) and diagonal (1 & 4) double
    stance, and the mean vertical force a stance foot carries, after ``skip_s``."""
    ts = ts[ts["t"] >= skip_s]
    c = ts[[f"body.contact_{i}" for i in range(1, 5)]].to_numpy(bool)
    n = c.sum(axis=1)
    f = ts[[f"body.grf_{i}_z" for i in range(1, 5)]].to_numpy()
    return {"two_feet": float((n == 2).mean()), "three_feet": float((n == 3).mean()),
            "four_feet": float((n == 4).mean()), "ipsi_13": float((c[:, 0] & c[:, 2]).mean()),
            "diag_14": float((c[:, 0] & c[:, 3]).mean()),
            "stance_force_N": float(f[c].mean()) if c.any() else float("nan"),
            "peak_force_N": float(f.max())}


def table(out: Path) -> pd.DataFrame:
    """One row per run: its T_sw, β, period and start, the settled Δ13 (the study's settling rule, its
    [analysis] skip_s, n_strides and tol_rad) and the support pattern."""
    runs = pd.read_parquet(out / "runs.parquet")
    a = read_manifest(out).get("analysis", {})
    skip_s, n_strides, tol = float(a.get("skip_s", 8.0)), int(a.get("n_strides", 10)), float(a.get("tol_rad", 0.05))
    rows = []
    for _, r in runs.iterrows():
        T_sw, T_st = float(r["controller.T_sw"]), float(r["controller.T_st"])
        row = {"T_sw": T_sw, "beta": round(T_st / (T_sw + T_st), 4), "T": T_sw + T_st,
               "start": float(r["initial_delta_13"]), "status": r["status"]}
        part = out / "parts" / r["run_id"]
        if r["status"] == "ok":
            ev = pd.read_parquet(part / "events.parquet")
            g = gait_summary(ev, n_strides=n_strides, tol=tol, skip_s=skip_s).iloc[0]
            row.update({"delta_13": g["delta_13"], "spread": g["spread"], "gait": g["gait"],
                        "duty_measured": g["duty_factor"]})
            row.update(support_pattern(pd.read_parquet(part / "timeseries.parquet"), skip_s))
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["start", "T_sw", "beta"]).reset_index(drop=True)


def fit(t: pd.DataFrame) -> pd.DataFrame:
    """The linear model over the runs that end in the walk/trot band (the branch the β-hysteresis
    concerns; pace, drift out of the band and falls are left out and counted)."""
    out = []
    ok = t[t["status"] == "ok"].dropna(subset=["delta_13"])
    band = ok[ok["delta_13"].between(*WALK_TROT_BAND)]
    for start, g in band.groupby("start"):
        A = np.c_[np.ones(len(g)), g["beta"], g["T"]]
        coef, res, *_ = np.linalg.lstsq(A, g["delta_13"].to_numpy(), rcond=None)
        resid = g["delta_13"].to_numpy() - A @ coef
        dof = max(1, len(g) - 3)
        cov = np.linalg.pinv(A.T @ A) * float(resid @ resid) / dof
        se = np.sqrt(np.diag(cov))
        d_beta, d_T = 0.756 - 0.745, 0.1 / (1 - 0.756) - 0.1 / (1 - 0.745)
        out.append({"start": start, "runs in band": len(g), "of": int((t["start"] == start).sum()), "b (rad per unit beta)": coef[1], "se b": se[1],
                    "c (rad/s)": coef[2], "se c": se[2], "rms residual (rad)": float(np.sqrt(np.mean(resid ** 2))),
                    "beta part of 0.745->0.756 (rad)": coef[1] * d_beta,
                    "period part of 0.745->0.756 (rad)": coef[2] * d_T})
    return pd.DataFrame(out)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    out = Path(argv[0])
    t = table(out)
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 30)
    print(t.round(4).to_string(index=False))
    print()
    print(fit(t).round(4).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
