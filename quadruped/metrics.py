"""Metrics: named functions of a run, or of a few runs, for sensitivity analysis and calibration.

A study declares a metric as a table, e.g.

    trot = {metric = "attractor", "body.f" = 2.0, delta_13 = 3.1, duration_s = 12}

``metric`` names the kind; keys with a dot ("unit.name", composites of quadruped.parameters, the
virtual "controller.beta") fix parameters of the metric's runs; the other keys are the kind's
options; ``missing`` (any kind) is the number a sensitivity analysis uses where the metric cannot be
measured (a fall, no transition; e.g. the ramp's end for a transition that did not happen, a
censored value). Each kind has a **protocol** (the runs it needs, as study-kind fragments: single, ramp,
return_map, so they are ordinary runs of the study machinery) and a **value** computed from their
results by the same analysis code the reports use (quadruped.analysis, quadruped.hysteresis).

| kind | protocol (simulated time) | value |
|---|---|---|
| attractor | one run from Δ13 = delta_13 (duration_s, 12 s) | circular mean of Δ13 at RH landings over the last n_strides (8); NaN if the run failed |
| survives | one run from delta_13 (duration_s, 30 s) | 1 if it did not fail (and its last Δ13 lies in ``window`` when given), else 0 |
| transition | a staircase ramp of ``parameter`` (body.f) over ``range`` (steps of ``step``, dwell_s 3 s, settle_s 4 s) from delta_13 | the parameter value at its first walk/trot transition of ``sense`` (falls going up, rises going down); NaN if none |
| fixed_points | clamp-and-release at ``parameter`` = ``at`` (body.f) and Δ13 = ``targets`` (clamp_s 3 s + release_s 3 s each) | ``statistic``: nearest_stable (the stable fixed point nearest ``near``), count_stable (in the walk/trot band), pattern (1 if stable-unstable-stable in the band, else 0) |
| beta_slope | two attractor runs at ``beta`` = [β1, β2] from delta_13 (duration_s each) | dΔ13/dβ (rad per unit β) between them |
| final | one run of duration_s | the last recorded value of ``variable`` ('unit.var') |

Costs are in simulated seconds (``cost_s``); at about 65 µs per step one simulated second costs
about 0.65 s of one core (docs/calibration.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pandas as pd

from . import analysis, hysteresis
from .paper import GAIT_DELTA_13, TARGETS, WALK_TROT_BAND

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
class Kind:
    options: dict[str, tuple[type | tuple, Any]]   # name -> (type, default; REQUIRED if required)
    protocol: Callable[[MetricSpec], list[dict]]
    #: value(spec, runs' rows, runs' tables ({"events": ..., "timeseries": ...}), runs' RunConfigs)
    value: Callable[[MetricSpec, list[pd.Series], list[dict], list], float]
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


def _settled_value(run: pd.Series, events: pd.DataFrame, n: int) -> float:
    if run["status"] != "ok":
        return math.nan
    d = _limb3(events)
    if len(d) < n:
        return math.nan
    return analysis.circ_mean(d[-n:])


# ---------------------------------------------------------------- kinds

def _single(spec: MetricSpec, duration: float, delta: float | None, timeseries=()) -> dict:
    frag = {"study": {"kind": "single", "duration_s": float(duration)}, "record": {"timeseries": list(timeseries)}}
    if delta is not None:
        frag["initial"] = {"delta_13": float(delta)}
    return frag


def _attractor_protocol(spec):
    o = spec.options
    return [_single(spec, o["duration_s"], o["delta_13"])]


def _events(tables: list[dict]) -> list[pd.DataFrame]:
    return [t.get("events", pd.DataFrame()) for t in tables]


def _attractor_value(spec, runs, tables, configs):
    return _settled_value(runs[0], _events(tables)[0], int(spec.options["n_strides"]))


def _survives_protocol(spec):
    o = spec.options
    return [_single(spec, o["duration_s"], o["delta_13"])]


def _survives_value(spec, runs, tables, configs):
    if runs[0]["status"] != "ok":
        return 0.0
    win = spec.options.get("window")
    if win:
        d = _limb3(_events(tables)[0])
        if not len(d):
            return 0.0
        last = analysis.circ_mean(d[-int(spec.options["n_strides"]):])
        lo, hi = win
        return 1.0 if lo <= last <= hi else 0.0
    return 1.0


def _transition_protocol(spec):
    o = spec.options
    a, b = o["range"]
    direction = "up" if b > a else "down"
    return [{"study": {"kind": "ramp"}, "record": {"timeseries": []},
             "ramp": {"parameter": o["parameter"], direction: [float(a), float(b)], "mode": "staircase",
                      "step": float(o["step"]), "dwell_s": float(o["dwell_s"]), "settle_s": float(o["settle_s"]),
                      "initial_delta_13": [float(o["delta_13"])]}}]


def _transition_value(spec, runs, tables, configs):
    run, ev, cfg = runs[0], _events(tables)[0], configs[0]
    if run["status"] != "ok" or not len(ev):
        return math.nan
    lv = hysteresis.level_table(ev, pd.DataFrame([run]), {run["run_id"]: cfg.info["levels"]}, cfg.step_size_s)
    tr = hysteresis.detect_transitions(lv)
    if not len(tr):
        return math.nan
    a, b = spec.options["range"]
    sense = spec.options.get("sense") or ("falls" if b > a else "rises")
    lo, hi = WALK_TROT_BAND
    ok = tr[(tr["sense"] == sense) & tr["delta_before"].between(lo, hi) & tr["delta_after"].between(lo, hi)]
    return float(ok["at"].iloc[0]) if len(ok) else math.nan


def _fixed_protocol(spec):
    o = spec.options
    return [{"study": {"kind": "return_map"}, "record": {"timeseries": []},
             "return_map": {"parameter": o["parameter"], "values": [float(o["at"])],
                            "clamp_delta_13": [float(x) for x in o["targets"]], "clamp_gain": float(o["gain"]),
                            "clamp_s": float(o["clamp_s"]), "release_s": float(o["release_s"])}}]


def _fixed_value(spec, runs, tables, configs):
    o = spec.options
    events = _events(tables)
    rdf = pd.DataFrame(runs)
    ev = pd.concat([e for e in events if len(e)], ignore_index=True) if any(len(e) for e in events) else pd.DataFrame()
    if not len(ev):
        return math.nan
    pairs = hysteresis.return_map_pairs(ev, rdf[rdf["status"] == "ok"], None)
    fps = hysteresis.fixed_points(pairs["x"].to_numpy(), pairs["y"].to_numpy(), float(o["bandwidth_rad"]),
                                  min_points=int(o["min_points"]))
    lo, hi = WALK_TROT_BAND
    band = sorted((fp for fp in fps if lo <= fp.x <= hi), key=lambda fp: fp.x)
    st = o["statistic"]
    if st == "count_stable":
        return float(sum(fp.stable for fp in band))
    if st == "pattern":
        flags = [fp.stable for fp in band]
        return 1.0 if any(flags[k:k + 3] == [True, False, True] for k in range(len(flags))) else 0.0
    stable = [fp for fp in band if fp.stable]
    if not stable:
        return math.nan
    near = float(o["near"])
    return min(stable, key=lambda fp: abs(float(analysis.circ_diff(fp.x, near)))).x


def _beta_protocol(spec):
    o = spec.options
    out = []
    for b in o["beta"]:
        frag = _single(spec, o["duration_s"], o["delta_13"])
        frag["fixed"] = {"controller.beta": float(b)}
        out.append(frag)
    return out


def _beta_value(spec, runs, tables, configs):
    n = int(spec.options["n_strides"])
    a, b = (_settled_value(r, e, n) for r, e in zip(runs, _events(tables)))
    b1, b2 = spec.options["beta"]
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return float(analysis.circ_diff(b, a)) / (b2 - b1)


def _final_protocol(spec):
    o = spec.options
    frag = _single(spec, o["duration_s"], None, [o["variable"]])
    frag["record"]["at_end"] = True
    return [frag]


def _final_value(spec, runs, tables, configs):
    run, ts = runs[0], tables[0].get("timeseries", pd.DataFrame())
    if run["status"] != "ok" or not len(ts) or spec.options["variable"] not in ts:
        return math.nan
    return float(ts[spec.options["variable"]].iloc[-1])


KINDS: dict[str, Kind] = {
    "attractor": Kind({"delta_13": (NUM, REQUIRED), "duration_s": (NUM, 12.0), "n_strides": (int, 8)},
                      _attractor_protocol, _attractor_value, lambda s: float(s.options["duration_s"]),
                      "the settled Δ13 from a start"),
    "survives": Kind({"delta_13": (NUM, REQUIRED), "duration_s": (NUM, 30.0), "window": (list, None),
                      "n_strides": (int, 8)},
                     _survives_protocol, _survives_value, lambda s: float(s.options["duration_s"]),
                     "1 if a start does not fall (and ends in the window), else 0"),
    "transition": Kind({"delta_13": (NUM, REQUIRED), "range": (list, REQUIRED), "parameter": (str, "body.f"),
                        "step": (NUM, 0.1), "dwell_s": (NUM, 3.0), "settle_s": (NUM, 4.0), "sense": (str, "")},
                       _transition_protocol, _transition_value,
                       lambda s: s.options["settle_s"] + s.options["dwell_s"] * (
                           math.floor(abs(s.options["range"][1] - s.options["range"][0]) / s.options["step"] + 1e-9)
                           + 1), "the parameter value of the first walk/trot transition of a ramp"),
    "fixed_points": Kind({"at": (NUM, REQUIRED), "targets": (list, REQUIRED), "parameter": (str, "body.f"),
                          "statistic": (str, "nearest_stable"), "near": (NUM, math.pi), "gain": (NUM, 40.0),
                          "clamp_s": (NUM, 3.0), "release_s": (NUM, 3.0), "bandwidth_rad": (NUM, 0.1),
                          "min_points": (int, 6)},
                         _fixed_protocol, _fixed_value,
                         lambda s: len(s.options["targets"]) * (s.options["clamp_s"] + s.options["release_s"]),
                         "fixed points of a clamp-and-release return map"),
    "beta_slope": Kind({"beta": (list, REQUIRED), "delta_13": (NUM, REQUIRED), "duration_s": (NUM, 12.0),
                        "n_strides": (int, 8)},
                       _beta_protocol, _beta_value, lambda s: 2 * float(s.options["duration_s"]),
                       "dΔ13/dβ between two settled runs"),
    "final": Kind({"variable": (str, REQUIRED), "duration_s": (NUM, REQUIRED)},
                  _final_protocol, _final_value, lambda s: float(s.options["duration_s"]),
                  "the last recorded value of a variable"),
}

STATISTICS = ("nearest_stable", "count_stable", "pattern")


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
            raise MetricError(f"{where}.{key}", f"unknown option of a {kind} metric; options: {', '.join(k.options)}, "
                                                f"or 'UNIT.NAME' parameters")
        want = k.options[key][0]
        if isinstance(v, bool) or not isinstance(v, want):
            raise MetricError(f"{where}.{key}", f"must be {want if isinstance(want, type) else 'a number'}, got {v!r}")
        options[key] = v
    for key, (_, default) in k.options.items():
        if key not in options:
            if default is REQUIRED:
                raise MetricError(f"{where}.{key}", f"missing (a {kind} metric needs it)")
            options[key] = default
    for key in ("range", "beta"):
        if key in options and options[key] is not None:
            v = options[key]
            if len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, NUM) for x in v) or v[0] == v[1]:
                raise MetricError(f"{where}.{key}", f"must be two different numbers, got {v!r}")
    if kind == "fixed_points":
        if options["statistic"] not in STATISTICS:
            raise MetricError(f"{where}.statistic", f"must be one of {', '.join(STATISTICS)}")
        if not options["targets"] or any(not isinstance(x, NUM) for x in options["targets"]):
            raise MetricError(f"{where}.targets", "must be a non-empty list of Δ13 values (rad)")
    if kind == "survives" and options["window"] is not None and len(options["window"]) != 2:
        raise MetricError(f"{where}.window", "must be [low, high] (rad)")
    return MetricSpec(name, kind, options, params)


def protocol(spec: MetricSpec) -> list[dict]:
    """The study fragments of the metric's runs (each a single, ramp or return_map study)."""
    return KINDS[spec.kind].protocol(spec)


def cost_s(spec: MetricSpec) -> float:
    """Simulated seconds the metric's runs take."""
    return float(KINDS[spec.kind].cost(spec))


def value_of(spec: MetricSpec, runs: list[pd.Series], tables: list[dict[str, pd.DataFrame]], configs: list) -> float:
    """The metric from its runs' rows, tables (events, timeseries) and configurations, in protocol order."""
    return float(KINDS[spec.kind].value(spec, runs, tables, configs))


#: The paper's targets (Sec. III, Figs. 5-7; values and tolerances of quadruped.paper.TARGETS) as
#: metrics: ``[calibrate] targets = "paper"`` and ``[sensitivity] metrics = "paper"``. The
#: protocols are short versions of the figures' (12-30 s runs, 0.2 Hz ramp levels of 3 s, a
#: clamp-and-release map of 8 targets at f = 2.6), about 180 s simulated in all.
PAPER_TARGETS: dict[str, dict[str, Any]] = {
    # Sec. III A 1: trot at low f, walk at high f (Fig. 5a), each from a start near it
    "trot_f2": {"metric": "attractor", "body.f": 2.0, "delta_13": 3.1, "duration_s": 12.0,
                "value": TARGETS["trot_delta_13"][0], "tol": TARGETS["trot_delta_13"][1]},
    "walk_f3.2": {"metric": "attractor", "body.f": 3.2, "delta_13": 2.7, "duration_s": 12.0,
                  "value": TARGETS["walk_delta_13"][0], "tol": TARGETS["walk_delta_13"][1]},
    # pace: an attractor (from 0.6) that does not fall for 30 s, at the middle of the f range
    "pace": {"metric": "attractor", "body.f": 2.6, "delta_13": 0.6, "duration_s": 30.0,
             "value": TARGETS["pace_delta_13"][0], "tol": TARGETS["pace_delta_13"][1]},
    "pace_survives": {"metric": "survives", "body.f": 2.6, "delta_13": 0.6, "duration_s": 30.0,
                      "value": 1.0, "tol": 0.5},
    # the f-hysteresis (Fig. 5): trot -> walk going up, walk -> trot going down
    "trot_to_walk_f": {"metric": "transition", "range": [2.2, 3.4], "step": 0.2, "delta_13": 3.1,
                       "value": TARGETS["trot_to_walk_f"][0], "tol": TARGETS["trot_to_walk_f"][1], "missing": 3.4},
    "walk_to_trot_f": {"metric": "transition", "range": [3.4, 1.8], "step": 0.2, "delta_13": 2.7,
                       "value": TARGETS["walk_to_trot_f"][0], "tol": TARGETS["walk_to_trot_f"][1], "missing": 1.8},
    # the beta-hysteresis at f = 2.6 (Fig. 6): only trot at beta = 0.745 (a walk start goes to trot),
    # only walk at beta = 0.756 (a trot start goes to walk)
    "trot_beta0.745": {"metric": "attractor", "body.f": 2.6, "controller.beta": 0.745, "delta_13": 2.7,
                       "duration_s": 15.0, "value": GAIT_DELTA_13["trot"], "tol": TARGETS["trot_delta_13"][1]},
    "walk_beta0.756": {"metric": "attractor", "body.f": 2.6, "controller.beta": 0.756, "delta_13": 3.1,
                       "duration_s": 15.0, "value": GAIT_DELTA_13["walk"], "tol": TARGETS["walk_delta_13"][1]},
    # Fig. 7a: at f = 2.6 a stable walk, an unstable point and a stable trot in the walk/trot band
    "fig7_triple": {"metric": "fixed_points", "at": 2.6, "targets": [2.5, 2.7, 2.9, 3.0, 3.1, 3.2, 3.3, 3.5],
                    "statistic": "pattern", "clamp_s": 2.5, "release_s": 2.5, "value": 1.0, "tol": 0.5},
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
