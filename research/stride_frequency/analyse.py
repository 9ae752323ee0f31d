"""The stride-frequency test of the paper's mechanism (issue 23): for each kappa0 convention and
stride scale s, the settled Δ13 of every ramp level, the transitions (quadruped.hysteresis's rule: a
jump that stays) and the measured stride frequency, from the results folders of the studies here.

    python research/stride_frequency/analyse.py DIR [DIR ...]     # each DIR: `cosim run kappa0_X.toml --out DIR`

Prints a Markdown table per folder (README.md holds the measured ones).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def summarise(folder: Path) -> str:
    from quadruped import analysis
    from quadruped.report import tables
    runs = pd.read_parquet(folder / "runs.parquet")
    t = tables(folder)
    lv = t["levels"].merge(runs[["run_id", "nested_value"]], on="run_id")
    tr = t.get("transitions", pd.DataFrame()).merge(runs[["run_id", "nested_value"]], on="run_id") \
        if len(t.get("transitions", [])) else pd.DataFrame(columns=["nested_value", "direction", "at", "jump"])
    ev = pd.read_parquet(folder / "events.parquet")
    st = analysis.stride_table(ev).merge(runs[["run_id", "nested_value"]], on="run_id")
    lines = [f"### {folder.name}", "", "| s | direction | from Δ13 | status | settled Δ13 at f = 2.0, 2.3, 2.6, 2.9, 3.2 "
             "| transitions (f, jump) | stride frequency (Hz) |", "|---|---|---|---|---|---|---|"]
    for _, r in runs.sort_values(["nested_value", "direction", "initial_delta_13"]).iterrows():
        g = lv[(lv["run_id"] == r["run_id"]) & ~lv["settle"]].set_index("value")
        pick = []
        for f in (2.0, 2.3, 2.6, 2.9, 3.2):
            row = g.loc[[v for v in g.index if abs(v - f) < 1e-6]]
            pick.append("—" if not len(row) else f"{row['delta_13'].iloc[0]:.2f}" + ("" if row["settled"].iloc[0] else "?"))
        trs = tr[tr["run_id"] == r["run_id"]] if "run_id" in tr else tr.iloc[0:0]
        trs = ", ".join(f"{a:.2f} ({j:+.2f})" for a, j in zip(trs["at"], trs["jump"])) or "none"
        sf = st.loc[st["run_id"] == r["run_id"], "stride_frequency_hz"].median()
        status = r["status"] if r["status"] == "ok" else r["reason"].split(" at t=")[0].split(":")[0] + \
            f" at {float(r['reason'].rsplit('t=', 1)[1].split()[0]):.0f} s" if "t=" in str(r["reason"]) else r["status"]
        lines.append(f"| {r['nested_value']:.1f} | {r['direction']} | {r['initial_delta_13']:.1f} | {status} | "
                     f"{' '.join(pick)} | {trs} | {sf:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    a = ap.parse_args(argv)
    for d in a.dirs:
        print(summarise(d))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
