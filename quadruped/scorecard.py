"""What a study found, against the paper: its data loaded once, the scorecard and the headline.

A scorecard row is one of the paper's quantities (quadruped.paper.QUANTITIES, plus FIG8 for a
nested study) with our number and a verdict:

- ``within tolerance`` / ``outside``: measured, and within the paper's value ± the tolerance of
  quadruped.paper.TARGETS or not (a start that left a gait, or a ramp that showed no jump, is
  measured and outside);
- ``unsettled``: the data point at a value but have not settled by the study's [analysis] rule
  (the last ``n_strides`` RH landings within ``tol_rad`` of their mean), so no verdict: the value
  and the spread are given;
- ``not measured``: this study's data cannot say.

Every measured row carries its number in ``ours``. The headline says which study, what it found
(one sentence per measured quantity or per free run) and the runs' health.
"""
from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.results import ResultStore

from . import analysis, hysteresis
from .paper import (DEFAULT_DELTA_13_READING, FIG8, READING_TEXT, GAIT_DELTA_13, GAIT_WINDOWS, NOT_MEASURED, OUTSIDE, QUANTITIES, TARGETS, UNSETTLED,
                    WALK_TROT_BAND, WITHIN, Quantity, parameter_label)


# ---- the data of one study folder, read once ------------------------------------------------

@dataclass
class StudyData:
    out_dir: Path
    manifest: dict
    runs: pd.DataFrame
    events: pd.DataFrame
    summary: pd.DataFrame          # analysis.gait_summary per run (study's [analysis] options)
    levels: pd.DataFrame = field(default_factory=pd.DataFrame)
    transitions: pd.DataFrame = field(default_factory=pd.DataFrame)
    pairs: pd.DataFrame = field(default_factory=pd.DataFrame)
    fixed_points: pd.DataFrame = field(default_factory=pd.DataFrame)
    incomplete: dict[str, str] = field(default_factory=dict)
    has_levels: bool = False
    has_map: bool = False

    # -- the study ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.manifest.get("study", self.out_dir.name))

    @property
    def kind(self) -> str:
        k = self.manifest.get("kind")
        if not k and "kind" in self.runs and len(self.runs):
            k = str(self.runs["kind"].iloc[0])
        return k or "single"

    @property
    def variant(self) -> str:
        return "quick" if self.manifest.get("quick") else "full"

    def option(self, key: str, default: float) -> float:
        return float(self.manifest.get("analysis", {}).get(key, default))

    @property
    def n_strides(self) -> int:
        return int(self.option("n_strides", 10))

    @property
    def tol_rad(self) -> float:
        return self.option("tol_rad", 0.05)

    @property
    def skip_s(self) -> float:
        return self.option("skip_s", 0.0)

    @property
    def delta_13_reading(self) -> str:
        """When Δ13 is read at RH touchdowns (quadruped.paper.DELTA_13_READINGS)."""
        return str(self.manifest.get("analysis", {}).get("delta_13_reading", DEFAULT_DELTA_13_READING))

    @property
    def sweep(self) -> str:
        """The swept parameter: a ramp's, else a return map's (``sweep.*`` columns), else ''."""
        if "sweep_parameter" in self.runs:
            p = next((p for p in self.runs["sweep_parameter"].dropna().unique() if p), "")
            if p:
                return str(p)
        return next((c[len("sweep."):] for c in self.runs.columns if c.startswith("sweep.")), "")

    @property
    def nested_parameters(self) -> list[str]:
        if "nested_parameter" not in self.runs:
            return []
        return [str(p) for p in self.runs["nested_parameter"].dropna().unique() if p]

    @property
    def n_manifest_runs(self) -> int:
        return len(self.manifest.get("runs", [])) or len(self.runs)

    def free_runs(self) -> pd.DataFrame:
        """Runs that neither ramp nor clamp: their Δ13 is the model's own (single, grid, transients)."""
        r = self.runs
        if not len(r):
            return r
        keep = pd.Series(True, index=r.index)
        if "sweep_parameter" in r:
            keep &= r["sweep_parameter"].fillna("").astype(str) == ""
        if "clamp_target_delta_13" in r:
            keep &= r["clamp_target_delta_13"].isna()
        return r[keep]


def _manifest(out_dir: Path) -> dict:
    p = Path(out_dir) / "manifest.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def levels_by_run(man: dict) -> dict[str, list[dict]]:
    return {r["run_id"]: r["config"]["info"]["levels"] for r in man.get("runs", [])
            if r.get("config", {}).get("info", {}).get("levels")}


def _step_size(man: dict) -> float:
    runs = man.get("runs", [])
    return runs[0]["config"]["step_size_s"] if runs else 1e-4


#: hysteresis.level_table's rule for a settled dwell level (its defaults)
LEVEL_N_LAST, LEVEL_TOL = 5, 0.1


def load(out_dir: str | Path) -> StudyData:
    """Everything the report needs from a study folder, computed once."""
    out_dir = Path(out_dir)
    store = ResultStore(out_dir)
    runs, events = store.read("runs"), store.read("events")
    man = _manifest(out_dir)
    # every analysis below reads delta_13: the reading the study asked for ([analysis] delta_13_reading)
    events = analysis.with_reading(events, str(man.get("analysis", {}).get("delta_13_reading",
                                                                          DEFAULT_DELTA_13_READING)))
    incomplete = store.incomplete(store.run_ids())
    d = StudyData(out_dir, man, runs, events, pd.DataFrame(), incomplete=incomplete)
    if len(events):
        d.summary = judged_summary(events, d.n_strides, d.tol_rad, d.skip_s)
    if not len(events) or not len(runs):
        return d
    lv_by_run = levels_by_run(man)
    if lv_by_run:
        d.levels = hysteresis.level_table(events, runs, lv_by_run, _step_size(man), LEVEL_N_LAST, LEVEL_TOL)
        if len(d.levels):
            d.has_levels = True
            d.transitions = hysteresis.detect_transitions(d.levels)
    params = [c[len("sweep."):] for c in runs.columns if c.startswith("sweep.")]
    if "clamp_target_delta_13" in runs and "release_t" in runs and runs["release_t"].notna().any() and params:
        d.pairs = hysteresis.return_map_pairs(events, runs, params[0])
        d.fixed_points = hysteresis.fixed_point_table(d.pairs, d.option("bandwidth_rad", 0.15))
        d.has_map = True
    return d


def judged_summary(events: pd.DataFrame, n_strides: int, tol: float, skip_s: float) -> pd.DataFrame:
    """analysis.gait_summary per run, with what the report says of every run filled in: ``strides_judged``
    (the RH landings after ``skip_s`` the settling rule looked at: the last ``n_strides``, or all of them
    when there are fewer) and, for a run with fewer landings than the rule needs, Δ13 and its spread over
    those it has (it stays unsettled). The headline, the verdict, the tables and the figures all read
    these numbers."""
    s = analysis.gait_summary(events, n_strides=n_strides, tol=tol, skip_s=skip_s)
    if not len(s):
        return s
    s["strides_judged"] = np.minimum(s["landings_limb3"].to_numpy(int), n_strides)
    groups = dict(tuple(events.groupby("run_id"))) if "run_id" in events else {"": events}
    for k in s.index[s["delta_13"].isna() & (s["landings_limb3"] > 0)]:
        ev = groups[s.at[k, "run_id"]]
        tail = ev[(ev["limb"] == 3) & (ev["t"] >= skip_s)]["delta_13"].to_numpy(float)
        m = analysis.circ_mean(tail)
        s.at[k, "delta_13"] = m
        s.at[k, "spread"] = float(np.abs(analysis.circ_diff(tail, m)).max())
    return s


# ---- helpers ---------------------------------------------------------------------------------

def _f(x: float, nd: int = 2) -> str:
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
        return f"{_f(m, 3)} {unit} ({what})"
    return f"{_f(m, 3)} {unit} (range {_f(lo, 3)}–{_f(hi, 3)}, n = {len(vals)} {what})"


def _fmt_values(vals) -> str:
    vals = sorted({round(float(v), 6) for v in vals})
    return ", ".join(_g(v) for v in vals)


def _reason_kind(reason) -> str:
    r = str(reason or "").strip()
    return r.split(":", 1)[0].strip() if r else "unknown"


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


def _gait_of(value: float) -> str:
    return analysis.gait_label(value) if value == value else "other"


def run_sentence(d: StudyData, o: dict) -> str:
    """One sentence on a free run: settled, unsettled (with the spread) or fell."""
    has_start = o.get("initial") is not None and o["initial"] == o["initial"]
    start = ""
    if has_start:
        g0 = _gait_of(float(o["initial"]))
        start = f"from Δ13₀ = {_f(o['initial'])}{f' ({g0})' if g0 != 'other' else ''} "
    if o["fell"]:
        return f"The run {start}ended early: {o['reason']}."
    if o["settled"]:
        g = o.get("gait") or _gait_of(o["value"])   # the table's gait (asymmetric when a pair is not in antiphase)
        ref = f" (paper {GAIT_DELTA_13[g]})" if g in GAIT_DELTA_13 else ""
        return (f"The run {start}settles at Δ13 = {_f(o['value'], 3)} rad (spread {_f(o['spread'], 3)} rad over the "
                f"last {o['strides']} RH strides): {g}{ref}.")
    n = d.n_strides
    if o["short"]:
        return (f"The run {start}reaches Δ13 {_f(o['value'], 3)} rad, not yet settled after {o['t_end']:g} s: only "
                f"{o['strides']} RH landings after {d.skip_s:g} s, fewer than the {n} strides the settling rule "
                f"needs (spread {_f(o['spread'], 3)} rad over them).")
    if o["value"] == o["value"]:
        return (f"The run {start}reaches Δ13 {_f(o['value'], 3)} rad, not yet settled after {o['t_end']:g} s "
                f"(spread {_f(o['spread'], 3)} rad over the last {n} strides; settled means within "
                f"{d.tol_rad:g} rad).")
    return f"The run {start}has no RH landing after {d.skip_s:g} s."


def _gait_evidence(d: StudyData) -> dict[str, _GaitEvidence]:
    ev = {g: _GaitEvidence() for g in GAIT_DELTA_13}
    # free runs
    for o in free_run_outcomes(d):
        g0 = _gait_of(float(o["initial"])) if o.get("initial") is not None and o["initial"] == o["initial"] else ""
        if o["fell"]:
            if g0 in ev:
                ev[g0].departures.append(f"the start at Δ13₀ = {_f(o['initial'])} fell")
            continue
        if o["value"] != o["value"]:
            continue
        g = _gait_of(o["value"])
        if o["settled"]:
            if g in ev:
                ev[g].settled.append((o["value"], "settled run"))
            if g0 in ev and g0 != g:
                ev[g0].departures.append(f"the start at Δ13₀ = {_f(o['initial'])} settled at {_f(o['value'])} ({g})")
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
                g0 = _gait_of(float(r["initial_delta_13"]))
                if g0 in ev:
                    ev[g0].departures.append(f"the ramp from Δ13₀ = {_f(r['initial_delta_13'])} fell")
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
        sentence = f"{g.capitalize()}: Δ13 settles at {_f(m)} rad (paper {target}; {verdict}, {dev:+.2f} rad)."
        return _row(q, ours, verdict, m, sentence)
    if e.unsettled:
        vals = [u[0] for u in e.unsettled]
        spread = max(u[1] for u in e.unsettled)
        m = _spread(vals)[0]
        if len(vals) == 1:
            t_end, n = e.unsettled[0][3], e.unsettled[0][4]
            ours = (f"{_f(m, 3)} rad, not yet settled after {t_end:g} s (spread {_f(spread, 3)} rad over the last "
                    f"{n} strides)")
        else:
            ours = (f"{_f(m, 3)} rad (n = {len(vals)}), not settled (spread up to {_f(spread, 3)} rad, tolerance "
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
        ours = (f"{sym} ≈ {_f(at)} (Δ13 {_f(tr['delta_before'].mean())} → {_f(tr['delta_after'].mean())}; "
                f"{tr['run_id'].nunique()} of {n_runs} {direction} ramp(s)); {dev:+.2f} from the paper")
        return _row(q, ours, verdict, at, f"{name} at {sym} ≈ {_f(at)} on the {direction} ramp"
                                          f"{'s' if tr['run_id'].nunique() > 1 else ''} (paper {target}).")
    if not n_runs:
        return _not_measured(q, f"no {direction} ramp of f")
    rng = f"{_g(lv['value'].min())}–{_g(lv['value'].max())}"
    settled = lv[lv["settled"]]
    if len(settled) < 0.5 * len(lv):
        spread = float(lv["spread"].max())
        return _row(q, f"no jump seen, but {len(lv) - len(settled)} of {len(lv)} levels over {sym} {rng} did not "
                       f"settle (spread up to {_f(spread, 3)} rad)", UNSETTLED, None,
                    f"{name}: the {direction} ramp's levels did not settle (spread up to {_f(spread, 3)} rad).")
    _, lo, hi = _spread(settled["delta_13"])
    return _row(q, f"no {name} jump on {n_runs} {direction} ramp(s) over {sym} {rng} (Δ13 {_f(lo)}–{_f(hi)})",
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
            parts.append(f"stable at f = {_g(v)} (Δ13* {_f(r['delta_13'])}, P′ {_f(r['slope'])} ± "
                         f"{_f(r['slope_se'])})")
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
                parts.append(f"{dirn}: no jump (Δ13 {_f(a)}–{_f(b)})")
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
                and _gait_of(float(r.get("initial_delta_13") or float("nan"))) == "pace"]
        return _not_measured(q, "no run held pace" + (f"; {len(fell)} pace start(s) fell" if fell else ""))
    if lv["value"].nunique() < 2:
        return _not_measured(q, f"pace only at f = {_fmt_values(lv['value'])}")
    m, a, b = _spread(lv["delta_13"])
    change = b - a
    verdict = WITHIN if change <= tol else OUTSIDE
    ours = (f"Δ13 {_f(a)}–{_f(b)} rad over f {_g(lv['value'].min())}–{_g(lv['value'].max())} "
            f"(changes by {_f(change)} rad)")
    return _row(q, ours, verdict, change, f"Pace: Δ13 {_f(a)}–{_f(b)} rad across f (paper: barely changes).")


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
        u = f"up f ≈ {_f(up['at'].mean())}" if len(up) else "up: no jump"
        w = f"down f ≈ {_f(dn['at'].mean())}" if len(dn) else "down: no jump"
        parts.append(f"{parameter_label(p)} {_g(v)}: {u}, {w}")
        if not (len(up) and len(dn) and up["at"].mean() > dn["at"].mean()):
            ok = False
    ours = "; ".join(parts)
    verdict = WITHIN if ok else (UNSETTLED if unsettled else OUTSIDE)
    return _row(q, ours, verdict, None, f"Body parameters: {ours}.")


# ---- the scorecard and the headline ----------------------------------------------------------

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
    return scorecard_frame(score(load(out_dir)))


@dataclass
class Headline:
    study: dict            # name, file, kind, variant, description, git commit, FMUs
    findings: list[str]    # one sentence per measured quantity or free run
    health: list[str]      # runs ok, failed and why, incomplete left out, pending
    status: dict           # verdict -> count
    ok: int = 0
    failed: int = 0
    verdict: str = ""      # the answer to the study's question, in one or two sentences (verdict())
    verdict_kind: str = NOT_MEASURED   # its badge: a quadruped.paper verdict, or FELL


#: The verdict of a run that ended early (a fall, a failure).
FELL = "fell"


def _gait_verdict(o: dict) -> tuple[str, str]:
    """A settled free run against the paper's value of the gait it settled in."""
    g = o["gait"]
    v, spread, n = o["value"], o["spread"], o["strides"]
    how = f"Δ13 = {_f(v, 3)} rad (spread {_f(spread, 3)} rad over the last {n} RH strides)"
    g0 = _gait_of(float(o["initial"])) if o.get("initial") is not None and o["initial"] == o["initial"] else ""
    left = f", having started at the paper's {g0} (Δ13₀ = {_f(o['initial'])})" if g0 in GAIT_DELTA_13 and g0 != g \
        else ""
    if g not in GAIT_DELTA_13:
        what = ("its left-right pairs are not in antiphase, so it is none of the paper's symmetric gaits"
                if g == analysis.ASYMMETRIC else
                "none of the paper's gaits (" + ", ".join(f"{k} {x}" for k, x in GAIT_DELTA_13.items()) + ")")
        return f"Settled at {how}{left}: {what}.", OUTSIDE
    target, tol = TARGETS[f"{g}_delta_13"]
    dev = float(analysis.circ_diff(v, target))
    verdict = WITHIN if abs(dev) <= tol else OUTSIDE
    where = "within" if verdict == WITHIN else f"{abs(dev):.2f} rad {'above' if dev > 0 else 'below'}, outside"
    return f"{g.capitalize()} reached and settled at {how}{left}, {where} the paper's {target} ± {tol:g} rad.", verdict


def _run_verdict(d: StudyData, o: dict) -> tuple[str, str]:
    if o["fell"]:
        return f"The run ended early, at t = {o['t_end']:g} s: {o['reason']}.", FELL
    if o["settled"]:
        return _gait_verdict(o)
    if o["value"] != o["value"]:
        return f"No verdict: no RH landing after {d.skip_s:g} s in {o['t_end']:g} s.", UNSETTLED
    why = (f"only {o['strides']} RH landings after {d.skip_s:g} s, the rule needs {d.n_strides}" if o["short"] else
           f"spread {_f(o['spread'], 3)} rad over the last {o['strides']} RH strides, the rule allows {d.tol_rad:g}"
           if o["spread"] >= d.tol_rad else "Δ13 still drifts")
    g = _gait_of(o["value"])
    near = f", near the paper's {g} ({GAIT_DELTA_13[g]})" if g in GAIT_DELTA_13 else ""
    return (f"Not settled after {o['t_end']:g} s ({why}): Δ13 ≈ {_f(o['value'], 3)} rad{near}; no verdict.",
            UNSETTLED)


def verdict(d: StudyData, rows: list[Row], free: list[dict]) -> tuple[str, str]:
    """The answer to the study's question, first thing a reader sees: (text, badge verdict).

    A single run: the gait it reached and settled in, its Δ13 and spread over the strides the settling
    rule judged, against the paper's value ± tolerance; or why it has no verdict (not settled, fell).
    A study measuring paper quantities (ramps, return maps, nested): each of its own quantities' sentence
    and verdict. Several free runs: how many settled in which gait."""
    if len(free) == 1 and d.kind in ("single", "grid"):
        return _run_verdict(d, free[0])
    own = [r for r in rows if r.key in _own_quantities(d) and r.verdict != NOT_MEASURED]
    if own:
        kinds = {r.verdict for r in own}
        kind = OUTSIDE if OUTSIDE in kinds else UNSETTLED if UNSETTLED in kinds else WITHIN
        return " ".join(f"{r.sentence.rstrip('.')}: {r.verdict}." for r in own), kind
    if free:
        counts = Counter(o["gait"] if o["settled"] else ("fell" if o["fell"] else "unsettled") for o in free)
        parts = [f"{n} {g}" for g, n in counts.most_common()]
        settled = sum(n for g, n in counts.items() if g not in ("fell", "unsettled"))
        return f"{settled} of {len(free)} runs settled: " + ", ".join(parts) + ".", NOT_MEASURED
    return "No paper quantity could be measured from these runs.", NOT_MEASURED


def _study_table(man: dict) -> dict:
    """The [study] table of the variant that ran: the file's, with [quick.study] over it for a quick run."""
    txt = man.get("study_text", "")
    try:
        import tomllib
        data = tomllib.loads(txt) if txt else {}
    except Exception:
        return {}
    s = dict(data.get("study", {}))
    if man.get("quick"):
        s.update(data.get("quick", {}).get("study", {}))
    return s


def _description(man: dict) -> str:
    return str(_study_table(man).get("description", ""))


def duration_text(d: StudyData) -> str:
    """How long the runs lasted, as configured (the manifest's steps × h) and as run: '10 s' or
    'until Δ13 settles, at most 15 s (ran 8.4 s)'."""
    cfgs = [r.get("config", {}) for r in d.manifest.get("runs", [])]
    durations = sorted({round(c["steps"] * c["step_size_s"], 9) for c in cfgs if "steps" in c})
    if not durations:
        return ""
    until = any(o.get("options", {}).get("stop_when_settled") for c in cfgs for o in c.get("observers", []))
    span = f"{durations[0]:g} s" if len(durations) == 1 else f"{durations[0]:g}–{durations[-1]:g} s"
    text = f"until Δ13 settles, at most {span}" if until else span + (" per run" if len(cfgs) > 1 else "")
    ran = d.runs["sim_time_s"].dropna() if "sim_time_s" in d.runs else pd.Series(dtype=float)
    if len(ran) == 1 and (until or float(ran.iloc[0]) < durations[0] - 1e-9):
        text += f" (ran {float(ran.iloc[0]):g} s)"
    return text


def health_lines(d: StudyData) -> tuple[list[str], int, int]:
    r = d.runs
    ok = int((r["status"] == "ok").sum()) if len(r) else 0
    failed = r[r["status"] != "ok"] if len(r) else r
    total = d.n_manifest_runs
    lines = [f"{total} run{'s' if total != 1 else ''}: {ok} ok, {len(failed)} failed"]
    if len(failed):
        kinds = Counter(_reason_kind(x) for x in failed["reason"])
        lines[0] += " (" + ", ".join(f"{k}: {n}" for k, n in kinds.most_common()) + ")"
        for _, f in failed.head(5).iterrows():
            lines.append(f"failed {f['run_id']}: {str(f['reason'])[:200]}")
    if d.incomplete:
        lines.append(f"{len(d.incomplete)} incomplete run(s) left out (rerun the study to recompute them): "
                     + "; ".join(f"run {rid} ({why})" for rid, why in d.incomplete.items()))
    pending = total - len(r) - len(d.incomplete)
    if pending > 0:
        lines.append(f"{pending} run(s) not run yet (`cosim run` the study again to complete it)")
    return lines, ok, len(failed)


def _own_quantities(d: StudyData) -> set[str]:
    """The quantities a study of this kind is meant to measure."""
    if d.nested_parameters:
        return {FIG8.key}
    if d.has_map:
        return {"trot_stable_f", "walk_stable_f"}
    if d.has_levels and d.sweep == "body.f":
        return {"trot_to_walk_f", "walk_to_trot_f"}
    if d.has_levels and d.sweep == "controller.beta":
        return {"beta_hysteresis"}
    return set()


def headline(d: StudyData, rows: list[Row] | None = None) -> Headline:
    rows = score(d) if rows is None else rows
    man = d.manifest
    fmus = [f"{v.get('unit', '?')}: {Path(v.get('path', '?')).name} (sha256 {k[:12]})"
            for k, v in man.get("fmus", {}).items()]
    study = {"name": d.name, "file": man.get("study_file", ""), "kind": d.kind, "variant": d.variant,
             "description": _description(man), "duration": duration_text(d),
             "git commit": str(man.get("git_commit", "?")),
             "FMUs": "; ".join(fmus) or "none", "swept": parameter_label(d.sweep) if d.sweep else "",
             "analysis": (f"Δ13 {READING_TEXT[d.delta_13_reading]} (delta_13_reading = \"{d.delta_13_reading}\"); "
                          f"a run has settled when its last {d.n_strides} RH landings after {d.skip_s:g} s lie "
                          f"within {d.tol_rad:g} rad of their mean"
                          + (f"; a ramp level when its last {LEVEL_N_LAST} RH landings lie within {LEVEL_TOL:g} rad"
                             if d.has_levels else ""))}
    findings = []
    free = free_run_outcomes(d) if len(d.events) else []
    if free and d.kind in ("single", "grid"):
        findings += [run_sentence(d, o) for o in free[:6]]
        if len(free) > 6:
            findings.append(f"… and {len(free) - 6} more runs (table “Runs and gaits”).")
        skip = {"trot_delta_13", "walk_delta_13", "pace_delta_13"} if len(free) <= 6 else set()
    else:
        skip = set()
    findings += [r.sentence for r in rows if r.verdict != NOT_MEASURED and r.sentence and r.key not in skip]
    own = _own_quantities(d)
    for r in rows:   # what this kind of study is for, but could not measure: say so, and why
        if r.key in own and r.verdict == NOT_MEASURED:
            findings.append(f"Not measured: {r.quantity}: {r.ours.strip('— ()')}.")
    if not findings:
        findings.append("No paper quantity could be measured from these runs.")
    findings = [f[:1].upper() + f[1:] for f in findings]
    health, ok, failed = health_lines(d)
    status = Counter(r.verdict for r in rows)
    text, kind = verdict(d, rows, free)
    return Headline(study, findings, health, dict(status), ok, failed, text, kind)
