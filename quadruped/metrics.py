"""Metrics: named functions of a run, or of a few runs, for sensitivity analysis and calibration.

A study declares a metric as a table, e.g.

    trot = {metric = "attractor", "body.f" = 2.0, delta_13 = 3.1}

``metric`` names the kind; keys with a dot ("unit.name", composites of quadruped.parameters, the
virtual "controller.beta") fix parameters of the metric's runs; the other keys are the kind's
options; ``missing`` (any kind) is the number a sensitivity analysis uses where the metric cannot be
measured (a fall, no transition; e.g. the ramp's end for a transition that did not happen, a
censored value). Each kind has a **protocol** (the runs it needs, as study-kind fragments: single, ramp,
return_map, so they are ordinary runs of the study machinery; runs that several metrics need are run
once) and a **value** computed from their results by the same analysis code the reports use
(quadruped.analysis, quadruped.hysteresis), with its own uncertainty (:class:`MetricValue`: the
spread over the strides it was read from, whether it settled, and why not).

Protocols are long enough for the slow dynamics (issue 23: near the walk branch Δ13 drifts 0.003 to
0.009 rad a stride): an attractor runs until the settling rule says settled or until its cap, a ramp
dwells as long as the Fig. 5 study's levels, a return map releases for 10 s.

| kind | protocol (simulated time) | value |
|---|---|---|
| attractor | one run from Δ13 = delta_13 until settled (analysis.convergence over n_strides = 10 RH landings after after_s = 10 s, tol_rad 0.05), at least min_s, at most duration_s (60 s) | the circular mean of the last n_strides; unsettled when it did not settle, or (``symmetric``) when the left-right pairs are not in antiphase (analysis.in_antiphase); NaN if the run failed |
| survives | the same run as an attractor (the same options) | 1 if it did not fail (and its Δ13 lies in ``window`` when given), else 0 |
| transition | a staircase ramp of ``parameter`` (body.f) over ``range`` (steps of ``step``, dwell_s 8 s, settle_s 15 s) from delta_13 | the parameter value at its first walk/trot transition of ``sense`` (falls going up, rises going down) by hysteresis.detect_transitions (a jump of >= 0.2 rad that stays 3 levels); NaN if none |
| hysteresis | the two ramps of an up and a down transition (``up``, ``down``: their ranges; delta_13_up, delta_13_down) | 1 if both transitions are found and the up one lies at the larger f, else 0 |
| gait_switch | two attractor runs: ``first`` and ``second`` (each {gait, delta_13, and 'unit.name' parameters}) | 1 if each settles, symmetric, in its gait's window (paper.GAIT_WINDOWS), else 0 |
| fixed_points | clamp-and-release at ``parameter`` = ``at`` (body.f) and Δ13 = ``targets`` (clamp_s 3 s + release_s 10 s each) | ``statistic``: nearest_stable (the stable fixed point nearest ``near``), count_stable (in the walk/trot band), pattern (1 if stable-unstable-stable in the band, else 0) |
| beta_slope | two attractor runs at ``beta`` = [β1, β2] from delta_13 | dΔ13/dβ (rad per unit β) between them |
| final | one run of duration_s | the last recorded value of ``variable`` ('unit.var') |

Costs are in simulated seconds (``cost_s``, the caps: an attractor that settles early costs less);
one simulated second costs about 0.7 s of one core with the Exudyn body and about 0.15 s with the
compiled twin (body_numba; docs/body.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pandas as pd

from . import analysis, hysteresis
from .paper import GAIT_DELTA_13, GAIT_WINDOWS, TARGETS, WALK_TROT_BAND

#: keys of every metric: its kind, and (sensitivity analysis only) the value that stands for "not
#: measurable", e.g. the end of a ramp's range for a transition that did not happen (censored)
_COMMON = {"metric", "missing"}


@dataclass(frozen=True)
class MetricSpec:
    name: str
    kind: str
    options: dict[str, Any]
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MetricValue:
    """A metric's value with its uncertainty: ``spread`` (rad; the largest circular deviation over the
    strides it was read from, NaN where it has none), whether it ``settled`` (an unsettled value is its
    own outcome, never a hit), and a ``note`` saying why not (a fall, asymmetric, no transition)."""
    value: float
    spread: float = math.nan
    settled: bool = True
    note: str = ""


@dataclass(frozen=True)
class Kind:
    options: dict[str, tuple[type | tuple, Any]]   # name -> (type, default; REQUIRED if required)
    protocol: Callable[[MetricSpec], list[dict]]
    #: value(spec, runs' rows, runs' tables ({"events": ..., "timeseries": ...}), runs' RunConfigs)
    value: Callable[[MetricSpec, list[pd.Series], list[dict], list], MetricValue | float]
    cost: Callable[[MetricSpec], float]
    doc: str


REQUIRED = object()
NUM = (int, float)


class MetricError(ValueError):
    """A bad metric table; ``field`` names the key."""

    def __init__(self, fld: str, message: str):
        self.field, self.message = fld, message
        super().__init__(f"{fld}: {message}")


# ---------------------------------------------------------------- helpers on results

def _limb3(events: pd.DataFrame, t0: float = 0.0) -> np.ndarray:
    if not len(events):
        return np.array([])
    e = events[(events["limb"] == 3) & (events["t"] >= t0)]
    return e["delta_13"].to_numpy()


def _events(tables: list[dict]) -> list[pd.DataFrame]:
    return [t.get("events", pd.DataFrame()) for t in tables]


def _attractor_of(run: pd.Series, events: pd.DataFrame, o: dict) -> MetricValue:
    """The settled Δ13 of one attractor run (the attractor kind's value)."""
    if run["status"] != "ok":
        return MetricValue(math.nan, note=str(run.get("reason", "failed")).split(":")[0])
    ev = events[events["t"] >= float(o["after_s"])] if len(events) else events
    n, tol = int(o["n_strides"]), float(o["tol_rad"])
    d = _limb3(ev)
    if len(d) < n:
        return MetricValue(math.nan, note=f"{len(d)} right-hindlimb landings after {o['after_s']:g} s")
    c = analysis.convergence(d, n, tol)
    note = "" if c.converged else f"did not settle (spread {c.spread:.3f} rad, drift {c.drift:+.4f} rad/stride)"
    settled = c.converged
    if o.get("symmetric", True) and settled:
        s = analysis.gait_summary(ev, n_strides=n, tol=tol).iloc[0]
        if not s["antiphase"]:
            settled, note = False, (f"asymmetric: Δ12 {s['delta_12']:.2f}, Δ34 {s['delta_34']:.2f}, duty factors "
                                    f"{s['duty_factor_1']:.2f} {s['duty_factor_2']:.2f} {s['duty_factor_3']:.2f} "
                                    f"{s['duty_factor_4']:.2f}")
    return MetricValue(c.value, c.spread, settled, note)


# ---------------------------------------------------------------- kinds

def _single(spec: MetricSpec, duration: float, delta: float | None, timeseries=()) -> dict:
    frag = {"study": {"kind": "single", "duration_s": float(duration)},
            "record": {"timeseries": list(timeseries), "motion": False}}
    if delta is not None:
        frag["initial"] = {"delta_13": float(delta)}
    return frag


def _until_settled(spec_options: dict, delta: float, fixed: dict | None = None) -> dict:
    """An attractor run: single, from ``delta``, until settled (the cap is duration_s)."""
    o = spec_options
    frag = {"study": {"kind": "single", "duration_s": float(o["duration_s"]), "until_settled": True,
                      "settle_min_s": float(o["min_s"])},
            "analysis": {"n_strides": int(o["n_strides"]), "tol_rad": float(o["tol_rad"]),
                         "skip_s": float(o["after_s"])},
            "record": {"timeseries": [], "motion": False}, "initial": {"delta_13": float(delta)}}
    if fixed:
        frag["fixed"] = dict(fixed)
    return frag


_ATTRACTOR_OPTIONS = {"delta_13": (NUM, REQUIRED), "duration_s": (NUM, 60.0), "n_strides": (int, 10),
                      "tol_rad": (NUM, 0.05), "after_s": (NUM, 10.0), "min_s": (NUM, 0.0), "symmetric": (bool, True)}


def _attractor_protocol(spec):
    return [_until_settled(spec.options, spec.options["delta_13"])]


def _attractor_value(spec, runs, tables, configs):
    return _attractor_of(runs[0], _events(tables)[0], spec.options)


def _survives_value(spec, runs, tables, configs):
    if runs[0]["status"] != "ok":
        return MetricValue(0.0, note=str(runs[0].get("reason", "failed")).split(":")[0])
    win = spec.options.get("window")
    if win:
        d = _limb3(_events(tables)[0])
        if not len(d):
            return MetricValue(0.0, note="no landing")
        last = analysis.circ_mean(d[-int(spec.options["n_strides"]):])
        lo, hi = win
        return MetricValue(1.0 if lo <= last <= hi else 0.0)
    return MetricValue(1.0)


def _ramp_fragment(parameter: str, a: float, b: float, step: float, dwell_s: float, settle_s: float,
                   delta: float) -> dict:
    direction = "up" if b > a else "down"
    return {"study": {"kind": "ramp"}, "record": {"timeseries": [], "motion": False},
            "ramp": {"parameter": parameter, direction: [float(a), float(b)], "mode": "staircase",
                     "step": float(step), "dwell_s": float(dwell_s), "settle_s": float(settle_s),
                     "initial_delta_13": [float(delta)]}}


def _ramp_cost(a: float, b: float, step: float, dwell_s: float, settle_s: float) -> float:
    return settle_s + dwell_s * (math.floor(abs(b - a) / step + 1e-9) + 1)


def _transition_protocol(spec):
    o = spec.options
    a, b = o["range"]
    return [_ramp_fragment(o["parameter"], a, b, o["step"], o["dwell_s"], o["settle_s"], o["delta_13"])]


def _first_transition(run, ev, cfg, a: float, b: float, sense: str) -> tuple[float, str]:
    """The parameter value of the first walk/trot transition of ``sense`` on one ramp, and a note."""
    if run["status"] != "ok":
        return math.nan, str(run.get("reason", "failed")).split(":")[0]
    if not len(ev):
        return math.nan, "no landing"
    lv = hysteresis.level_table(ev, pd.DataFrame([run]), {run["run_id"]: cfg.info["levels"]}, cfg.step_size_s)
    tr = hysteresis.detect_transitions(lv)
    lo, hi = WALK_TROT_BAND
    ok = tr[(tr["sense"] == sense) & tr["delta_before"].between(lo, hi) & tr["delta_after"].between(lo, hi)] \
        if len(tr) else tr
    if len(ok):
        return float(ok["at"].iloc[0]), ""
    unsettled = len(lv) and (~lv[~lv["settle"]]["settled"]).mean() > 0.5
    return math.nan, "most levels did not settle" if unsettled else "no jump that stays"


def _transition_value(spec, runs, tables, configs):
    a, b = spec.options["range"]
    sense = spec.options.get("sense") or ("falls" if b > a else "rises")
    at, note = _first_transition(runs[0], _events(tables)[0], configs[0], a, b, sense)
    return MetricValue(at, settled=note != "most levels did not settle", note=note)


def _hysteresis_protocol(spec):
    o = spec.options
    return [_ramp_fragment(o["parameter"], *o["up"], o["step"], o["dwell_s"], o["settle_s"], o["delta_13_up"]),
            _ramp_fragment(o["parameter"], *o["down"], o["step"], o["dwell_s"], o["settle_s"], o["delta_13_down"])]


def _hysteresis_value(spec, runs, tables, configs):
    o = spec.options
    ev = _events(tables)
    up, nu = _first_transition(runs[0], ev[0], configs[0], *o["up"], "falls")
    dn, nd = _first_transition(runs[1], ev[1], configs[1], *o["down"], "rises")
    found = math.isfinite(up) and math.isfinite(dn) and up > dn
    note = "" if found else "; ".join(x for x in (f"up: {nu}" if nu else "", f"down: {nd}" if nd else "",
                                                   "the up jump is not at the larger f" if math.isfinite(up) and
                                                   math.isfinite(dn) and not up > dn else "") if x)
    return MetricValue(1.0 if found else 0.0, note=note)


def _gait_switch_protocol(spec):
    o = spec.options
    base = {k: v for k, v in o.items() if k in _ATTRACTOR_OPTIONS and k != "delta_13"}
    out = []
    for side in ("first", "second"):
        s = o[side]
        out.append(_until_settled({**{k: d for k, (_, d) in _ATTRACTOR_OPTIONS.items() if d is not REQUIRED},
                                   **base}, s["delta_13"], {k: v for k, v in s.items() if "." in k}))
    return out


def _gait_switch_value(spec, runs, tables, configs):
    o = spec.options
    opts = {**{k: d for k, (_, d) in _ATTRACTOR_OPTIONS.items() if d is not REQUIRED},
            **{k: v for k, v in o.items() if k in _ATTRACTOR_OPTIONS}}
    notes, hits = [], 0
    for side, run, ev in zip(("first", "second"), runs, _events(tables)):
        mv = _attractor_of(run, ev, opts)
        gait = o[side]["gait"]
        lo, hi = GAIT_WINDOWS[gait]
        if mv.settled and math.isfinite(mv.value) and lo <= mv.value < hi:
            hits += 1
        else:
            notes.append(f"{side}: {mv.value:.2f}" + (f" ({mv.note})" if mv.note else "") + f", not {gait}")
    return MetricValue(1.0 if hits == 2 else 0.0, note="; ".join(notes))


def _fixed_protocol(spec):
    o = spec.options
    return [{"study": {"kind": "return_map"}, "record": {"timeseries": [], "motion": False},
             "return_map": {"parameter": o["parameter"], "values": [float(o["at"])],
                            "clamp_delta_13": [float(x) for x in o["targets"]], "clamp_gain": float(o["gain"]),
                            "clamp_s": float(o["clamp_s"]), "release_s": float(o["release_s"])}}]


def _fixed_value(spec, runs, tables, configs):
    o = spec.options
    events = _events(tables)
    rdf = pd.DataFrame(runs)
    ev = pd.concat([e for e in events if len(e)], ignore_index=True) if any(len(e) for e in events) else pd.DataFrame()
    failed = int((rdf["status"] != "ok").sum())
    if not len(ev):
        return MetricValue(math.nan, note="no landing")
    pairs = hysteresis.return_map_pairs(ev, rdf[rdf["status"] == "ok"], None)
    fps = hysteresis.fixed_points(pairs["x"].to_numpy(), pairs["y"].to_numpy(), float(o["bandwidth_rad"]),
                                  min_points=int(o["min_points"]))
    lo, hi = WALK_TROT_BAND
    band = sorted((fp for fp in fps if lo <= fp.x <= hi), key=lambda fp: fp.x)
    note = f"{failed} of {len(rdf)} releases fell" if failed else ""
    st = o["statistic"]
    if st == "count_stable":
        return MetricValue(float(sum(fp.stable for fp in band)), note=note)
    if st == "pattern":
        flags = [fp.stable for fp in band]
        found = any(flags[k:k + 3] == [True, False, True] for k in range(len(flags)))
        return MetricValue(1.0 if found else 0.0, note=note or ("" if found else f"{len(band)} fixed points in the band"))
    stable = [fp for fp in band if fp.stable]
    if not stable:
        return MetricValue(math.nan, note=note or "no stable fixed point in the band")
    near = float(o["near"])
    best = min(stable, key=lambda fp: abs(float(analysis.circ_diff(fp.x, near))))
    return MetricValue(best.x, spread=2 * best.slope_se, note=note)


def _beta_protocol(spec):
    o = spec.options
    return [_until_settled(o, o["delta_13"], {"controller.beta": float(b)}) for b in o["beta"]]


def _beta_value(spec, runs, tables, configs):
    a, b = (_attractor_of(r, e, spec.options) for r, e in zip(runs, _events(tables)))
    b1, b2 = spec.options["beta"]
    if not (math.isfinite(a.value) and math.isfinite(b.value)):
        return MetricValue(math.nan, note=a.note or b.note)
    return MetricValue(float(analysis.circ_diff(b.value, a.value)) / (b2 - b1),
                       settled=a.settled and b.settled, note=a.note or b.note)


def _final_protocol(spec):
    o = spec.options
    frag = _single(spec, o["duration_s"], None, [o["variable"]])
    frag["record"]["at_end"] = True
    return [frag]


def _final_value(spec, runs, tables, configs):
    run, ts = runs[0], tables[0].get("timeseries", pd.DataFrame())
    if run["status"] != "ok" or not len(ts) or spec.options["variable"] not in ts:
        return MetricValue(math.nan, note="failed" if run["status"] != "ok" else "not recorded")
    return MetricValue(float(ts[spec.options["variable"]].iloc[-1]))


_RAMP_OPTIONS = {"parameter": (str, "body.f"), "step": (NUM, 0.2), "dwell_s": (NUM, 8.0), "settle_s": (NUM, 15.0)}

KINDS: dict[str, Kind] = {
    "attractor": Kind(dict(_ATTRACTOR_OPTIONS), _attractor_protocol, _attractor_value,
                      lambda s: float(s.options["duration_s"]), "the settled Δ13 from a start"),
    "survives": Kind({**_ATTRACTOR_OPTIONS, "window": (list, None)}, _attractor_protocol, _survives_value,
                     lambda s: float(s.options["duration_s"]),
                     "1 if a start does not fall (and ends in the window), else 0"),
    "transition": Kind({"delta_13": (NUM, REQUIRED), "range": (list, REQUIRED), "sense": (str, ""), **_RAMP_OPTIONS},
                       _transition_protocol, _transition_value,
                       lambda s: _ramp_cost(*s.options["range"], s.options["step"], s.options["dwell_s"],
                                            s.options["settle_s"]),
                       "the parameter value of the first walk/trot transition of a ramp (a jump that stays)"),
    "hysteresis": Kind({"up": (list, REQUIRED), "down": (list, REQUIRED), "delta_13_up": (NUM, REQUIRED),
                        "delta_13_down": (NUM, REQUIRED), **_RAMP_OPTIONS},
                       _hysteresis_protocol, _hysteresis_value,
                       lambda s: sum(_ramp_cost(*s.options[k], s.options["step"], s.options["dwell_s"],
                                                s.options["settle_s"]) for k in ("up", "down")),
                       "1 if an up and a down ramp each have their transition, the up one at the larger value"),
    "gait_switch": Kind({"first": (dict, REQUIRED), "second": (dict, REQUIRED),
                         **{k: v for k, v in _ATTRACTOR_OPTIONS.items() if k != "delta_13"}},
                        _gait_switch_protocol, _gait_switch_value, lambda s: 2 * float(s.options["duration_s"]),
                        "1 if two starts settle in their two gaits (e.g. trot at β = 0.745, walk at 0.756)"),
    "fixed_points": Kind({"at": (NUM, REQUIRED), "targets": (list, REQUIRED), "parameter": (str, "body.f"),
                          "statistic": (str, "nearest_stable"), "near": (NUM, math.pi), "gain": (NUM, 40.0),
                          "clamp_s": (NUM, 3.0), "release_s": (NUM, 10.0), "bandwidth_rad": (NUM, 0.1),
                          "min_points": (int, 6)},
                         _fixed_protocol, _fixed_value,
                         lambda s: len(s.options["targets"]) * (s.options["clamp_s"] + s.options["release_s"]),
                         "fixed points of a clamp-and-release return map"),
    "beta_slope": Kind({**_ATTRACTOR_OPTIONS, "beta": (list, REQUIRED)},
                       _beta_protocol, _beta_value, lambda s: 2 * float(s.options["duration_s"]),
                       "dΔ13/dβ between two settled runs"),
    "final": Kind({"variable": (str, REQUIRED), "duration_s": (NUM, REQUIRED)},
                  _final_protocol, _final_value, lambda s: float(s.options["duration_s"]),
                  "the last recorded value of a variable"),
}

STATISTICS = ("nearest_stable", "count_stable", "pattern")


def _two_numbers(where: str, key: str, v) -> None:
    if len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, NUM) for x in v) or v[0] == v[1]:
        raise MetricError(f"{where}.{key}", f"must be two different numbers, got {v!r}")


def parse_metric(name: str, table: Any, where: str) -> MetricSpec:
    """A metric table of a study, checked: its kind, its options (types, defaults), its parameters."""
    if not isinstance(table, dict):
        raise MetricError(where, f"must be a table like {{metric = \"attractor\", ...}}, got {table!r}")
    kind = table.get("metric")
    if kind not in KINDS:
        raise MetricError(f"{where}.metric", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    k = KINDS[kind]
    options, params = {}, {}
    if "missing" in table:
        m = table["missing"]
        if isinstance(m, bool) or not isinstance(m, NUM) or not math.isfinite(m):
            raise MetricError(f"{where}.missing", f"must be a finite number, got {m!r}")
        options["missing"] = float(m)
    for key, v in table.items():
        if key in _COMMON:
            continue
        if "." in key:
            params[key] = v
            continue
        if key not in k.options:
            from cosim.suggest import unknown
            raise MetricError(f"{where}.{key}", unknown(f"option of a {kind} metric", key, k.options)
                              + "; or 'UNIT.NAME' parameters")
        want = k.options[key][0]
        if (isinstance(v, bool) and want is not bool) or not isinstance(v, want):
            raise MetricError(f"{where}.{key}", f"must be {want if isinstance(want, type) else 'a number'}, got {v!r}")
        options[key] = v
    for key, (_, default) in k.options.items():
        if key not in options:
            if default is REQUIRED:
                raise MetricError(f"{where}.{key}", f"missing (a {kind} metric needs it)")
            options[key] = default
    for key in ("range", "beta", "up", "down"):
        if key in options and options[key] is not None:
            _two_numbers(where, key, options[key])
    if kind == "fixed_points":
        if options["statistic"] not in STATISTICS:
            raise MetricError(f"{where}.statistic", f"must be one of {', '.join(STATISTICS)}")
        if not options["targets"] or any(not isinstance(x, NUM) for x in options["targets"]):
            raise MetricError(f"{where}.targets", "must be a non-empty list of Δ13 values (rad)")
    if kind == "survives" and options["window"] is not None and len(options["window"]) != 2:
        raise MetricError(f"{where}.window", "must be [low, high] (rad)")
    if kind == "gait_switch":
        for side in ("first", "second"):
            s = options[side]
            if s.get("gait") not in GAIT_WINDOWS or not isinstance(s.get("delta_13"), NUM):
                raise MetricError(f"{where}.{side}", f"must be {{gait = one of {', '.join(GAIT_WINDOWS)}, "
                                                     f"delta_13 = a start (rad), and 'UNIT.NAME' parameters}}, "
                                                     f"got {s!r}")
    if "duration_s" in options and "after_s" in options and options["after_s"] >= options["duration_s"]:
        raise MetricError(f"{where}.after_s", f"the landings are read after {options['after_s']:g} s, but the run "
                                              f"lasts duration_s = {options['duration_s']:g} s: nothing would be "
                                              f"read (set after_s below duration_s)")
    if "duration_s" in options and "min_s" in options and options["min_s"] > options["duration_s"]:
        raise MetricError(f"{where}.min_s", f"must not exceed duration_s ({options['duration_s']}), got "
                                            f"{options['min_s']}")
    return MetricSpec(name, kind, options, params)


def protocol(spec: MetricSpec) -> list[dict]:
    """The study fragments of the metric's runs (each a single, ramp or return_map study)."""
    return KINDS[spec.kind].protocol(spec)


def cost_s(spec: MetricSpec) -> float:
    """Simulated seconds the metric's runs take at most."""
    return float(KINDS[spec.kind].cost(spec))


def measure(spec: MetricSpec, runs: list[pd.Series], tables: list[dict[str, pd.DataFrame]],
            configs: list) -> MetricValue:
    """The metric, with its uncertainty, from its runs' rows, tables (events, timeseries) and
    configurations, in protocol order."""
    v = KINDS[spec.kind].value(spec, runs, tables, configs)
    return v if isinstance(v, MetricValue) else MetricValue(float(v))


def value_of(spec: MetricSpec, runs: list[pd.Series], tables: list[dict[str, pd.DataFrame]], configs: list) -> float:
    """The metric's value alone (see :func:`measure`)."""
    return float(measure(spec, runs, tables, configs).value)


#: The paper's targets (Sec. III, Figs. 5-7; values and tolerances of quadruped.paper.TARGETS) as
#: metrics: ``[calibrate] targets = "paper"`` and ``[sensitivity] metrics = "paper"``. The phenomena
#: the paper is about weigh three times a value (issue 23): the f hysteresis (two jumps that stay,
#: the up one at the larger f), the β effect (trot at 0.745 and walk at 0.756) and Fig. 7's
#: stable-unstable-stable triple. At most about 560 s simulated in all (attractors stop when settled).
PHENOMENON_WEIGHT = 3.0
_F_UP, _F_DOWN = [2.2, 3.4], [3.4, 1.8]
PAPER_TARGETS: dict[str, dict[str, Any]] = {
    # Sec. III A 1: trot at low f, walk at high f (Fig. 5a), each from a start near it
    "trot_f2": {"metric": "attractor", "body.f": 2.0, "delta_13": 3.1,
                "value": TARGETS["trot_delta_13"][0], "tol": TARGETS["trot_delta_13"][1]},
    "walk_f3.2": {"metric": "attractor", "body.f": 3.2, "delta_13": 2.7,
                  "value": TARGETS["walk_delta_13"][0], "tol": TARGETS["walk_delta_13"][1]},
    # pace: an attractor (from 0.6) that does not fall for 30 s, at the middle of the f range (one run)
    "pace": {"metric": "attractor", "body.f": 2.6, "delta_13": 0.6, "min_s": 30.0,
             "value": TARGETS["pace_delta_13"][0], "tol": TARGETS["pace_delta_13"][1]},
    "pace_survives": {"metric": "survives", "body.f": 2.6, "delta_13": 0.6, "min_s": 30.0, "value": 1.0, "tol": 0.5},
    # the f-hysteresis (Fig. 5): trot -> walk going up, walk -> trot going down, each a jump that stays
    "trot_to_walk_f": {"metric": "transition", "range": _F_UP, "delta_13": 3.1,
                       "value": TARGETS["trot_to_walk_f"][0], "tol": TARGETS["trot_to_walk_f"][1], "missing": 3.4},
    "walk_to_trot_f": {"metric": "transition", "range": _F_DOWN, "delta_13": 2.7,
                       "value": TARGETS["walk_to_trot_f"][0], "tol": TARGETS["walk_to_trot_f"][1], "missing": 1.8},
    "f_hysteresis": {"metric": "hysteresis", "up": _F_UP, "down": _F_DOWN, "delta_13_up": 3.1, "delta_13_down": 2.7,
                     "value": 1.0, "tol": 0.5, "weight": PHENOMENON_WEIGHT},
    # the beta-hysteresis at f = 2.6 (Fig. 6): only trot at beta = 0.745 (a walk start goes to trot),
    # only walk at beta = 0.756 (a trot start goes to walk)
    "trot_beta0.745": {"metric": "attractor", "body.f": 2.6, "controller.beta": 0.745, "delta_13": 2.7,
                       "value": GAIT_DELTA_13["trot"], "tol": TARGETS["trot_delta_13"][1]},
    "walk_beta0.756": {"metric": "attractor", "body.f": 2.6, "controller.beta": 0.756, "delta_13": 3.1,
                       "value": GAIT_DELTA_13["walk"], "tol": TARGETS["walk_delta_13"][1]},
    "beta_effect": {"metric": "gait_switch", "body.f": 2.6,
                    "first": {"gait": "trot", "delta_13": 2.7, "controller.beta": 0.745},
                    "second": {"gait": "walk", "delta_13": 3.1, "controller.beta": 0.756},
                    "value": 1.0, "tol": 0.5, "weight": PHENOMENON_WEIGHT},
    # Fig. 7a: at f = 2.6 a stable walk, an unstable point and a stable trot in the walk/trot band
    "fig7_triple": {"metric": "fixed_points", "at": 2.6, "targets": [2.5, 2.7, 2.9, 3.0, 3.1, 3.2, 3.3, 3.5],
                    "statistic": "pattern", "value": 1.0, "tol": 0.5, "weight": PHENOMENON_WEIGHT},
}
#: the keys of a target that are not the metric's
TARGET_KEYS = ("value", "tol", "weight")


def named_tables(table: Any, targets: bool) -> Any:
    """A study's metrics or targets table; the string "paper" stands for PAPER_TARGETS (without the
    target keys when ``targets`` is false)."""
    if table != "paper":
        return table
    if targets:
        return {k: dict(v) for k, v in PAPER_TARGETS.items()}
    return {k: {kk: vv for kk, vv in v.items() if kk not in TARGET_KEYS} for k, v in PAPER_TARGETS.items()}
