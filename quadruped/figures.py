"""The paper's figures from a study's data (matplotlib), each also saved as SVG and PNG.

Forms follow the paper: Δ13 at right-hindlimb touchdown against the swept parameter with the
direction of change as arrows (Figs. 5a, 6), footprint diagrams with forelimbs red and hindlimbs
blue (Figs. 4, 5b), return maps with the diagonal and the fixed points filled when stable and open
when unstable (Fig. 7a), fixed points against f (Fig. 7b), and the transition f against the body
parameters (Fig. 8). Every axis is labelled with its unit; every figure fits 1280 px.
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from . import analysis  # noqa: E402
from .paper import GAIT_DELTA_13, LIMB_NAMES, WALK_TROT_BAND, parameter_label  # noqa: E402

TWO_PI = 2 * math.pi
FORE, HIND = "tab:red", "tab:blue"                     # Fig. 4: forelimbs red, hindlimbs blue
LIMB_COLORS = {1: FORE, 2: FORE, 3: HIND, 4: HIND}
DIRECTION_COLORS = {"up": "tab:orange", "down": "tab:purple"}
D13 = r"$\Delta_{13}$"
D13_LABEL = D13 + " at RH touchdown (rad)"
STYLE = {"font.size": 10, "axes.titlesize": 10.5, "axes.labelsize": 10, "legend.fontsize": 8.5,
         "xtick.labelsize": 9, "ytick.labelsize": 9, "svg.fonttype": "path", "svg.hashsalt": "cosim",
         "axes.spines.top": False, "axes.spines.right": False}
PNG_DPI = 110     # a 10 in wide figure is 1100 px: readable at 1280 px without scaling


@dataclass
class Figure:
    name: str       # file stem under figures/
    title: str      # the caption
    fig: object     # matplotlib Figure
    paper: str = ""  # the paper's figure it corresponds to


def new_figure(*args, **kw):
    """``plt.subplots(*args, **kw)`` in the reports' style (STYLE): (figure, axes)."""
    with plt.rc_context(STYLE):
        return plt.subplots(*args, **kw)


def render(fig, fmt: str) -> bytes:
    buf = io.BytesIO()
    with plt.rc_context(STYLE):
        kw = {"metadata": {"Date": None}} if fmt == "svg" else {"metadata": {"Software": None}}
        fig.savefig(buf, format=fmt, dpi=PNG_DPI, bbox_inches="tight", **kw)
    return buf.getvalue()


def save(f: Figure, folder: Path) -> dict[str, bytes]:
    """Write folder/NAME.svg and NAME.png; returns the bytes by format (and closes the figure)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for fmt in ("png", "svg"):
        out[fmt] = render(f.fig, fmt)
        (folder / f"{f.name}.{fmt}").write_bytes(out[fmt])
    plt.close(f.fig)
    return out


def _paper_lines(ax, lo=0.0, hi=TWO_PI, x_text=None):
    for name, val in GAIT_DELTA_13.items():
        if lo <= val <= hi:
            ax.axhline(val, color="0.6", lw=0.8, ls="--", zorder=0)
            ax.annotate(f"paper {name} {val}", xy=(1.0, val), xycoords=("axes fraction", "data"),
                        xytext=(-2, 2), textcoords="offset points", ha="right", va="bottom", fontsize=8,
                        color="0.35")


def _circle_ticks(ax, axis="y"):
    ticks = [0, math.pi / 2, math.pi, 3 * math.pi / 2, TWO_PI]
    labels = ["0", "π/2", "π", "3π/2", "2π"]
    (ax.set_yticks if axis == "y" else ax.set_xticks)(ticks, labels)


# ---- Figs. 5a, 6: Δ13 against the swept parameter -------------------------------------------------

def hysteresis_diagram(events: pd.DataFrame, runs: pd.DataFrame, param: str, levels: pd.DataFrame,
                       transitions: pd.DataFrame | None = None, title: str = ""):
    """Δ13 at RH touchdowns against the swept parameter, by direction, with arrows: the full circle
    on the left, the walk/trot band enlarged on the right (Figs. 5a, 6)."""
    fig, axes = new_figure(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1, 1.35]})
    ev = events[events["limb"] == 3]
    direction = runs.set_index("run_id")["direction"].to_dict() if "direction" in runs else {}
    for ax, (lo, hi) in zip(axes, ((0, TWO_PI), WALK_TROT_BAND)):
        if param in ev:
            for rid, e in ev.groupby("run_id", sort=False):
                c = DIRECTION_COLORS.get(direction.get(rid), "0.5")
                ax.plot(e[param], e["delta_13"], ".", ms=2.5, alpha=0.25, color=c, zorder=1)
        if len(levels):
            for (rid, dirn), lv in levels[~levels["settle"]].groupby(["run_id", "direction"], sort=False):
                lv = lv.sort_values("level")
                c = DIRECTION_COLORS.get(dirn, "0.3")
                x, y = lv["value"].to_numpy(float), lv["delta_13"].to_numpy(float)
                ax.plot(x, y, "o", ms=4, color=c, zorder=3)
                for k in range(len(x) - 1):   # the direction of change, as the paper's arrows
                    if x[k + 1] == x[k] and y[k + 1] == y[k]:
                        continue
                    ax.annotate("", xy=(x[k + 1], y[k + 1]), xytext=(x[k], y[k]), zorder=2,
                                arrowprops=dict(arrowstyle="-|>", color=c, lw=1.3, shrinkA=3, shrinkB=3))
        if transitions is not None and len(transitions):
            for t in transitions.itertuples():
                ax.axvline(t.at, color=DIRECTION_COLORS.get(t.direction, "0.3"), lw=0.8, ls=":", zorder=0)
        _paper_lines(ax, lo, hi)
        ax.set(xlabel=parameter_label(param), ylabel=D13_LABEL, ylim=(lo, hi))
        if hi - lo > 5:
            _circle_ticks(ax)
    axes[0].set_title("full circle")
    axes[1].set_title("walk/trot band, enlarged")
    handles = [Line2D([], [], color=c, marker="o", ms=4, lw=1.3,
                      label=f"{parameter_label(param).split(' (')[0]} {'increasing' if d == 'up' else 'decreasing'}"
                            f" ({d})") for d, c in DIRECTION_COLORS.items()]
    handles.append(Line2D([], [], color="0.5", marker=".", ls="", label="each RH touchdown"))
    if transitions is not None and len(transitions):
        handles.append(Line2D([], [], color="0.3", ls=":", label="detected transition"))
    axes[1].legend(handles=handles, loc="lower left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# ---- Figs. 4, 5b: footprint diagrams -------------------------------------------------------

def _footprint_ax(ax, events, t0, t1, title=""):
    iv = analysis.footprint_intervals(events)
    iv = iv[(iv["end"] >= t0) & (iv["start"] <= t1)]
    for limb in (1, 2, 3, 4):
        s = iv[iv["limb"] == limb]
        ax.broken_barh(list(zip(s["start"], s["end"] - s["start"])), (4.6 - limb, 0.8),
                       color=LIMB_COLORS[limb])
    ax.set_yticks([4 - k for k in range(4)], [f"{LIMB_NAMES[k]} ({k})" for k in (1, 2, 3, 4)])
    ax.set(xlabel="time (s)", xlim=(t0, t1), ylim=(0.4, 4.6))
    ax.spines["left"].set_visible(False)
    if title:
        ax.set_title(title, loc="left")


def footprint(events: pd.DataFrame, t_end: float | None = None, window_s: float = 2.0, title: str = "",
              mark: float | None = None):
    """Stance (bars) of each limb over a time window: forelimbs red, hindlimbs blue (Figs. 4, 5b)."""
    iv = analysis.footprint_intervals(events)
    if t_end is None:
        t_end = float(iv["end"].max()) if len(iv) else window_s
    fig, ax = new_figure(figsize=(8.4, 2.1))
    _footprint_ax(ax, events, t_end - window_s, t_end, title)
    if mark is not None:
        ax.axvline(mark, color="k", lw=1, ls="--")
    ax.legend(handles=[Patch(color=FORE, label="forelimb stance"), Patch(color=HIND, label="hindlimb stance")],
              loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def footprints(panels: list[tuple[pd.DataFrame, float, float, str]]):
    """Several footprint diagrams stacked (Fig. 4): (events, t0, t1, title) each."""
    fig, axes = new_figure(len(panels), 1, figsize=(8.4, 1.75 * len(panels) + 0.3), squeeze=False)
    for ax, (ev, t0, t1, title) in zip(axes[:, 0], panels):
        _footprint_ax(ax, ev, t0, t1, title)
    axes[0, 0].legend(handles=[Patch(color=FORE, label="forelimb stance"), Patch(color=HIND,
                               label="hindlimb stance")], loc="upper left", bbox_to_anchor=(1.0, 1.0),
                      frameon=False)
    fig.tight_layout()
    return fig


# ---- Δ13 over time (free runs) -------------------------------------------------------------

def judged_touchdowns(ev: pd.DataFrame, skip_s: float, n_strides: int) -> pd.DataFrame:
    """The RH touchdowns of one run the settling rule judges: its last ``n_strides`` after ``skip_s``
    (fewer when the run has fewer; quadruped.analysis.convergence)."""
    d = analysis.delta13_series(ev)
    return d[d["t"] >= skip_s].tail(n_strides)


def fitted_range(values: np.ndarray, tol: float) -> tuple[float, float, float]:
    """(centre, low, high) of an axis fitted to circular values (rad): the values unwrapped around their
    circular mean, with a margin of a tenth of their span and at least 1.5 ``tol``."""
    m = analysis.circ_mean(values)
    u = m + analysis.circ_diff(values, m)
    pad = max(0.1 * float(u.max() - u.min()), 1.5 * tol)
    return m, float(u.min()) - pad, float(u.max()) + pad


#: above this span (rad) the runs' Δ13 cover more than one gait: the axis is the full circle itself
SPANS_GAITS_RAD = 1.2


def delta13_time(events: pd.DataFrame, runs: pd.DataFrame, skip_s: float = 0.0, n_strides: int = 10,
                 tol: float = 0.05):
    """Δ13 at each RH touchdown against time for every run, on an axis fitted to the data, with the
    paper's gait values that fall in it (dashed), the touchdowns the settling rule judges circled and
    its settling band (their circular mean ± ``tol``) drawn over them; the full circle 0-2π beside it in a
    small panel, or as the axis itself when the runs span gaits (more than SPANS_GAITS_RAD)."""
    fig, (ax, circ) = new_figure(1, 2, figsize=(8.4, 3.5), gridspec_kw={"width_ratios": [5.2, 1]})
    init = runs.set_index("run_id")["initial_delta_13"].to_dict() if "initial_delta_13" in runs else {}
    rh = events[events["limb"] == 3]
    centre, lo, hi = fitted_range(rh["delta_13"].to_numpy(float), tol)
    full = hi - lo > SPANS_GAITS_RAD
    if full:
        lo, hi = 0.0, TWO_PI

    def on_axis(x):
        x = np.asarray(x, float)
        return np.mod(x, TWO_PI) if full else centre + analysis.circ_diff(x, centre)

    judged = []
    for k, (rid, ev) in enumerate(events.groupby("run_id", sort=False)):
        d = analysis.delta13_series(ev)
        lbl = f"run {rid[:8]}"
        v = init.get(rid)
        if v is not None and v == v:
            lbl = f"from {D13}₀ = {v:.2f} (run {rid[:8]})"
        ln, = ax.plot(d["t"], on_axis(d["delta_13"]), ".-", ms=4, lw=0.6, label=lbl)
        circ.plot(d["t"], np.mod(d["delta_13"], TWO_PI), ".", ms=1.5, color=ln.get_color())
        tail = judged_touchdowns(ev, skip_s, n_strides)
        if len(tail) and k < 12:
            judged.append(len(tail))
            ax.plot(tail["t"], on_axis(tail["delta_13"]), "o", ms=6, mfc="none", mec=ln.get_color())
            m = float(on_axis(analysis.circ_mean(tail["delta_13"])))
            ax.fill_between([tail["t"].iloc[0], tail["t"].iloc[-1]], m - tol, m + tol, color=ln.get_color(),
                            alpha=0.18, lw=0, zorder=0)
    if skip_s > 0:
        ax.axvspan(0, skip_s, color="0.93", zorder=0, label=f"first {skip_s:g} s: not judged")
    _paper_lines(ax, lo, hi)
    if judged:
        n = f"{judged[0]}" if len(set(judged)) == 1 else f"{min(judged)}–{max(judged)}"
        ax.plot([], [], "o", mfc="none", mec="0.3", label=f"judged: the last {n} RH touchdowns"
                                                          + (f" after {skip_s:g} s" if skip_s > 0 else ""))
        ax.fill_between([], [], [], color="0.3", alpha=0.18, lw=0, label=f"settling band: their mean ± {tol:g} rad")
    ax.set(xlabel="time (s)", ylabel=D13_LABEL, ylim=(lo, hi))
    if full:
        _circle_ticks(ax)
    ax.legend(loc="best", ncol=2 if events["run_id"].nunique() > 3 else 1)
    # the full circle, small: where the data lie among the paper's gaits
    for name, val in GAIT_DELTA_13.items():
        circ.axhline(val, color="0.6", lw=0.7, ls="--", zorder=0)
        circ.annotate(name, xy=(1.0, val), xycoords=("axes fraction", "data"), xytext=(2, 0),
                      textcoords="offset points", va="center", fontsize=7.5, color="0.35")
    if not full:
        circ.axhspan(np.mod(lo, TWO_PI), np.mod(lo, TWO_PI) + (hi - lo), color="tab:orange", alpha=0.25, lw=0)
    circ.set(ylim=(0, TWO_PI), title="full circle", xlabel="time (s)")
    circ.title.set_fontsize(9)
    circ.tick_params(labelsize=7.5)
    _circle_ticks(circ)
    fig.tight_layout()
    return fig


# ---- Fig. 7: return maps and fixed points --------------------------------------------------

def return_maps(pairs: pd.DataFrame, fps: pd.DataFrame, param: str):
    """Δ13_{n+1} against Δ13_n per swept value with the diagonal; fixed points filled when stable,
    open when unstable (Fig. 7a). The walk/trot band, where the fixed points are, is enlarged."""
    values = sorted(pairs["value"].dropna().unique()) or [None]
    cols = min(len(values), 3)
    rows = math.ceil(len(values) / cols)
    w = max(3.4 * cols + 0.4, 6.0)
    fig, axes = new_figure(rows, cols, figsize=(w, max(3.3 * rows + 0.3, w / cols * 0.95 if cols == 1 else 0)),
                     squeeze=False)
    lo, hi = WALK_TROT_BAND     # where the walk and trot fixed points are (Fig. 7a); others widen it
    if len(fps):
        lo = min(lo, float(fps["delta_13"].min()) - 0.2)
        hi = max(hi, float(fps["delta_13"].max()) + 0.2)
    for k, v in enumerate(values):
        ax = axes[k // cols][k % cols]
        p = pairs[pairs["value"] == v] if v is not None else pairs
        ax.plot(p["x"], p["y"], ".", ms=3.5, alpha=0.6, color="tab:blue")
        ax.plot([0, TWO_PI], [0, TWO_PI], "k-", lw=0.7)
        f = fps[fps["value"] == v] if len(fps) else fps
        for r in f.itertuples():
            ax.plot(r.delta_13, r.delta_13, "o", ms=8, mfc="k" if r.stable else "w", mec="k", mew=1.3, zorder=5)
        ax.set(title=f"{parameter_label(param).split(' (')[0]} = {v:g}" if v is not None else "",
               xlim=(lo, hi), ylim=(lo, hi), xlabel=D13 + r"$_{,n}$ (rad)", ylabel=D13 + r"$_{,n+1}$ (rad)")
        ax.set_aspect("equal")
    for k in range(len(values), rows * cols):
        axes[k // cols][k % cols].axis("off")
    axes[0][-1].legend(handles=[Line2D([], [], marker="o", ls="", mfc="k", mec="k", label="stable"),
                                Line2D([], [], marker="o", ls="", mfc="w", mec="k", label="unstable"),
                                Line2D([], [], color="k", lw=0.7, label="diagonal")], loc="upper left")
    fig.tight_layout()
    return fig


def clamp_and_release(events: pd.DataFrame, runs: pd.DataFrame, param: str):
    """Δ13 at RH touchdowns against the time since release, one line per clamp target: the data the
    return maps are read from (after the release only)."""
    values = sorted(runs[f"sweep.{param}"].dropna().unique()) if f"sweep.{param}" in runs else [None]
    cols = min(len(values), 3)
    rows = math.ceil(len(values) / cols)
    fig, axes = new_figure(rows, cols, figsize=(max(3.4 * cols + 0.4, 8.0), 3.2 * rows + 0.4), squeeze=False)
    ev = events[events["limb"] == 3]
    cmap = plt.get_cmap("viridis")
    for k, v in enumerate(values):
        ax = axes[k // cols][k % cols]
        rv = runs[(runs[f"sweep.{param}"] == v)] if v is not None else runs
        rv = rv[rv["release_t"].notna()].sort_values("clamp_target_delta_13")
        n = max(1, len(rv) - 1)
        for j, (_, r) in enumerate(rv.iterrows()):
            e = ev[ev["run_id"] == r["run_id"]]
            ax.plot(e["t"] - r["release_t"], e["delta_13"], ".-", ms=3, lw=0.7, color=cmap(0.85 * j / n),
                    label=f"clamp {r['clamp_target_delta_13']:.2f}" if len(rv) <= 8 else None)
        ax.axvline(0, color="k", lw=0.8, ls=":")
        d13 = ev[ev["run_id"].isin(rv["run_id"])]["delta_13"]
        lo, hi = WALK_TROT_BAND if len(d13) and d13.between(*WALK_TROT_BAND).mean() > 0.95 else (0, TWO_PI)
        ax.set(xlabel="time since release (s)", ylabel=D13_LABEL if k % cols == 0 else "", ylim=(lo, hi),
               title=f"{parameter_label(param).split(' (')[0]} = {v:g}" if v is not None else "")
        if hi - lo > 5:
            _circle_ticks(ax)
        _paper_lines(ax, lo, hi)
        if len(rv) <= 8:
            ax.legend(loc="lower left", fontsize=7.5)
    for k in range(len(values), rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.tight_layout()
    return fig


def bifurcation(fps: pd.DataFrame, param: str):
    """Stable (filled) and unstable (open) fixed points against the swept parameter (Fig. 7b)."""
    fig, ax = new_figure(figsize=(7, 3.8))
    for stable, m in ((True, "k"), (False, "w")):
        f = fps[fps["stable"] == stable]
        ax.plot(f["value"], f["delta_13"], "o", ms=7, mfc=m, mec="k", ls="", label="stable" if stable else
                "unstable")
    lo, hi = WALK_TROT_BAND if fps["delta_13"].between(*WALK_TROT_BAND).all() else (0, TWO_PI)
    _paper_lines(ax, lo, hi)
    ax.set(xlabel=parameter_label(param), ylabel="fixed point " + D13 + "* (rad)", ylim=(lo, hi))
    if hi - lo > 5:
        _circle_ticks(ax)
    ax.legend(loc="lower left")
    fig.tight_layout()
    return fig


# ---- Fig. 8: the transition f against the body parameters ----------------------------------

def transitions_vs_body(runs: pd.DataFrame, transitions: pd.DataFrame, levels: pd.DataFrame, sweep: str):
    """Per nested body parameter, the f at which Δ13 jumps: trot → walk going up (▲), walk → trot going
    down (▼); a ramp without a jump is an open marker at its end, a ramp that fell a cross (Fig. 8)."""
    from .scorecard import band_transitions
    params = [p for p in runs["nested_parameter"].dropna().unique() if p]
    fig, axes = new_figure(1, len(params), figsize=(max(4.2 * len(params), 6), 3.8), squeeze=False)
    up_all, dn_all = band_transitions(transitions)
    for ax, p in zip(axes[0], params):
        rp = runs[runs["nested_parameter"] == p]
        for dirn, mk, trs in (("up", "^", up_all), ("down", "v", dn_all)):
            c = DIRECTION_COLORS[dirn]
            for v, rv in rp[rp["direction"] == dirn].groupby("nested_value", sort=True):
                ids = set(rv["run_id"])
                t = trs[trs["run_id"].isin(ids)] if len(trs) else trs
                lv = levels[levels["run_id"].isin(ids)] if len(levels) else levels
                if (rv["status"] != "ok").all():
                    ax.plot(v, lv["value"].max() if len(lv) else np.nan, "x", color=c, ms=8)
                elif len(t):
                    ax.plot([v] * len(t), t["at"], mk, color=c, ms=9)
                elif len(lv):
                    end = lv["value"].max() if dirn == "up" else lv["value"].min()
                    ax.plot(v, end, mk, mfc="w", mec=c, ms=9)
        ax.set(xlabel=parameter_label(p), ylabel="transition " + parameter_label(sweep))
        vals = sorted(rp["nested_value"].dropna().unique())
        if len(vals) == 1:
            ax.set_xlim(vals[0] * 0.8, vals[0] * 1.2)
    ref = {"trot_to_walk": 3.0, "walk_to_trot": 2.3}
    for ax in axes[0]:
        ax.axhline(ref["trot_to_walk"], color=DIRECTION_COLORS["up"], lw=0.7, ls="--")
        ax.axhline(ref["walk_to_trot"], color=DIRECTION_COLORS["down"], lw=0.7, ls="--")
    axes[0][-1].legend(handles=[
        Line2D([], [], marker="^", ls="", color=DIRECTION_COLORS["up"], label="trot → walk (f increasing)"),
        Line2D([], [], marker="v", ls="", color=DIRECTION_COLORS["down"], label="walk → trot (f decreasing)"),
        Line2D([], [], marker="^", ls="", mfc="w", mec="0.3", label="no jump up to the ramp's end"),
        Line2D([], [], marker="x", ls="", color="0.3", label="fell"),
        Line2D([], [], ls="--", color="0.5", label="paper, default body (3.0, 2.3)")],
        loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def nested_diagrams(events: pd.DataFrame, runs: pd.DataFrame, levels: pd.DataFrame, sweep: str):
    """The f hysteresis diagram (walk/trot band) for each body parameter value (Fig. 8a-c)."""
    keys = [(p, v) for (p, v), _ in runs.groupby(["nested_parameter", "nested_value"], sort=True)]
    cols = min(len(keys), 3)
    rows = math.ceil(len(keys) / cols)
    fig, axes = new_figure(rows, cols, figsize=(max(3.5 * cols + 0.6, 6.0), 3.1 * rows + 0.6), squeeze=False)
    for k, (p, v) in enumerate(keys):
        ax = axes[k // cols][k % cols]
        ids = set(runs[(runs["nested_parameter"] == p) & (runs["nested_value"] == v)]["run_id"])
        lv = levels[levels["run_id"].isin(ids) & ~levels["settle"]] if len(levels) else levels
        for (rid, dirn), l in (lv.groupby(["run_id", "direction"], sort=False) if len(lv) else []):
            l = l.sort_values("level")
            c = DIRECTION_COLORS.get(dirn, "0.3")
            x, y = l["value"].to_numpy(float), l["delta_13"].to_numpy(float)
            ax.plot(x, y, "o", ms=3.5, color=c)
            for j in range(len(x) - 1):
                ax.annotate("", xy=(x[j + 1], y[j + 1]), xytext=(x[j], y[j]),
                            arrowprops=dict(arrowstyle="-|>", color=c, lw=1.1, shrinkA=2, shrinkB=2))
        ax.set(title=f"{parameter_label(p).split(' (')[0]} = {v:g}", ylim=WALK_TROT_BAND,
               xlabel=parameter_label(sweep), ylabel=D13_LABEL if k % cols == 0 else "")
        for name in ("trot", "walk"):
            ax.axhline(GAIT_DELTA_13[name], color="0.6", lw=0.7, ls="--", zorder=0)
    for k in range(len(keys), rows * cols):
        axes[k // cols][k % cols].axis("off")
    axes[0][-1].legend(handles=[Line2D([], [], color=c, marker="o", label=f"f {d}")
                                for d, c in DIRECTION_COLORS.items()], loc="lower left")
    fig.tight_layout()
    return fig


# ---- a study's figures, in the report's order ----------------------------------------------

def study_figures(d) -> list[Figure]:
    """The paper-style figures a study's data supports (d: quadruped.study_data.StudyData)."""
    from .scorecard import band_transitions
    out: list[Figure] = []
    ev, runs = d.events, d.runs
    if not len(ev):
        return out
    sweep = d.sweep
    if d.has_levels and sweep:
        paper = {"body.f": "Fig. 5a", "controller.beta": "Fig. 6"}.get(sweep, "cf. Figs. 5a, 6")
        if d.nested_parameters:
            out.append(Figure("fig8_transition_f", "The transition f against the body parameters: trot → walk "
                              "going up, walk → trot going down", transitions_vs_body(runs, d.transitions,
                                                                                      d.levels, sweep), "Fig. 8"))
            out.append(Figure("fig8_hysteresis", f"Δ13 at RH touchdown against {parameter_label(sweep)} for each "
                              f"body",
                              nested_diagrams(ev, runs, d.levels, sweep), "Fig. 8a-c"))
        else:
            out.append(Figure(f"delta13_vs_{sweep.split('.')[-1]}",
                              f"Δ13 at RH touchdown against {parameter_label(sweep)}, up and down",
                              hysteresis_diagram(ev, runs, sweep, d.levels, d.transitions), paper))
        up, dn = band_transitions(d.transitions)
        tr = pd.concat([up, dn]) if len(up) or len(dn) else d.transitions
        if len(tr):
            r = tr.iloc[0]
            lv = d.levels
            t_jump = float(lv[(lv["run_id"] == r["run_id"]) & (lv["value"] == r["from_value"])]["t_end"].iloc[0])
            e = ev[ev["run_id"] == r["run_id"]]
            out.append(Figure("footprint_transition",
                              f"Footprint diagram across the transition at {parameter_label(sweep).split(' (')[0]} ≈ "
                              f"{r['at']:.3g} (Δ13 {r['delta_before']:.2f} → {r['delta_after']:.2f}; dashed: the "
                              f"level change)", footprint(e, t_end=t_jump + 2.0, window_s=4.0, mark=t_jump),
                              "Fig. 5b"))
        else:
            panels = []
            for rid, e in list(ev.groupby("run_id", sort=False))[:2]:
                lvr = d.levels[(d.levels["run_id"] == rid) & ~d.levels["settle"]].sort_values("level")
                if not len(lvr):
                    continue
                a, b = lvr.iloc[0], lvr.iloc[-1]
                for lvl, where in ((a, "first"), (b, "last")):
                    panels.append((e, lvl["t_end"] - 2.0, lvl["t_end"],
                                   f"{lvl['direction']} ramp, {where} level {parameter_label(sweep).split(' (')[0]} = "
                                   f"{lvl['value']:g}: Δ13 {lvl['delta_13']:.2f} ({lvl['gait']})"))
            if panels:
                out.append(Figure("footprints", "Footprint diagrams at the ends of the ramps (no transition "
                                  "detected)", footprints(panels), "cf. Fig. 5b"))
    if d.has_map:
        param = sweep
        out.append(Figure("fig7a_return_maps", "Return maps Δ13_n → Δ13_n+1 (filled: stable, open: unstable)",
                          return_maps(d.pairs, d.fixed_points, param), "Fig. 7a"))
        if len(d.fixed_points):
            out.append(Figure("fig7b_fixed_points", "Stable and unstable gaits against the parameter",
                              bifurcation(d.fixed_points, param), "Fig. 7b"))
        else:   # no fixed point resolved: show the data the maps were read from
            out.append(Figure("clamp_and_release", "Δ13 at RH touchdown around the release of each clamp (the "
                              "maps use the touchdowns after it; no fixed point was resolved)",
                              clamp_and_release(ev, runs, param), "cf. Fig. 7"))
    if not d.has_levels and not d.has_map:
        out.append(Figure("delta13_vs_time", "Δ13 at each RH touchdown over time, on an axis fitted to the data "
                          "(the full circle beside it; shaded there: the range shown)",
                          delta13_time(ev, runs, d.skip_s, d.n_strides, d.tol_rad), "cf. Figs. 5a-7"))
        panels = []
        for rid, e in list(ev.groupby("run_id", sort=False))[:4]:
            iv = analysis.footprint_intervals(e)
            if not len(iv):
                continue
            t1 = float(iv["end"].max())
            s = d.summary.set_index("run_id").loc[rid] if len(d.summary) and rid in set(d.summary["run_id"]) \
                else None
            if s is not None and s["converged"]:
                what = f"{s['gait']}, Δ13 {s['delta_13']:.3f} rad"
            elif s is not None and s["delta_13"] == s["delta_13"]:
                what = f"not settled, Δ13 ≈ {s['delta_13']:.3f} rad"
            else:
                what = "not settled"
            panels.append((e, t1 - 2.0, t1, f"run {rid[:8]}, last 2 s: {what}"))
        if panels:
            out.append(Figure("footprints", "Footprint diagrams, the last 2 s of each run", footprints(panels),
                              "Fig. 4"))
    return out
