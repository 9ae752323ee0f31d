"""Self-contained HTML reports (PNG figures embedded, pandas tables) from an output folder."""
from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from . import analysis  # noqa: E402
from .results import ResultStore  # noqa: E402

LIMB_NAMES = {1: "RF (1)", 2: "LF (2)", 3: "RH (3)", 4: "LH (4)"}
LIMB_COLORS = {1: "tab:red", 2: "tab:red", 3: "tab:blue", 4: "tab:blue"}  # fore red, hind blue (Fig. 4)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def fig_delta13(events: pd.DataFrame, runs: pd.DataFrame):
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for rid, ev in events.groupby("run_id", sort=False):
        d = analysis.delta13_series(ev)
        lbl = rid[:8]
        r = runs[runs["run_id"] == rid]
        if len(r) and "initial_delta_13" in r and pd.notna(r["initial_delta_13"].iloc[0]):
            lbl += f" (Δ13₀={r['initial_delta_13'].iloc[0]:.2f})"
        ax.plot(d["t"], d["delta_13"], ".", ms=3, label=lbl)
    for name, val in (("trot", 3.1), ("walk", 2.7), ("pace", 0.6)):
        ax.axhline(val, color="0.7", lw=0.8, ls="--")
        ax.text(0, val, f" paper {name}", va="bottom", fontsize=7, color="0.4")
    ax.set(xlabel="t [s]", ylabel="Δ13 at RH landing [rad]", ylim=(0, 2 * math.pi))
    ax.legend(fontsize=7, loc="best")
    return fig


def fig_footprint(events: pd.DataFrame, t_end: float | None = None, window_s: float = 2.0, title: str = ""):
    iv = analysis.footprint_intervals(events)
    if t_end is None:
        t_end = float(iv["end"].max()) if len(iv) else window_s
    iv = iv[(iv["end"] >= t_end - window_s) & (iv["start"] <= t_end)]
    fig, ax = plt.subplots(figsize=(7, 1.8))
    for limb in (1, 2, 3, 4):
        s = iv[iv["limb"] == limb]
        ax.broken_barh(list(zip(s["start"], s["end"] - s["start"])), (4.6 - limb, 0.8),
                       color=LIMB_COLORS[limb])
    ax.set_yticks([4 - k for k in range(4)], [LIMB_NAMES[k] for k in (1, 2, 3, 4)])
    ax.set(xlabel="t [s]", xlim=(t_end - window_s, t_end), title=title)
    return fig


def fig_landing_bias(events: pd.DataFrame):
    fig, ax = plt.subplots(figsize=(7, 3))
    for limb in (1, 2, 3, 4):
        ev = events[events["limb"] == limb]
        ax.plot(ev["t"], ev["landing_phase_error"], ".", ms=2, color=LIMB_COLORS[limb],
                alpha=0.6 if limb in (1, 3) else 0.3, label=LIMB_NAMES[limb])
    ax.axhline(0, color="k", lw=0.6)
    ax.set(xlabel="t [s]", ylabel="φ_land − φ_AEP [rad]")
    ax.legend(fontsize=7, ncol=4)
    return fig


def tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """The report's tables as DataFrames (for use from Python)."""
    store = ResultStore(out_dir)
    runs = store.read("runs")
    events = store.read("events")
    out = {"runs": runs}
    if len(events):
        summ = analysis.gait_summary(events)
        if len(runs):
            keep = [c for c in ("run_id", "status", "reason", "initial_delta_13", "sim_time_s", "mean_speed_m_s")
                    if c in runs]
            summ = runs[keep].merge(summ, on="run_id", how="left")
        out["gait"] = summ
    return out


def write_report(out_dir: str | Path, path: str | Path | None = None) -> Path:
    out_dir = Path(out_dir)
    store = ResultStore(out_dir)
    runs = store.read("runs")
    if not len(runs):
        raise FileNotFoundError(f"{out_dir}: no completed runs (no parts/*/run.parquet)")
    events = store.read("events")
    man = json.loads((out_dir / "manifest.json").read_text()) if (out_dir / "manifest.json").is_file() else {}
    figs = []
    if len(events):
        figs.append(("Δ13 at each landing of the right hindlimb (cf. Figs. 5-7)", _png(fig_delta13(events, runs))))
        for rid, ev in events.groupby("run_id", sort=False):
            figs.append((f"Footprint diagram, last 2 s, run {rid[:8]} (cf. Figs. 4, 5b)", _png(fig_footprint(ev))))
            figs.append((f"Landing-phase bias φ_land − φ_AEP, run {rid[:8]}", _png(fig_landing_bias(ev))))
    tabs = tables(out_dir)
    parts = [f"<h1>{html.escape(man.get('study_file', str(out_dir)))}</h1>",
             f"<p>git {html.escape(str(man.get('git_commit', '?')))}; FMU {html.escape(str(man.get('fmu', {}).get('model_name', '?')))} "
             f"sha256 {html.escape(str(man.get('fmu', {}).get('sha256', '?'))[:16])}</p>"]
    for name, df in tabs.items():
        parts.append(f"<h2>{html.escape(name)}</h2>" + df.to_html(index=False, float_format=lambda x: f"{x:.4g}",
                                                                 border=0, classes="t"))
    for title, b64 in figs:
        parts.append(f"<h2>{html.escape(title)}</h2><img src='data:image/png;base64,{b64}'/>")
    doc = ("<!doctype html><html><head><meta charset='utf-8'><title>cosim report</title><style>"
           "body{font-family:sans-serif;max-width:60em;margin:auto}table.t{border-collapse:collapse;font-size:80%}"
           "table.t td,table.t th{padding:2px 6px;border-bottom:1px solid #ddd}</style></head><body>"
           + "\n".join(parts) + "</body></html>")
    path = Path(path) if path else out_dir / "report.html"
    path.write_text(doc)
    return path
