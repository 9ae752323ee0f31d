"""Parameter sets as runs: an evaluation of a parameter set is the runs of its metrics' protocols
(quadruped.metrics), each an ordinary sub-study of the identification study (the same units,
recorders and analysis as every study) with those parameters fixed; runs shared by several metrics
or parameter sets are run once. Then the metrics' values from the runs' results."""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Any

import pandas as pd

from cosim.batch import Batch, PlannedRun, plan_runs
from cosim.identity import digest
from cosim.results import ResultStore

from .. import analysis
from .. import metrics as M
from ..paper import DEFAULT_DELTA_13_READING
from ..provenance import PACKAGES
from ..study.load import Study, expand
from ..study.registry import kinds


#: The bodies a search may run on (``search_body`` of [sensitivity] and [calibrate]): the body of
#: record (Exudyn, every number of docs/reproduction.md) and its compiled twin (body_numba: the same
#: model to round-off per step, about 5x cheaper in a real run; docs/body.md).
SEARCH_BODIES = {"exudyn": "body_exudyn:BodyUnit", "numba": "body_numba:BodyUnit"}


def search_study(study, table: str):
    """The study whose runs a search evaluates: the study itself, or with ``[TABLE] search_body =
    "numba"`` a copy with its Exudyn body replaced by the compiled twin (multi-fidelity: the search on
    the twin, the best re-scored on Exudyn)."""
    from .space import IdentifyError
    which = study.data.get(table, {}).get("search_body", "exudyn")
    if which not in SEARCH_BODIES:
        raise IdentifyError(f"{table}.search_body", f"must be one of {', '.join(SEARCH_BODIES)}, got {which!r}")
    if which == "exudyn":
        return study
    body = study.system.units.get("body")
    if body is None or body.type != SEARCH_BODIES["exudyn"]:
        got = "none" if body is None else (body.type or f"the FMU {body.fmu_ref}")
        raise IdentifyError(f"{table}.search_body", f"\"{which}\" replaces the Exudyn body "
                                                    f"({SEARCH_BODIES['exudyn']}); this study's body is {got}")
    twin = copy.copy(study)
    twin.system = copy.deepcopy(study.system)
    twin.system.units["body"].type = SEARCH_BODIES[which]
    twin.__dict__.pop("_identify_cache", None)
    twin._runs = None
    return twin


def sub_study(study, params: dict[str, Any], frag: dict, name: str):
    """The study of one protocol fragment: the parent's units, parameters and analysis, the fragment's
    kind and tables, ``params`` fixed."""
    kind_tables = {k.table for k in kinds().values() if k.table}
    d = copy.deepcopy({k: v for k, v in study.data.items() if k not in kind_tables | {"initial"}})
    d["study"] = {**d["study"], **frag["study"], "name": name}
    for key in ("ramp", "return_map", "initial"):
        if key in frag:
            d[key] = frag[key]
    if "analysis" in frag:  # the protocol's own settling rule (an attractor's)
        d["analysis"] = {**d.get("analysis", {}), **frag["analysis"]}
    rec = dict(frag.get("record", {}))
    if rec.pop("at_end", False):  # record the start and the last step only (a 'final' metric)
        h = float(d["study"].get("step_size_s", 1e-4))
        rec["every_steps"] = max(1, int(round(float(frag["study"]["duration_s"]) / h)))
    d["record"] = {**d.get("record", {}), **rec}
    if d["study"]["kind"] != "single":
        d["study"].pop("duration_s", None)
    return Study(study.path, study.text, d, study.quick, warnings=[], system=copy.deepcopy(study.system),
                 fixed={**params, **frag.get("fixed", {})})


def evaluation_configs(study, params: dict[str, Any], specs: list[M.MetricSpec]) -> dict[str, list]:
    """{metric: [RunConfig, ...]} of one parameter set (protocol order)."""
    out = {}
    for spec in specs:
        cfgs = []
        for frag in M.protocol(spec):
            sub = sub_study(study, {**params, **spec.parameters}, frag, study.name)
            cfgs += expand(sub)
        out[spec.name] = cfgs
    return out


@dataclass
class Evaluations:
    """Many parameter sets' metrics as one list of unique runs (a run shared by several metrics or
    parameter sets is run once)."""
    keys: list[str]                           # one per parameter set
    params: list[dict[str, Any]]
    configs: list                             # unique RunConfigs, index = position
    index: dict[str, dict[str, list[int]]]    # key -> metric -> positions in configs (protocol order)

    def planned(self) -> list[PlannedRun]:
        if not hasattr(self, "_planned"):
            self._planned = plan_runs(self.configs)
        return self._planned

    def run_index(self) -> dict[str, dict[str, list[str]]]:
        ids = [r.run_id for r in self.planned()]
        return {k: {m: [ids[i] for i in pos] for m, pos in v.items()} for k, v in self.index.items()}


def plan_evaluations(study, param_sets: list[dict[str, Any]], specs: list[M.MetricSpec]) -> Evaluations:
    keys, index, unique = [], {}, {}
    for params in param_sets:
        key = digest({"params": params})
        keys.append(key)
        index[key] = {}
        for metric, cfgs in evaluation_configs(study, params, specs).items():
            pos = []
            for cfg in cfgs:
                ck = digest(cfg.identity_dict())
                if ck not in unique:
                    unique[ck] = replace(cfg, index=len(unique))
                pos.append(unique[ck].index)
            index[key][metric] = pos
    return Evaluations(keys, list(param_sets), list(unique.values()), index)


def evaluations_batch(study, ev: Evaluations, name: str, about: dict) -> Batch:
    return Batch(name, ev.planned(), {**about, "evaluations": ev.run_index(),
                                      "parameter_sets": dict(zip(ev.keys, ev.params))}, source=str(study.path),
                 packages=PACKAGES)


#: the columns beside a metric's value in metric_values: NAME:spread, NAME:settled, NAME:note
SPREAD, SETTLED, NOTE = ":spread", ":settled", ":note"


def metric_values(ev: Evaluations, store: ResultStore, specs: list[M.MetricSpec],
                  reading: str = DEFAULT_DELTA_13_READING) -> pd.DataFrame:
    """One row per parameter set: its parameters and each metric's value (NaN when not measurable), with
    its uncertainty beside it (NAME:spread, NAME:settled, NAME:note; quadruped.metrics.MetricValue).
    Δ13 is read as ``reading`` says (the study's [analysis] delta_13_reading; quadruped.paper)."""
    runs = ev.planned()
    cache: dict[int, tuple] = {}

    def load(i):
        if i not in cache:
            row = store.run_row(runs[i].run_id)
            tables = store.tables_of(runs[i].run_id) if row else {}
            if "events" in tables:
                tables["events"] = analysis.with_reading(tables["events"], reading)
            cache[i] = (pd.Series(row) if row is not None else None, tables)
        return cache[i]
    rows = []
    for key, params in zip(ev.keys, ev.params):
        rec = {"key": key, **params}
        for spec in specs:
            pos = ev.index[key][spec.name]
            got = [load(i) for i in pos]
            if any(g[0] is None for g in got):
                mv = M.MetricValue(math.nan, settled=False, note="not run")
            else:
                mv = M.measure(spec, [g[0] for g in got], [g[1] for g in got], [runs[i].config for i in pos])
            rec[spec.name] = mv.value
            rec[spec.name + SPREAD], rec[spec.name + SETTLED], rec[spec.name + NOTE] = mv.spread, mv.settled, mv.note
        rows.append(rec)
    return pd.DataFrame(rows)


def cached(study, key: str, make):
    cache = study.__dict__.setdefault("_identify_cache", {})
    if key not in cache:
        cache[key] = make()
    return cache[key]


def evaluation_cost_s(specs: list[M.MetricSpec]) -> float:
    return sum(M.cost_s(s) for s in specs)
