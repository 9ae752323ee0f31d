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

from cosim.results import ResultStore  # noqa: E402

from . import analysis, hysteresis  # noqa: E402
from .paper import GAIT_DELTA_13, WALK_TROT_BAND, REFERENCE as PAPER  # noqa: E402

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
    for name, val in GAIT_DELTA_13.items():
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


def incomplete_runs(out_dir: str | Path) -> dict[str, str]:
    """The manifest's runs that have parts on disk but are not complete (a deleted or damaged part)."""
    store = ResultStore(out_dir)
    return store.incomplete(store.run_ids())


def _manifest(out_dir: Path) -> dict:
    p = Path(out_dir) / "manifest.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def _analysis_option(man: dict, key: str, default: float) -> float:
    """An [analysis] option of the study (recorded in the manifest), e.g. the map's bandwidth."""
    return float(man.get("analysis", {}).get(key, default))


def _levels_by_run(man: dict) -> dict[str, list[dict]]:
    return {r["run_id"]: r["config"]["info"]["levels"] for r in man.get("runs", [])
            if r["config"].get("info", {}).get("levels")}


def _step_size(man: dict) -> float:
    runs = man.get("runs", [])
    return runs[0]["config"]["step_size_s"] if runs else 1e-4


def _fmt_range(vals) -> str:
    vals = sorted(v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v)))
    return f"{vals[0]:.3g}–{vals[-1]:.3g}" if vals else "not observed"


def study_tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """Levels, transitions, return-map fixed points and the paper-vs-ours table, as DataFrames."""
    out_dir = Path(out_dir)
    store = ResultStore(out_dir)
    runs, events = store.read("runs"), store.read("events")
    man = _manifest(out_dir)
    out: dict[str, pd.DataFrame] = {}
    if not len(events) or not len(runs):
        return out
    lv_by_run = _levels_by_run(man)
    levels = hysteresis.level_table(events, runs, lv_by_run, _step_size(man)) if lv_by_run else pd.DataFrame()
    if len(levels):
        out["levels"] = levels
        out["transitions"] = hysteresis.detect_transitions(levels)
    params = [c[len("sweep."):] for c in runs.columns if c.startswith("sweep.")]
    if "clamp_target_delta_13" in runs and runs["release_t"].notna().any() and params:
        param = params[0]
        pairs = hysteresis.return_map_pairs(events, runs, param)
        out["return_map_pairs"] = pairs
        out["fixed_points"] = hysteresis.fixed_point_table(pairs, _analysis_option(man, "bandwidth_rad", 0.15))
    out["paper_vs_ours"] = paper_vs_ours(runs, out)
    return out


def paper_vs_ours(runs: pd.DataFrame, t: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Measured values next to the paper's, from whatever this study's data can support."""
    sweep = next((p for p in runs.get("sweep_parameter", pd.Series(dtype=str)).unique() if p), "")
    if not sweep:
        sweep = next((c[len("sweep."):] for c in runs.columns if c.startswith("sweep.")), "")
    ours: dict[str, str] = {}
    levels = t.get("levels", pd.DataFrame())
    fps = t.get("fixed_points", pd.DataFrame())
    for gait in ("trot", "walk", "pace"):
        vals = []
        if len(levels):
            vals += levels[(levels["settled"]) & (levels["gait"] == gait)]["delta_13"].tolist()
        if len(fps):
            vals += fps[(fps["stable"]) & (fps["gait"] == gait)]["delta_13"].tolist()
        ours[f"{gait.capitalize()} Δ13"] = (f"{analysis.circ_mean(vals):.2f} rad (n = {len(vals)})" if vals
                                            else "not observed")
    tr = t.get("transitions", pd.DataFrame())
    if sweep == "body.f" and "transitions" in t:
        # The paper's trot (3.1) lies above its walk (2.7): trot -> walk is a fall of Δ13 between
        # branches near π, walk -> trot a rise; pace-region jumps are not walk/trot transitions.
        near = (tr["delta_before"].between(*WALK_TROT_BAND)) & (tr["delta_after"].between(*WALK_TROT_BAND)) if len(tr) else []
        up = tr[near & (tr["direction"] == "up") & (tr["sense"] == "falls")] if len(tr) else tr
        dn = tr[near & (tr["direction"] == "down") & (tr["sense"] == "rises")] if len(tr) else tr

        def desc(x):
            return (f"f ≈ {x['at'].mean():.2f} (Δ13 {x['delta_before'].mean():.2f} → {x['delta_after'].mean():.2f}, "
                    f"{len(x)} run(s))") if len(x) else "not observed"
        ours["Trot → walk as f increases"] = desc(up)
        ours["Walk → trot as f decreases"] = desc(dn)
        br = hysteresis.branch_values(levels, pd.concat([up, dn]))
        for gait, key in (("Trot", "upper"), ("Walk", "lower")):
            if br[key]:
                ours[f"{gait} Δ13"] = (f"{analysis.circ_mean(br[key]):.2f} rad ({min(br[key]):.2f}–"
                                       f"{max(br[key]):.2f}; the {key} branch of the f hysteresis)")
    if sweep == "controller.beta" and "transitions" in t:
        ours["Hysteresis in β at f = 2.6"] = "; ".join(
            f"{r.direction}: {r.gait_before}→{r.gait_after} at β ≈ {r.at:.4f}" for r in tr.itertuples()) \
            or "no transition"
    if len(fps):
        for gait in ("trot", "walk"):
            ours[f"{gait.capitalize()} stable"] = "f " + _fmt_range(fps[(fps["stable"]) & (fps["gait"] == gait)]
                                                                    ["value"].tolist())
    if len(levels) and sweep == "body.f":
        pace = levels[(levels["gait"] == "pace") & levels["settled"]]
        if len(pace):
            ours["Pace"] = (f"Δ13 {pace['delta_13'].min():.2f}–{pace['delta_13'].max():.2f} rad over f "
                            f"{_fmt_range(pace['value'].tolist())}")
    rows = [{"quantity": q, "paper": v, "ours": ours.get(q, "— (not measured by this study)")} for q, v in PAPER]
    return pd.DataFrame(rows)


def fig_hysteresis(events: pd.DataFrame, runs: pd.DataFrame, param: str, levels: pd.DataFrame):
    """Δ13 at RH landings against the swept parameter, by direction, with arrows (Figs. 5a, 6):
    the full circle on the left, the walk/trot band (2.3-3.6 rad) enlarged on the right."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1, 1.3]})
    colors = {"up": "tab:orange", "down": "tab:purple"}
    ev = events[(events["limb"] == 3)]
    for ax, ylim in zip(axes, ((0, 2 * math.pi), WALK_TROT_BAND)):
        if param in ev:
            for rid, e in ev.groupby("run_id", sort=False):
                r = runs[runs["run_id"] == rid].iloc[0]
                ax.plot(e[param], e["delta_13"], ".", ms=2, alpha=0.3, color=colors.get(r.get("direction"), "0.5"))
        if len(levels):
            for (rid, direction), lv in levels[~levels["settle"]].groupby(["run_id", "direction"], sort=False):
                lv = lv.sort_values("level")
                c = colors.get(direction, "0.3")
                ax.plot(lv["value"], lv["delta_13"], "-", color=c, lw=1)
                x, y = lv["value"].to_numpy(), lv["delta_13"].to_numpy()
                for k in range(0, len(x) - 1, max(1, len(x) // 4)):
                    ax.annotate("", xy=(x[k + 1], y[k + 1]), xytext=(x[k], y[k]),
                                arrowprops=dict(arrowstyle="->", color=c, lw=1.2))
        for name, val in GAIT_DELTA_13.items():
            if ylim[0] <= val <= ylim[1]:
                ax.axhline(val, color="0.75", lw=0.7, ls="--")
                ax.text(ax.get_xlim()[0], val, f" paper {name}", va="bottom", fontsize=7, color="0.4")
        ax.set(xlabel=param, ylabel="Δ13 at RH landing [rad]", ylim=ylim)
    for d, c in colors.items():
        axes[1].plot([], [], "-", color=c, label=f"{param} {d} (level means)")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_return_maps(pairs: pd.DataFrame, fps: pd.DataFrame, param: str):
    """Δ13_{n+1} against Δ13_n per swept value, fixed points filled (stable) or open (Fig. 7a)."""
    values = sorted(pairs["value"].dropna().unique())
    n = max(1, len(values))
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.1 * rows), squeeze=False)
    for k, v in enumerate(values):
        ax = axes[k // cols][k % cols]
        p = pairs[pairs["value"] == v]
        ax.plot(p["x"], p["y"], ".", ms=3, alpha=0.6)
        ax.plot([0, 2 * math.pi], [0, 2 * math.pi], "k-", lw=0.6)
        f = fps[fps["value"] == v] if len(fps) else fps
        for r in f.itertuples():
            ax.plot(r.delta_13, r.delta_13, "o", ms=7, mfc="k" if r.stable else "w", mec="k")
        ax.set(title=f"{param} = {v:g}", xlim=(0, 2 * math.pi), ylim=(0, 2 * math.pi), xlabel="Δ13_n",
               ylabel="Δ13_n+1")
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.tight_layout()
    return fig


def fig_bifurcation(fps: pd.DataFrame, param: str):
    """Stable (filled) and unstable (open) fixed points against the swept parameter (Fig. 7b)."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for stable, m in ((True, "k"), (False, "w")):
        f = fps[fps["stable"] == stable]
        ax.plot(f["value"], f["delta_13"], "o", mfc=m, mec="k", label="stable" if stable else "unstable")
    ax.set(xlabel=param, ylabel="fixed point Δ13* [rad]", ylim=(0, 2 * math.pi))
    ax.legend(fontsize=8)
    return fig


def fig_bias_vs_delta(events: pd.DataFrame):
    """Landing-phase bias per limb against Δ13: what pulls the gait (fore vs hind)."""
    fig, ax = plt.subplots(figsize=(7, 3.4))
    for limb in (1, 2, 3, 4):
        e = events[events["limb"] == limb]
        ax.plot(e["delta_13"], e["landing_phase_error"], ".", ms=2, alpha=0.4, color=LIMB_COLORS[limb],
                label=LIMB_NAMES[limb])
    ax.axhline(0, color="k", lw=0.6)
    ax.set(xlabel="Δ13 at the landing [rad]", ylabel="φ_land − φ_AEP [rad]", xlim=(0, 2 * math.pi))
    ax.legend(fontsize=7, ncol=4)
    return fig


def tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """The report's tables as DataFrames (for use from Python)."""
    store = ResultStore(out_dir)
    runs = store.read("runs")
    events = store.read("events")
    out = {"runs": runs}
    if len(events):
        man = _manifest(out_dir)
        summ = analysis.gait_summary(events, n_strides=int(_analysis_option(man, "n_strides", 10)),
                                     tol=_analysis_option(man, "tol_rad", 0.05),
                                     skip_s=_analysis_option(man, "skip_s", 0.0))
        if len(runs):
            keep = [c for c in ("run_id", "status", "reason", "initial_delta_13", "sim_time_s", "mean_speed_m_s")
                    if c in runs]
            summ = runs[keep].merge(summ, on="run_id", how="left")
        out["gait"] = summ
    out.update({k: v for k, v in study_tables(out_dir).items() if k != "return_map_pairs"})
    return out


def write_report(out_dir: str | Path, path: str | Path | None = None) -> Path:
    out_dir = Path(out_dir)
    store = ResultStore(out_dir)
    runs = store.read("runs")
    if not len(runs):
        raise FileNotFoundError(f"{out_dir}: no completed runs (no parts/*/run.parquet)")
    events = store.read("events")
    man = _manifest(out_dir)
    st = study_tables(out_dir)
    figs = []
    if len(events):
        sweep = next((p for p in runs.get("sweep_parameter", pd.Series(dtype=str)).unique() if p), "")
        params = [c[len("sweep."):] for c in runs.columns if c.startswith("sweep.")]
        if sweep:
            figs.append((f"Hysteresis diagram: Δ13 against {sweep} (cf. Figs. 5a, 6)",
                         _png(fig_hysteresis(events, runs, sweep, st.get("levels", pd.DataFrame())))))
            tr = st.get("transitions", pd.DataFrame())
            if len(tr):
                r = tr.iloc[0]
                lv = st["levels"]
                t_jump = float(lv[(lv["run_id"] == r["run_id"]) & (lv["value"] == r["from_value"])]["t_end"].iloc[0])
                ev = events[events["run_id"] == r["run_id"]]
                figs.append((f"Footprint diagram across the transition at {sweep} ≈ {r['at']:.3g} "
                             f"(Δ13 {r['delta_before']:.2f} → {r['delta_after']:.2f}; cf. Fig. 5b)",
                             _png(fig_footprint(ev, t_end=t_jump + 2.0, window_s=4.0))))
        if "fixed_points" in st:
            param = params[0]
            figs.append(("Return maps Δ13_n → Δ13_n+1 (cf. Fig. 7a)",
                         _png(fig_return_maps(st["return_map_pairs"], st["fixed_points"], param))))
            if len(st["fixed_points"]):
                figs.append(("Stable and unstable gaits against the parameter (cf. Fig. 7b)",
                             _png(fig_bifurcation(st["fixed_points"], param))))
        if not sweep and "fixed_points" not in st:
            figs.append(("Δ13 at each landing of the right hindlimb (cf. Figs. 5-7)",
                         _png(fig_delta13(events, runs))))
            for rid, ev in list(events.groupby("run_id", sort=False))[:4]:
                figs.append((f"Footprint diagram, last 2 s, run {rid[:8]} (cf. Figs. 4, 5b)",
                             _png(fig_footprint(ev))))
                figs.append((f"Landing-phase bias φ_land − φ_AEP, run {rid[:8]}", _png(fig_landing_bias(ev))))
        figs.append(("Landing-phase bias against Δ13, all runs (fore red, hind blue)",
                     _png(fig_bias_vs_delta(events))))
    tabs = tables(out_dir)
    order = ["paper_vs_ours", "transitions", "fixed_points", "gait", "levels", "runs"]
    parts = [f"<h1>{html.escape(man.get('study_file', str(out_dir)))}</h1>",
             f"<p>git {html.escape(str(man.get('git_commit', '?')))}; FMUs "
             + ", ".join(f"{html.escape(v.get('unit', '?'))} {html.escape(Path(v.get('path', '?')).name)} sha256 "
                         f"{html.escape(k[:16])}" for k, v in man.get('fmus', {}).items())
             + f"; {len(runs)} run(s), "
             f"{int((runs['status'] == 'ok').sum())} ok</p>"]
    missing = incomplete_runs(out_dir)
    if missing:
        parts.append("<p><b>Left out, incomplete:</b> " + "; ".join(
            f"run {html.escape(r)} ({html.escape(w)})" for r, w in missing.items())
            + ". Rerun the study to recompute them.</p>")
    for name in order:
        df = tabs.get(name)
        if df is None:
            continue
        if name == "runs":
            keep = [c for c in ("run_id", "status", "reason", "direction", "initial_delta_13", "sweep_parameter",
                                "clamp_target_delta_13", "nested_parameter", "nested_value", "sim_time_s",
                                "wall_time_s", "distance_m", "mean_speed_m_s") if c in df]
            df = df[keep + [c for c in df.columns if c.startswith("sweep.")]]
        parts.append(f"<h2>{html.escape(name)}</h2>" + df.to_html(index=False, float_format=lambda x: f"{x:.4g}",
                                                                 border=0, classes="t"))
    for title, b64 in figs:
        parts.append(f"<h2>{html.escape(title)}</h2><img src='data:image/png;base64,{b64}'/>")
    doc = ("<!doctype html><html><head><meta charset='utf-8'><title>cosim report</title><style>"
           "body{font-family:sans-serif;max-width:64em;margin:auto}table.t{border-collapse:collapse;font-size:80%}"
           "table.t td,table.t th{padding:2px 6px;border-bottom:1px solid #ddd}img{max-width:100%}</style></head>"
           "<body>" + "\n".join(parts) + "</body></html>")
    path = Path(path) if path else out_dir / "report.html"
    path.write_text(doc)
    return path
