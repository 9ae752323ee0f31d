"""The data of one study folder, read once: its manifest, runs and landing events, and what every reader
of them needs computed from them (the settling rule's judged summary per run, the ramp levels and
their transitions, the return-map pairs and fixed points). The scorecard (quadruped.scorecard), the
headline (quadruped.headline), the tables, the figures and the clips all read a StudyData, so a
folder is read and judged once, by one rule.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.results import ResultStore

from . import analysis, hysteresis
from .paper import DEFAULT_DELTA_13_READING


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
