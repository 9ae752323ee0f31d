"""The scorecard of a study against the paper: one row per quantity the paper measured.

A scorecard row is one of the paper's quantities (quadruped.paper.QUANTITIES, plus FIG8 for a
nested study) with our number and a verdict:

- ``within tolerance`` / ``outside``: measured, and within the paper's value ± the tolerance of
  quadruped.paper.TARGETS or not (a start that left a gait, or a ramp that showed no jump, is
  measured and outside);
- ``unsettled``: the data point at a value but have not settled by the study's [analysis] rule
  (the last ``n_strides`` RH landings within ``tol_rad`` of their mean), so no verdict: the value
  and the spread are given;
- ``not measured``: this study's data cannot say.

Every measured row carries its number in ``ours``, and the sentence the headline says of it
(quadruped.headline). The rows read a folder's data as quadruped.study_data loads it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import analysis, hysteresis, study_data
from .paper import (FIG8, GAIT_DELTA_13, NOT_MEASURED, OUTSIDE, QUANTITIES, UNSETTLED, WALK_TROT_BAND, WITHIN, Quantity,
                    parameter_label)
from .study_data import LEVEL_N_LAST, StudyData


# ---- helpers ---------------------------------------------------------------------------------

def fixed(x: float, nd: int = 2) -> str:
    """``x`` with ``nd`` decimals: the numbers of the scorecard's and the headline's sentences."""
    return f"{x:.{nd}f}"


def _g(x: float) -> str:
    return f"{x:.4g}"


def _spread(vals, around: float | None = None) -> tuple[float, float, float]:
    """Circular mean and the range of the values unwrapped around it."""
    vals = np.asarray(vals, float)
    m = analysis.circ_mean(vals) if around is None else around
    u = m + analysis.circ_diff(vals, m)
    return m, float(u.min()), float(u.max())


def _vals_text(vals, what: str, unit: str = "rad") -> str:
    m, lo, hi = _spread(vals)
    if len(vals) == 1:
        return f"{fixed(m, 3)} {unit} ({what})"
    return f"{fixed(m, 3)} {unit} (range {fixed(lo, 3)}–{fixed(hi, 3)}, n = {len(vals)} {what})"


def _fmt_values(vals) -> str:
    vals = sorted({round(float(v), 6) for v in vals})
    return ", ".join(_g(v) for v in vals)


@dataclass
class Row:
    key: str
    quantity: str
    paper: str
    ours: str
    verdict: str
    value: float | None = None
    sentence: str = ""          # the headline's sentence for a measured row


def _row(q: Quantity, ours: str, verdict: str, value=None, sentence: str = "") -> Row:
    return Row(q.key, q.label, q.paper, ours, verdict, value, sentence)


def _not_measured(q: Quantity, why: str = "not measured by this study") -> Row:
    return _row(q, f"— ({why})", NOT_MEASURED)


# ---- Δ13 of the gaits ----------------------------------------------------------------------

@dataclass
class _GaitEvidence:
    settled: list = field(default_factory=list)     # (value, what)
    unsettled: list = field(default_factory=list)   # (value, spread, run_id)
    departures: list = field(default_factory=list)  # text
    what: str = ""


def free_run_outcomes(d: StudyData) -> list[dict]:
    """Per free run: the start, whether it settled, its Δ13 and spread, or that it fell."""
    out = []
    fr = d.free_runs()
    if not len(fr) or not len(d.events):
        return out
    summ = d.summary.set_index("run_id") if len(d.summary) else pd.DataFrame()
    for _, r in fr.iterrows():
        rid = r["run_id"]
        o = {"run_id": rid, "initial": r.get("initial_delta_13"), "status": r.get("status"),
             "reason": r.get("reason"), "t_end": float(r.get("sim_time_s", float("nan")))}
        s = summ.loc[rid] if rid in summ.index else None
        ev = d.events[(d.events["run_id"] == rid) & (d.events["limb"] == 3)] if len(d.events) else d.events
        o["landings"] = len(ev)
        o["last"] = float(ev["delta_13"].iloc[-1]) if len(ev) else float("nan")
        if s is not None:   # judged_summary's numbers: the tables show the same
            n_after = int(s["landings_limb3"])
            o.update(value=float(s["delta_13"]), spread=float(s["spread"]), settled=bool(s["converged"]),
                     landings_after_skip=n_after, strides=int(s.get("strides_judged", min(n_after, d.n_strides))),
                     gait=str(s["gait"]))
        else:
            o.update(value=float("nan"), spread=float("nan"), settled=False, landings_after_skip=0, strides=0,
                     gait="unsettled")
        # fewer RH landings after skip_s than the rule needs: not settled; Δ13 and spread over those there are
        o["short"] = not o["settled"] and 0 < o["landings_after_skip"] < d.n_strides
        o["fell"] = r.get("status") != "ok"
        out.append(o)
    return out


def gait_of(value: float) -> str:
    """The gait of a Δ13 (analysis.gait_label), 'other' for none (NaN)."""
    return analysis.gait_label(value) if value == value else "other"


def run_sentence(d: StudyData, o: dict) -> str:
    """One sentence on a free run: settled, unsettled (with the spread) or fell."""
    has_start = o.get("initial") is not None and o["initial"] == o["initial"]
    start = ""
    if has_start:
        g0 = gait_of(float(o["initial"]))
        start = f"from Δ13₀ = {fixed(o['initial'])}{f' ({g0})' if g0 != 'other' else ''} "
    if o["fell"]:
        return f"The run {start}ended early: {o['reason']}."
    if o["settled"]:
        g = o.get("gait") or gait_of(o["value"])   # the table's gait (asymmetric when a pair is not in antiphase)
        ref = f" (paper {GAIT_DELTA_13[g]})" if g in GAIT_DELTA_13 else ""
        return (f"The run {start}settles at Δ13 = {fixed(o['value'], 3)} rad (spread {fixed(o['spread'], 3)} rad "
                f"over the last {o['strides']} RH strides): {g}{ref}.")
    n = d.n_strides
    if o["short"]:
        return (f"The run {start}reaches Δ13 {fixed(o['value'], 3)} rad, not yet settled after {o['t_end']:g} s: only "
                f"{o['strides']} RH landings after {d.skip_s:g} s, fewer than the {n} strides the settling rule "
                f"needs (spread {fixed(o['spread'], 3)} rad over them).")
    if o["value"] == o["value"]:
        return (f"The run {start}reaches Δ13 {fixed(o['value'], 3)} rad, not yet settled after {o['t_end']:g} s "
                f"(spread {fixed(o['spread'], 3)} rad over the last {n} strides; settled means within "
                f"{d.tol_rad:g} rad).")
    return f"The run {start}has no RH landing after {d.skip_s:g} s."


def _gait_evidence(d: StudyData) -> dict[str, _GaitEvidence]:
    ev = {g: _GaitEvidence() for g in GAIT_DELTA_13}
    # free runs
    for o in free_run_outcomes(d):
        g0 = gait_of(float(o["initial"])) if o.get("initial") is not None and o["initial"] == o["initial"] else ""
        if o["fell"]:
            if g0 in ev:
                ev[g0].departures.append(f"the start at Δ13₀ = {fixed(o['initial'])} fell")
            continue
        if o["value"] != o["value"]:
            continue
        g = gait_of(o["value"])
        if o["settled"]:
            if g in ev:
                ev[g].settled.append((o["value"], "settled run"))
            if g0 in ev and g0 != g:
                ev[g0].departures.append(f"the start at Δ13₀ = {fixed(o['initial'])} settled at "
                                         f"{fixed(o['value'])} ({g})")
        elif g in ev:
            ev[g].unsettled.append((o["value"], o["spread"], o["run_id"], o["t_end"], o["strides"]))
    # ramp levels
    lv = d.levels
    if len(lv):
        lv = lv[~lv["settle"]]
        br = None
        f_tr = _f_transitions(d)
        if f_tr is not None and (len(f_tr[0]) or len(f_tr[1])):
            br = hysteresis.branch_values(d.levels, pd.concat([f_tr[0], f_tr[1]]))
        for g in ev:
            if br is not None and g in ("trot", "walk"):
                key = "upper" if g == "trot" else "lower"
                ev[g].settled += [(v, f"levels on the {key} branch of the f hysteresis") for v in br[key]]
                continue
            s = lv[lv["settled"] & (lv["gait"] == g)]
            ev[g].settled += [(v, "settled ramp levels") for v in s["delta_13"]]
            u = lv[~lv["settled"] & (lv["gait"] == g)]
            ev[g].unsettled += [(r.delta_13, r.spread, r.run_id, r.t_end, LEVEL_N_LAST) for r in u.itertuples()]
        # ramps that fell from a start in a gait's window
        for _, r in d.runs.iterrows():
            if r.get("status") != "ok" and r.get("initial_delta_13") is not None and \
                    r["initial_delta_13"] == r["initial_delta_13"] and r.get("sweep_parameter"):
                g0 = gait_of(float(r["initial_delta_13"]))
                if g0 in ev:
                    ev[g0].departures.append(f"the ramp from Δ13₀ = {fixed(r['initial_delta_13'])} fell")
    # stable fixed points
    fps = d.fixed_points
    if len(fps):
        for g in ev:
            s = fps[fps["stable"] & (fps["gait"] == g)]
            ev[g].settled += [(v, "stable fixed points") for v in s["delta_13"]]
    return ev


def _gait_row(d: StudyData, q: Quantity, g: str, e: _GaitEvidence) -> Row:
    target, tol = q.target
    if e.settled:
        vals = [v for v, _ in e.settled]
        whats = sorted({w for _, w in e.settled})
        m = _spread(vals)[0]
        dev = float(analysis.circ_diff(m, target))
        verdict = WITHIN if abs(dev) <= tol else OUTSIDE
        ours = _vals_text(vals, " and ".join(whats)) + f"; {dev:+.2f} rad from the paper"
        if e.unsettled:
            ours += f"; {len(e.unsettled)} more not settled"
        if e.departures:
            ours += "; " + "; ".join(sorted(set(e.departures)))
        sentence = f"{g.capitalize()}: Δ13 settles at {fixed(m)} rad (paper {target}; {verdict}, {dev:+.2f} rad)."
        return _row(q, ours, verdict, m, sentence)
    if e.unsettled:
        vals = [u[0] for u in e.unsettled]
        spread = max(u[1] for u in e.unsettled)
        m = _spread(vals)[0]
        if len(vals) == 1:
            t_end, n = e.unsettled[0][3], e.unsettled[0][4]
            ours = (f"{fixed(m, 3)} rad, not yet settled after {t_end:g} s (spread {fixed(spread, 3)} rad over the "
                    f"last {n} strides)")
        else:
            ours = (f"{fixed(m, 3)} rad (n = {len(vals)}), not settled (spread up to {fixed(spread, 3)} rad, tolerance "
                    f"{d.tol_rad:g} rad)")
        sentence = f"{g.capitalize()} (unsettled): Δ13 {ours} (paper {target})."
        return _row(q, ours, UNSETTLED, m, sentence)
    if e.departures:
        ours = "not an attractor here: " + "; ".join(sorted(set(e.departures)))
        return _row(q, ours, OUTSIDE, None, f"No {g}: {'; '.join(sorted(set(e.departures)))} (paper: {g} at "
                                            f"Δ13 {target}).")
    return _not_measured(q, f"no run reached {g}")


# ---- transitions -----------------------------------------------------------------------------

def _f_transitions(d: StudyData):
    """(up: trot → walk, down: walk → trot) transitions of the f ramps (not the nested ones), or None."""
    if d.sweep != "body.f" or not d.has_levels or d.nested_parameters:
        return None
    return band_transitions(d.transitions)


def band_transitions(tr: pd.DataFrame):
    """The paper's trot (3.1) lies above its walk (2.7): trot → walk is a fall of Δ13 between branches
    in the walk/trot band, walk → trot a rise; jumps out of the band are not walk/trot transitions."""
    if not len(tr):
        return tr, tr
    near = tr["delta_before"].between(*WALK_TROT_BAND) & tr["delta_after"].between(*WALK_TROT_BAND)
    up = tr[near & (tr["direction"] == "up") & (tr["sense"] == "falls")]
    dn = tr[near & (tr["direction"] == "down") & (tr["sense"] == "rises")]
    return up, dn


def _ramps(d: StudyData, direction: str) -> pd.DataFrame:
    lv = d.levels
    if not len(lv):
        return lv
    return lv[(~lv["settle"]) & (lv["direction"] == direction)]


def _transition_row(d: StudyData, q: Quantity, which: str) -> Row:
    sym = "f"
    f_tr = _f_transitions(d)
    if f_tr is None:
        return _not_measured(q, "no ramp of f" if not d.nested_parameters else
                             "the f ramps here vary the body (see the Fig. 8 row)")
    target, tol = q.target
    direction = "up" if which == "up" else "down"
    tr = f_tr[0] if which == "up" else f_tr[1]
    name = "trot → walk" if which == "up" else "walk → trot"
    lv = _ramps(d, direction)
    n_runs = lv["run_id"].nunique() if len(lv) else 0
    if len(tr):
        at = float(tr["at"].mean())
        dev = at - target
        verdict = WITHIN if abs(dev) <= tol + 1e-12 else OUTSIDE
        ours = (f"{sym} ≈ {fixed(at)} (Δ13 {fixed(tr['delta_before'].mean())} → {fixed(tr['delta_after'].mean())}; "
                f"{tr['run_id'].nunique()} of {n_runs} {direction} ramp(s)); {dev:+.2f} from the paper")
        return _row(q, ours, verdict, at, f"{name} at {sym} ≈ {fixed(at)} on the {direction} ramp"
                                          f"{'s' if tr['run_id'].nunique() > 1 else ''} (paper {target}).")
    if not n_runs:
        return _not_measured(q, f"no {direction} ramp of f")
    rng = f"{_g(lv['value'].min())}–{_g(lv['value'].max())}"
    settled = lv[lv["settled"]]
    if len(settled) < 0.5 * len(lv):
        spread = float(lv["spread"].max())
        return _row(q, f"no jump seen, but {len(lv) - len(settled)} of {len(lv)} levels over {sym} {rng} did not "
                       f"settle (spread up to {fixed(spread, 3)} rad)", UNSETTLED, None,
                    f"{name}: the {direction} ramp's levels did not settle (spread up to {fixed(spread, 3)} rad).")
    _, lo, hi = _spread(settled["delta_13"])
    return _row(q, f"no {name} jump on {n_runs} {direction} ramp(s) over {sym} {rng} (Δ13 {fixed(lo)}–{fixed(hi)})",
                OUTSIDE, None, f"No {name} jump on the {direction} ramp over {sym} {rng} (paper at {sym} ≈ "
                               f"{target}).")


# ---- stability (return maps) -----------------------------------------------------------------

def _stable_row(d: StudyData, q: Quantity, g: str) -> Row:
    if not d.has_map or d.sweep != "body.f":
        return _not_measured(q, "no return maps over f")
    (lo, hi), tol = q.target
    fps = d.fixed_points
    values = sorted(d.pairs["value"].dropna().unique())
    if not len(fps):
        return _row(q, f"— (no fixed point resolved from {len(d.pairs)} return-map pairs at f = "
                       f"{_fmt_values(values)})", NOT_MEASURED)
    parts, disagree = [], []
    stable_at = []
    for v in values:
        s = fps[(fps["value"] == v) & fps["stable"] & (fps["gait"] == g)]
        has = len(s) > 0
        expected = lo <= v <= hi
        near_bound = abs(v - lo) <= tol or abs(v - hi) <= tol
        if has:
            r = s.iloc[0]
            parts.append(f"stable at f = {_g(v)} (Δ13* {fixed(r['delta_13'])}, P′ {fixed(r['slope'])} ± "
                         f"{fixed(r['slope_se'])})")
            stable_at.append(v)
        else:
            parts.append(f"no stable {g} at f = {_g(v)}")
        if has != expected and not near_bound:
            disagree.append(v)
    verdict = OUTSIDE if disagree else WITHIN
    ours = "; ".join(parts)
    if disagree:
        ours += f"; the paper differs at f = {_fmt_values(disagree)}"
    sentence = (f"{g.capitalize()} is stable at f = {_fmt_values(stable_at)} (paper f {lo}–{hi})." if stable_at
                else f"No stable {g} at f = {_fmt_values(values)} (paper f {lo}–{hi}).")
    return _row(q, ours, verdict, None, sentence)


# ---- β hysteresis, pace, body parameters -----------------------------------------------------

def _beta_row(d: StudyData, q: Quantity) -> Row:
    if d.sweep not in ("controller.beta",) or not d.has_levels:
        return _not_measured(q, "no ramp of β")
    (lo, hi), tol = q.target
    up, dn = band_transitions(d.transitions)
    parts = []
    for lbl, tr, dirn in (("up (trot → walk)", up, "up"), ("down (walk → trot)", dn, "down")):
        if len(tr):
            parts.append(f"{lbl} at β ≈ {tr['at'].mean():.4f}")
        else:
            lv = _ramps(d, dirn)
            lv = lv[lv["settled"]]
            if len(lv):
                _, a, b = _spread(lv["delta_13"])
                parts.append(f"{dirn}: no jump (Δ13 {fixed(a)}–{fixed(b)})")
            else:
                parts.append(f"{dirn}: no settled level")
    ours = "; ".join(parts)
    if len(up) and len(dn):
        bu, bd = float(up["at"].mean()), float(dn["at"].mean())
        inside = all(lo - tol <= b <= hi + tol for b in (bu, bd))
        verdict = WITHIN if inside and bu > bd else OUTSIDE
        return _row(q, ours, verdict, None, f"β hysteresis: trot → walk at β ≈ {bu:.4f} going up, walk → trot at "
                                            f"β ≈ {bd:.4f} going down (paper: between {lo} and {hi}).")
    lv = _ramps(d, "up")
    if len(lv) and lv["settled"].mean() < 0.5:
        return _row(q, ours + "; most levels did not settle", UNSETTLED, None,
                    "β ramps: most levels did not settle.")
    return _row(q, ours, OUTSIDE, None, f"No β hysteresis: {ours} (paper: between {lo} and {hi}).")


def _pace_row(d: StudyData, q: Quantity) -> Row:
    if d.sweep != "body.f" or not d.has_levels:
        return _not_measured(q, "no ramp of f")
    _, tol = q.target
    lv = d.levels[(~d.levels["settle"]) & d.levels["settled"] & (d.levels["gait"] == "pace")]
    if not len(lv):
        fell = [r for _, r in d.runs.iterrows() if r.get("status") != "ok"
                and gait_of(float(r.get("initial_delta_13") or float("nan"))) == "pace"]
        return _not_measured(q, "no run held pace" + (f"; {len(fell)} pace start(s) fell" if fell else ""))
    if lv["value"].nunique() < 2:
        return _not_measured(q, f"pace only at f = {_fmt_values(lv['value'])}")
    m, a, b = _spread(lv["delta_13"])
    change = b - a
    verdict = WITHIN if change <= tol else OUTSIDE
    ours = (f"Δ13 {fixed(a)}–{fixed(b)} rad over f {_g(lv['value'].min())}–{_g(lv['value'].max())} "
            f"(changes by {fixed(change)} rad)")
    return _row(q, ours, verdict, change, f"Pace: Δ13 {fixed(a)}–{fixed(b)} rad across f (paper: barely changes).")


def _fig8_row(d: StudyData) -> Row:
    q = FIG8
    if not d.nested_parameters or not d.has_levels:
        return _not_measured(q, "not a nested study")
    parts, ok, unsettled = [], True, False
    for (p, v), runs in d.runs.groupby(["nested_parameter", "nested_value"], sort=True):
        ids = set(runs["run_id"])
        tr = d.transitions[d.transitions["run_id"].isin(ids)] if len(d.transitions) else d.transitions
        up, dn = band_transitions(tr)
        lv = d.levels[d.levels["run_id"].isin(ids) & ~d.levels["settle"]]
        if len(lv) and lv["settled"].mean() < 0.5:
            unsettled = True
        if runs["status"].ne("ok").all():
            parts.append(f"{parameter_label(p)} {_g(v)}: fell")
            ok = False
            continue
        u = f"up f ≈ {fixed(up['at'].mean())}" if len(up) else "up: no jump"
        w = f"down f ≈ {fixed(dn['at'].mean())}" if len(dn) else "down: no jump"
        parts.append(f"{parameter_label(p)} {_g(v)}: {u}, {w}")
        if not (len(up) and len(dn) and up["at"].mean() > dn["at"].mean()):
            ok = False
    ours = "; ".join(parts)
    verdict = WITHIN if ok else (UNSETTLED if unsettled else OUTSIDE)
    return _row(q, ours, verdict, None, f"Body parameters: {ours}.")


# ---- the scorecard ---------------------------------------------------------------------------

def score(d: StudyData) -> list[Row]:
    """One row per paper quantity (REFERENCE's nine, then Fig. 8's for a nested study)."""
    ev = _gait_evidence(d)
    rows = []
    for q in QUANTITIES:
        if q.key.endswith("_delta_13"):
            g = q.key.split("_")[0]
            rows.append(_gait_row(d, q, g, ev[g]))
        elif q.key == "trot_to_walk_f":
            rows.append(_transition_row(d, q, "up"))
        elif q.key == "walk_to_trot_f":
            rows.append(_transition_row(d, q, "down"))
        elif q.key in ("trot_stable_f", "walk_stable_f"):
            rows.append(_stable_row(d, q, q.key.split("_")[0]))
        elif q.key == "beta_hysteresis":
            rows.append(_beta_row(d, q))
        elif q.key == "pace_f_change":
            rows.append(_pace_row(d, q))
    if d.nested_parameters:
        rows.append(_fig8_row(d))
    return rows


def scorecard_frame(rows: list[Row]) -> pd.DataFrame:
    return pd.DataFrame([{"quantity": r.quantity, "paper": r.paper, "ours": r.ours, "verdict": r.verdict,
                          "key": r.key} for r in rows], columns=["quantity", "paper", "ours", "verdict", "key"])


def scorecard(out_dir: str | Path) -> pd.DataFrame:
    """The scorecard of a study folder: quantity, paper, ours, verdict (and the TARGETS key)."""
    return scorecard_frame(score(study_data.load(out_dir)))
