"""Fill the tables TABLE2, TABLE3 and TABLE4 of docs/calibration.md from the data (re-runnable):
the summary of every stiff-leg setting (summarize.py), the fine maps of the soft-leg settings
(fine_map.py) and the body-only roll instruments (data/roll_*.json).

usage: python fill_doc.py [--doc PATH]      (default: ../../docs/calibration.md)
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import pandas as pd

import fine_map
import summarize
from qlib import HERE, data, data_dir

DOC = HERE.parents[1] / "docs" / "calibration.md"
COLS = ["fixed_points", "drift@0.6", "drift@2.4", "drift@2.7", "drift@3.1", "drift@3.4",
        "lpe_fore-hind@2.5", "hipz_fore-hind_mm@2.5", "twist_abs@2.5", "stance_in_contact", "duty_contact"]
HEADER = ["setting", "walked 32 s?", "fixed points (slope)", "drift 0.6", "drift 2.4", "drift 2.7", "drift 3.1",
          "drift 3.4", "lpe f−h @2.5", "hip f−h @2.5 (mm)", "twist @2.5", "stance in contact", "duty"]


def soft(n: str) -> bool:
    """The soft-leg settings (their fine maps are TABLE3)."""
    return n.startswith("scan_") or any(k in n for k in ("kleg10", "kleg7", "kleg8", "kleg12", "kleg15", "kleg20"))


def fmt(v, nd=3) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.{nd}f}"
    return "" if v is None or v != v else str(v)


def table2(s: pd.DataFrame) -> list[str]:
    t2 = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for _, r in s.iterrows():
        if soft(r["name"]) or r["name"].startswith(("scan_", "roll_", "ramp_")):
            continue
        st = "yes"
        if r.status != "ok":
            d = json.loads(data(f"rmap_{r['name']}.json").read_text())
            st = "**fell** at t = " + d["reason"].split("at t=")[-1][:5] + " s"
        t2.append("| " + " | ".join([r["name"], st] + [fmt(r.get(c), 2 if "mm" in c else 3) for c in COLS]) + " |")
    return t2


def table3(fm: pd.DataFrame) -> list[str]:
    t3 = ["| setting | status | fixed points in 1.9–3.7 (S stable / U unstable, slope) | binned drift Δ13: drift "
          "per stride |", "|---|---|---|---|"]
    for _, r in fm.iterrows():
        st = "ok" if r.status == "ok" else f"fell at t = {r.t_end} s"
        t3.append(f"| {r['name']} | {st} | {fmt(r['fixed_points(1.9-3.7)'])} | {fmt(r['binned drift (Δ13: drift)'])} |")
    return t3


def table4() -> list[str]:
    t4 = ["| setting | f | stand: twist 1/e time (ms) | diagonal support: twist at 50 ms (rad) | at 100 ms | "
          "lateral support: touchdown after (ms) |", "|---|---|---|---|---|---|"]
    for p in sorted(data_dir().glob("roll_*.json")):
        d = json.loads(p.read_text())
        for f in (2.0, 2.6, 3.2):
            st, dg, la = d.get(f"stand_f{f}"), d.get(f"diag_f{f}"), d.get(f"lat_f{f}")
            if not st:
                continue
            lt = la["touch"].get("2", [float("nan")])[0] * 1000 if la and la["touch"] else float("nan")
            t4.append(f"| {d['name']} | {f} | {1000 * st['t_1e_s']:.0f} | {dg['theta_w_50ms']:.4f} | "
                      f"{dg['theta_w_100ms']:.4f} | {lt:.0f} |")
    return t4


def fill(doc: str, tables: dict[str, list[str]]) -> str:
    """``doc`` with each <!-- KEY --> ... <!-- /KEY --> block (or a bare KEY line) replaced by its table."""
    for key, tab in tables.items():
        block = f"<!-- {key} -->\n" + "\n".join(tab) + f"\n<!-- /{key} -->"
        if f"<!-- {key} -->" in doc:
            doc = re.sub(f"<!-- {key} -->.*?<!-- /{key} -->", lambda m: block, doc, flags=re.S)
        else:
            doc = doc.replace(f"\n{key}\n", "\n" + block + "\n")
    return doc


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python fill_doc.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--doc", type=Path, default=DOC, help="the Markdown file whose tables are filled")
    a = ap.parse_args(argv)
    summarize.main([])
    s = pd.read_csv(data("summary.csv"))
    fine_map.main([n for n in s["name"] if soft(n)])
    fm = pd.read_csv(data("fine_map.csv"))
    tables = {"TABLE2": table2(s), "TABLE3": table3(fm), "TABLE4": table4()}
    a.doc.write_text(fill(a.doc.read_text(), tables))
    print(a.doc, *(f"{k}: {len(v) - 2} rows" for k, v in tables.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
