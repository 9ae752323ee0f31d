"""The headline and the verdict of a study's report: which study it is, the answer to its question
(the verdict), what it found (one sentence per measured quantity or per free run) and the runs'
health. It says in sentences what the scorecard (quadruped.scorecard) measured, on the data
quadruped.study_data loaded.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import analysis
from .paper import FIG8, GAIT_DELTA_13, NOT_MEASURED, OUTSIDE, READING_TEXT, TARGETS, UNSETTLED, WITHIN, parameter_label
from .scorecard import Row, fixed, free_run_outcomes, gait_of, run_sentence, score
from .study_data import LEVEL_N_LAST, LEVEL_TOL, StudyData


def _reason_kind(reason) -> str:
    r = str(reason or "").strip()
    return r.split(":", 1)[0].strip() if r else "unknown"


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
    how = f"Δ13 = {fixed(v, 3)} rad (spread {fixed(spread, 3)} rad over the last {n} RH strides)"
    g0 = gait_of(float(o["initial"])) if o.get("initial") is not None and o["initial"] == o["initial"] else ""
    left = f", having started at the paper's {g0} (Δ13₀ = {fixed(o['initial'])})" if g0 in GAIT_DELTA_13 and g0 != g \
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
    landings = f"{o['strides']} RH landing{'' if o['strides'] == 1 else 's'}"
    why = (f"only {landings} after {d.skip_s:g} s, the rule needs {d.n_strides}" if o["short"] else
           f"spread {fixed(o['spread'], 3)} rad over the last {o['strides']} RH strides, the rule allows {d.tol_rad:g}"
           if o["spread"] >= d.tol_rad else "Δ13 still drifts")
    g = gait_of(o["value"])
    near = f", near the paper's {g} ({GAIT_DELTA_13[g]})" if g in GAIT_DELTA_13 else ""
    return (f"Not settled after {o['t_end']:g} s ({why}): Δ13 ≈ {fixed(o['value'], 3)} rad{near}; no verdict.",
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
