"""Identifying a model: global sensitivity analysis (SALib) and calibration (optuna) as study kinds.

Both evaluate **metrics** (quadruped.metrics) at parameter sets. An evaluation of a parameter set
is the metrics' runs (ordinary runs of the study machinery: the same units, recorders and
analysis as every study) with those parameters fixed; runs shared by several metrics are run once.

* ``kind = "sensitivity"``: SALib draws the parameter sets (Morris elementary effects by default,
  Sobol as an option) over ``[sensitivity.parameters]`` (ranges, or lists of names for a
  categorical composite parameter); all evaluations form one batch (resumable, parallel); the
  analysis gives μ*, σ and a ranking per metric (sensitivity.parquet, samples.parquet).
* ``kind = "calibrate"``: optuna (TPE, CMA-ES or random) proposes parameter sets within
  ``[calibrate.parameters]`` (physical bounds); each trial's score is the weighted distance of its
  metrics to ``[calibrate.targets]``:

      D = sqrt( Σ_i w_i · e_i² / Σ_i w_i ),   e_i = (m_i − v_i) / tol_i   (circular for Δ13 metrics),

  with e_i = 10 for a metric that could not be measured (a fall, no transition), and |e_i| capped
  at 10 (a wrong gait counts no worse than a fall, so that no single target swamps the others). D ≤ 1 when every
  target is met on average; a target is met when |e_i| ≤ 1. Trials run ``batch`` at a time (ask and
  tell), each batch of evaluations one cosim batch in ``evaluations/batch-K/`` (resumable); the
  optimisation lives in ``optuna.journal`` in the results folder. Each batch's sampler is seeded
  with seed + K, so a killed and rerun calibration continues the same sequence of trials, and the
  trials do not depend on the number of workers.
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cosim.batch import Batch, PlannedRun, plan_runs, run_batch
from cosim.identity import digest
from cosim.results import ResultStore, check_out_dir, write_json, write_parquet

from . import metrics as M
from . import parameters as P
from .analysis import circ_diff
from .provenance import PACKAGES

#: e_i of a metric that could not be measured
MISSING_ERROR = 10.0
#: metrics whose value is a Δ13 (rad): their distance to a target is circular
ANGLE_KINDS = {"attractor", "fixed_points"}


class IdentifyError(ValueError):
    def __init__(self, fld: str, message: str):
        self.field, self.message = fld, message
        super().__init__(f"{fld}: {message}")


# ---------------------------------------------------------------- parameter spaces

@dataclass(frozen=True)
class Space:
    """The declared parameters: numeric ranges [low, high] or categorical choices."""
    names: list[str]
    bounds: list[tuple[float, float] | None]
    choices: list[tuple | None]

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """A point of the unit-free sample space (numbers; a categorical in [0, 1]) as parameter values."""
        out = {}
        for name, v, b, c in zip(self.names, x, self.bounds, self.choices):
            if c is not None:
                # the Morris levels 0, 1/3, 2/3, 1 (levels = 4) spread over the choices
                out[name] = c[int(round(float(v) * (len(c) - 1)))]
            else:
                out[name] = float(v)
        return out

    def salib_problem(self) -> dict:
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [list(b) if b is not None else [0.0, 1.0] for b in self.bounds]}


def parse_space(table: Any, where: str, units: set[str]) -> Space:
    if not isinstance(table, dict) or not table:
        raise IdentifyError(where, "needs at least one \"unit.name\" = [low, high] (or a list of choices)")
    names, bounds, choices = [], [], []
    for name, v in table.items():
        fld = f"{where}.{name}"
        unit = name.split(".", 1)[0]
        if name.count(".") != 1 or (unit not in units and not P.is_composite(name)):
            raise IdentifyError(fld, f"must be 'UNIT.NAME' with UNIT one of {', '.join(sorted(units))}, or a "
                                     f"composite ({', '.join(P.COMPOSITES)})")
        comp = P.COMPOSITES.get(name)
        if comp is not None and comp.choices:
            if not isinstance(v, list) or len(v) < 2 or any(x not in comp.choices for x in v):
                raise IdentifyError(fld, f"a categorical parameter: a list of at least two of "
                                         f"{', '.join(comp.choices)}, got {v!r}")
            names.append(name), bounds.append(None), choices.append(tuple(v))
            continue
        if (not isinstance(v, list) or len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                          for x in v) or not v[0] < v[1]
                or not all(math.isfinite(x) for x in v)):
            raise IdentifyError(fld, f"must be [low, high] with low < high, got {v!r}")
        names.append(name), bounds.append((float(v[0]), float(v[1]))), choices.append(None)
    return Space(names, bounds, choices)


# ---------------------------------------------------------------- evaluations

def _sub_study(study, params: dict[str, Any], frag: dict, name: str):
    """The study of one protocol fragment: the parent's units, parameters and analysis, the fragment's
    kind and tables, ``params`` fixed."""
    from .study import Study
    d = copy.deepcopy({k: v for k, v in study.data.items()
                       if k not in ("sensitivity", "calibrate", "grid", "ramp", "return_map", "nested", "initial")})
    d["study"] = {**d["study"], **frag["study"], "name": name}
    for key in ("ramp", "return_map", "initial"):
        if key in frag:
            d[key] = frag[key]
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
    from .study import expand
    out = {}
    for spec in specs:
        cfgs = []
        for frag in M.protocol(spec):
            sub = _sub_study(study, {**params, **spec.parameters}, frag, study.name)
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


def metric_values(ev: Evaluations, store: ResultStore, specs: list[M.MetricSpec]) -> pd.DataFrame:
    """One row per parameter set: its parameters and each metric's value (NaN when not measurable)."""
    runs = ev.planned()
    cache: dict[int, tuple] = {}

    def load(i):
        if i not in cache:
            row = store.run_row(runs[i].run_id)
            cache[i] = (pd.Series(row) if row is not None else None,
                        store.tables_of(runs[i].run_id) if row else {})
        return cache[i]
    rows = []
    for key, params in zip(ev.keys, ev.params):
        rec = {"key": key, **params}
        for spec in specs:
            pos = ev.index[key][spec.name]
            got = [load(i) for i in pos]
            if any(g[0] is None for g in got):
                rec[spec.name] = math.nan
                continue
            rec[spec.name] = M.value_of(spec, [g[0] for g in got], [g[1] for g in got],
                                        [runs[i].config for i in pos])
        rows.append(rec)
    return pd.DataFrame(rows)


def _cached(study, key: str, make):
    cache = study.__dict__.setdefault("_identify_cache", {})
    if key not in cache:
        cache[key] = make()
    return cache[key]


def evaluations(study) -> Evaluations:
    """The study's evaluations: every Morris/Sobol sample (sensitivity), or the probe parameter set,
    the middle of the box (calibrate: what ``cosim validate`` builds and what identifies the folder)."""
    def make():
        if study.kind == "sensitivity":
            plan = sensitivity_plan(study)
            return plan_evaluations(study, sensitivity_param_sets(plan), plan.specs)
        plan = calibration_plan(study)
        return plan_evaluations(study, [probe_params(plan.space)], [t.spec for t in plan.targets])
    return _cached(study, "evaluations", make)


def configs(study) -> list:
    """The runs of an identify study (quadruped.study.expand)."""
    from .study import StudyError
    try:
        return evaluations(study).configs
    except IdentifyError as e:
        raise StudyError(study.path, e.field, e.message) from None


# ---------------------------------------------------------------- sensitivity

@dataclass
class SensitivityPlan:
    method: str
    space: Space
    specs: list[M.MetricSpec]
    X: np.ndarray
    levels: int
    seed: int
    trajectories: int
    #: metrics declared with a target (value, tol): their distance |e| to it is analysed too
    targets: list["Target"] = field(default_factory=list)


def parse_targets(table: Any, where: str, required: bool) -> list[tuple[M.MetricSpec, "Target | None"]]:
    """Metric tables, each with a target (``value``, ``tol``, optional ``weight``): required for a
    calibration, optional for a sensitivity analysis (which then also ranks the distance to it)."""
    if not isinstance(table, dict) or not table:
        raise IdentifyError(where, "needs at least one metric, e.g. trot = {metric = \"attractor\", delta_13 = 3.1"
                                   + (", value = 3.1, tol = 0.15}" if required else "}")
                                   + ", or \"paper\" (the paper's targets, quadruped.metrics.PAPER_TARGETS)")
    out = []
    for name, spec in table.items():
        fld = f"{where}.{name}"
        if not isinstance(spec, dict):
            raise IdentifyError(fld, f"must be a table like {{metric = \"attractor\", ...}}, got {spec!r}")
        spec = dict(spec)
        has = [k for k in M.TARGET_KEYS if k in spec]
        target = None
        if required or has:
            try:
                value, tol = float(spec.pop("value")), float(spec.pop("tol"))
            except KeyError as e:
                raise IdentifyError(f"{fld}.{e.args[0]}", "missing (a target needs value and tol)") from None
            except (TypeError, ValueError):
                raise IdentifyError(fld, "value and tol must be numbers") from None
            weight = float(spec.pop("weight", 1.0))
            if not (tol > 0 and weight > 0 and math.isfinite(value)):
                raise IdentifyError(fld, f"tol and weight must be > 0 and value finite, got {value}, {tol}, {weight}")
        try:
            ms = M.parse_metric(name, spec, fld)
        except M.MetricError as e:
            raise IdentifyError(e.field, e.message) from None
        if required or has:
            target = Target(ms, value, tol, weight)
        out.append((ms, target))
    return out


def sensitivity_plan(study) -> SensitivityPlan:
    t = study.data.get("sensitivity")
    if not isinstance(t, dict):
        raise IdentifyError("[sensitivity]", "a sensitivity study needs a [sensitivity] table")
    method = t.get("method", "morris")
    if method not in ("morris", "sobol"):
        raise IdentifyError("sensitivity.method", f"must be 'morris' or 'sobol', got {method!r}")
    space = parse_space(t.get("parameters"), "sensitivity.parameters", set(study.system.units))
    pairs = parse_targets(M.named_tables(t.get("metrics"), targets=True), "sensitivity.metrics", required=False)
    specs = [spec for spec, _ in pairs]
    targets = [tg for _, tg in pairs if tg is not None]
    r = int(t.get("trajectories", 6))
    levels = int(t.get("levels", 4))
    seed = int(t.get("seed", 1))
    if r < 2:
        raise IdentifyError("sensitivity.trajectories", f"must be >= 2, got {r}")
    if levels < 2 or levels % 2:
        raise IdentifyError("sensitivity.levels", f"must be an even number >= 2 (Morris), got {levels}")
    problem = space.salib_problem()
    if method == "morris":
        from SALib.sample import morris as ms
        X = ms.sample(problem, N=r, num_levels=levels, seed=seed)
    else:
        from SALib.sample import sobol as ss
        if any(c is not None for c in space.choices):
            raise IdentifyError("sensitivity.parameters", "Sobol indices need numeric parameters; use Morris for "
                                                          "categorical ones")
        X = ss.sample(problem, r, calc_second_order=False, seed=seed)
    return SensitivityPlan(method, space, specs, X, levels, seed, r, targets)


def sensitivity_param_sets(plan: SensitivityPlan) -> list[dict[str, Any]]:
    return [plan.space.decode(x) for x in plan.X]


def analyse_sensitivity(plan: SensitivityPlan, values: pd.DataFrame) -> pd.DataFrame:
    """μ*, σ (Morris; or S1, ST for Sobol) and the ranking per metric, and per target's distance |e|
    (10 where not measurable: a fall counts). Morris trajectories with an unmeasurable evaluation are
    left out of a metric's own row (their number is reported); Sobol needs every evaluation."""
    problem = plan.space.salib_problem()
    k = len(plan.space.names)
    rows = []
    outputs = []
    for spec in plan.specs:
        Y = values[spec.name].to_numpy(dtype=float)
        if spec.options.get("missing") is not None:  # censored: the declared stand-in
            Y = np.where(np.isfinite(Y), Y, spec.options["missing"])
        outputs.append((spec.name, Y))
    for t in plan.targets:  # the distance to the target in tolerances, |e| (10 when not measurable)
        outputs.append((f"{t.spec.name} |e|", np.array([abs(target_error(t, m)) for m in values[t.spec.name]])))
    names = plan.space.names
    for out, Y in outputs:
        if plan.method == "morris":
            from SALib.analyze import morris as ma
            traj = Y.reshape(-1, k + 1)
            keep = np.isfinite(traj).all(axis=1)
            if keep.sum() < 2:
                rows += [{"metric": out, "parameter": n, "mu_star": math.nan, "sigma": math.nan, "mu": math.nan,
                          "mu_star_conf": math.nan, "trajectories": int(keep.sum())} for n in names]
                continue
            Xk = plan.X.reshape(-1, k + 1, k)[keep].reshape(-1, k)
            res = ma.analyze(problem, Xk, traj[keep].ravel(), num_levels=plan.levels, seed=plan.seed)
            rows += [{"metric": out, "parameter": n, "mu_star": float(res["mu_star"][i]),
                      "sigma": float(res["sigma"][i]), "mu": float(res["mu"][i]),
                      "mu_star_conf": float(res["mu_star_conf"][i]), "trajectories": int(keep.sum())}
                     for i, n in enumerate(names)]
        else:
            from SALib.analyze import sobol as sa
            if not np.isfinite(Y).all():
                raise IdentifyError(f"sensitivity.metrics.{out}", f"Sobol indices need every evaluation: "
                                                                  f"{int((~np.isfinite(Y)).sum())} failed")
            res = sa.analyze(problem, Y, calc_second_order=False, seed=plan.seed)
            rows += [{"metric": out, "parameter": n, "S1": float(res["S1"][i]), "ST": float(res["ST"][i]),
                      "ST_conf": float(res["ST_conf"][i])} for i, n in enumerate(names)]
    df = pd.DataFrame(rows)
    key = "mu_star" if plan.method == "morris" else "ST"
    df["rank"] = df.groupby("metric")[key].rank(ascending=False, method="min")
    return df


def sensitivity_batch(study, about: dict) -> Batch:
    return evaluations_batch(study, evaluations(study), study.name, about)


def finish_sensitivity(study, out_dir: Path) -> pd.DataFrame:
    """The analysis of a completed (or partly completed) sensitivity batch: samples.parquet (each
    sample's parameters and metrics) and sensitivity.parquet (μ*, σ, rank per metric)."""
    plan = sensitivity_plan(study)
    values = metric_values(evaluations(study), ResultStore(out_dir), plan.specs)
    k = len(plan.space.names)
    values.insert(1, "trajectory", [i // (k + 1) if plan.method == "morris" else i for i in range(len(values))])
    write_parquet(values, out_dir / "samples.parquet")
    table = analyse_sensitivity(plan, values)
    write_parquet(table, out_dir / "sensitivity.parquet")
    write_json({"method": plan.method, "parameters": plan.space.names, "metrics": [s.name for s in plan.specs],
                "trajectories": plan.trajectories, "levels": plan.levels, "seed": plan.seed,
                "evaluations": len(values), "runs": len(evaluations(study).configs),
                "simulated_s_per_evaluation": evaluation_cost_s(plan.specs)}, out_dir / "sensitivity.json")
    return table


# ---------------------------------------------------------------- calibration

@dataclass(frozen=True)
class Target:
    spec: M.MetricSpec
    value: float
    tol: float
    weight: float


@dataclass
class CalibrationPlan:
    space: Space
    targets: list[Target]
    sampler: str
    trials: int
    batch: int
    seed: int


def calibration_plan(study) -> CalibrationPlan:
    t = study.data.get("calibrate")
    if not isinstance(t, dict):
        raise IdentifyError("[calibrate]", "a calibrate study needs a [calibrate] table")
    sampler = t.get("sampler", "tpe")
    if sampler not in ("tpe", "cmaes", "random"):
        raise IdentifyError("calibrate.sampler", f"must be 'tpe', 'cmaes' or 'random', got {sampler!r}")
    space = parse_space(t.get("parameters"), "calibrate.parameters", set(study.system.units))
    if sampler == "cmaes" and any(c is not None for c in space.choices):
        raise IdentifyError("calibrate.sampler", "CMA-ES needs numeric parameters; use TPE for categorical ones")
    targets = [tg for _, tg in parse_targets(M.named_tables(t.get("targets"), targets=True), "calibrate.targets",
                                             required=True)]
    trials, batch, seed = int(t.get("trials", 40)), int(t.get("batch", 2)), int(t.get("seed", 1))
    if trials < 1 or batch < 1:
        raise IdentifyError("calibrate", "trials and batch must be >= 1")
    return CalibrationPlan(space, targets, sampler, trials, batch, seed)


def target_error(t: Target, m: float) -> float:
    if not math.isfinite(m):
        return MISSING_ERROR
    d = float(circ_diff(m, t.value)) if t.spec.kind in ANGLE_KINDS else m - t.value
    e = d / t.tol
    return max(-MISSING_ERROR, min(MISSING_ERROR, e))  # a wrong gait is no worse than an unmeasured one


def score(targets: list[Target], measured: dict[str, float]) -> float:
    """The weighted distance D of the module docstring."""
    w = sum(t.weight for t in targets)
    return math.sqrt(sum(t.weight * target_error(t, measured[t.spec.name]) ** 2 for t in targets) / w)


def probe_params(space: Space) -> dict[str, Any]:
    """The middle of the box (first choice of a categorical): the evaluation `cosim validate` builds."""
    return {n: (c[0] if c is not None else 0.5 * (b[0] + b[1])) for n, b, c in zip(space.names, space.bounds,
                                                                                   space.choices)}


def _sampler(plan: CalibrationPlan, k: int):
    import optuna
    seed = plan.seed + k
    if plan.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(2, plan.trials // 4)))
    if plan.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed)
    return optuna.samplers.RandomSampler(seed=seed)


def _suggest(trial, space: Space) -> dict[str, Any]:
    out = {}
    for n, b, c in zip(space.names, space.bounds, space.choices):
        out[n] = trial.suggest_categorical(n, list(c)) if c is not None else trial.suggest_float(n, b[0], b[1])
    return out


def open_calibration(out_dir: Path, name: str, plan: CalibrationPlan):
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(out_dir / "optuna.journal")))
    return optuna.create_study(study_name=name, storage=storage, direction="minimize", load_if_exists=True,
                               sampler=_sampler(plan, 0))


def _identity(study, plan: CalibrationPlan) -> dict:
    """What the folder's trials depend on: the calibration table and the probe evaluation's run ids
    (those carry the units' code, FMU hashes, defaults and the orchestrator; only the trials'
    parameters differ between trials)."""
    return {"calibrate": study.data["calibrate"], "probe_run_ids": [r.run_id for r in evaluations(study).planned()],
            "study": study.name}


def _check_calibration_folder(out_dir: Path, study, plan: CalibrationPlan, force: bool, stream) -> None:
    """Refuse to continue a calibration computed under another identity (its trials would be stale);
    with ``force`` its files are moved to superseded/<time>/ and the calibration starts over."""
    import shutil
    import time
    from cosim.results import ResultsError
    f = out_dir / "calibration.json"
    if not f.exists():
        if (out_dir / "manifest.json").exists() or (out_dir / "optuna.journal").exists():
            if not force:
                raise ResultsError(f"{out_dir}: holds other results (not a calibration of '{study.name}'); use "
                                   f"another --out, or --force to set them aside")
        else:
            return
    else:
        old = json.loads(f.read_text(encoding="utf-8"))
        new = _identity(study, plan)
        if old.get("identity") == json.loads(json.dumps(new, default=str)):
            return
        why = []
        oi = old.get("identity", {})
        if oi.get("study") != new["study"]:
            why.append(f"study '{oi.get('study')}' is not '{new['study']}'")
        if oi.get("calibrate") != json.loads(json.dumps(new["calibrate"])):
            why.append("the [calibrate] table changed")
        if oi.get("probe_run_ids") != new["probe_run_ids"]:
            why.append("the model changed (units' code, FMUs, defaults or the orchestrator: the probe "
                       "evaluation's runs have other identities)")
        if not force:
            raise ResultsError(f"{out_dir}: its trials were computed under another identity ({'; '.join(why)}); "
                               f"use another --out, or --force to set them aside and start over")
    dest = out_dir / "superseded" / time.strftime("%Y%m%dT%H%M%S")
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("calibration.json", "optuna.journal", "evaluations", "calibration.parquet", "best.toml",
                 "manifest.json", "parts"):
        if (out_dir / name).exists():
            shutil.move(str(out_dir / name), str(dest / name))
    stream.write(f"--force: set aside the old calibration of {out_dir} in {dest}\n")


def run_calibration(study, out_dir: Path, stream=None, force: bool = False, **kw) -> pd.DataFrame:
    """Ask and tell until ``trials`` trials are complete; resumes from optuna.journal.

    Each batch of ``batch`` trials is asked with the sampler seeded seed + K (K the batch number),
    evaluated as one cosim batch in evaluations/batch-K/ (parallel, resumable), then told. A batch
    asked before a kill is evaluated with the parameters it was asked with, so a killed and rerun
    calibration has the same trials as an uninterrupted one."""
    import sys
    import optuna
    from cosim.results import FolderLock
    stream = stream or sys.stderr
    out_dir = Path(out_dir)
    plan = calibration_plan(study)
    check_out_dir(out_dir)
    with FolderLock(out_dir, "cosim run (calibrate)"):
        _check_calibration_folder(out_dir, study, plan, force, stream)
        about = {"study_file": str(study.path), "study_text": study.text, "quick": study.quick,
                 "kind": "calibrate", "analysis": study.analysis()}
        write_json({"study": study.name, **about, "identity": _identity(study, plan),
                    "calibration": {"sampler": plan.sampler, "trials": plan.trials, "batch": plan.batch,
                                    "seed": plan.seed, "parameters": plan.space.names,
                                    "bounds": {n: list(b) if b is not None else list(c) for n, b, c in
                                               zip(plan.space.names, plan.space.bounds, plan.space.choices)},
                                    "angles": [t.spec.name for t in plan.targets if t.spec.kind in ANGLE_KINDS],
                                    "targets": {t.spec.name: {"value": t.value, "tol": t.tol, "weight": t.weight}
                                                for t in plan.targets},
                                    "target_order": [t.spec.name for t in plan.targets],
                                    "simulated_s_per_evaluation": evaluation_cost_s([t.spec for t in
                                                                                     plan.targets])}},
                   out_dir / "calibration.json")
        ostudy = open_calibration(out_dir, study.name, plan)
        specs = [t.spec for t in plan.targets]
        State = optuna.trial.TrialState
        while True:
            trials = ostudy.get_trials(deepcopy=False)
            done = [t for t in trials if t.state in (State.COMPLETE, State.FAIL)]
            pending = sorted((t for t in trials if t.state == State.RUNNING), key=lambda t: t.number)
            if not pending and len(done) >= plan.trials:
                break
            if pending:  # a batch asked before a kill: evaluate those same parameters now
                k = pending[0].number // plan.batch
                numbers, params = [t.number for t in pending], [dict(t.params) for t in pending]
            else:
                k = len(trials) // plan.batch
                ostudy.sampler = _sampler(plan, k)
                asked = [ostudy.ask() for _ in range(min(plan.batch, plan.trials - len(done)))]
                numbers, params = [t.number for t in asked], [_suggest(t, plan.space) for t in asked]
            ev = plan_evaluations(study, params, specs)
            stream.write(f"calibration: batch {k}, trials {numbers[0]}-{numbers[-1]} of {plan.trials} "
                         f"({len(ev.configs)} runs)\n")
            bdir = out_dir / "evaluations" / f"batch-{k:03d}"
            run_batch(evaluations_batch(study, ev, f"{study.name}-batch-{k:03d}", about), bdir, stream=stream,
                      force=force, **kw)
            values = metric_values(ev, ResultStore(bdir), specs)
            for num, (_, row) in zip(numbers, values.iterrows()):
                measured = {t.spec.name: float(row[t.spec.name]) for t in plan.targets}
                _record(ostudy, num, {**{f"metric.{n}": v for n, v in measured.items()}, "batch": k})
                ostudy.tell(num, score(plan.targets, measured))
        table = calibration_table(ostudy, plan)
        write_parquet(table, out_dir / "calibration.parquet")
        write_best(table, plan, out_dir / "best.toml")
    return table


def _record(ostudy, number: int, attrs: dict) -> None:
    """User attributes on a trial known by its number (it may have been asked by an earlier process).
    optuna's public Trial needs the trial id, which only its storage maps from the number."""
    storage = ostudy._storage
    tid = storage.get_trial_id_from_study_id_trial_number(ostudy._study_id, number)
    for key, v in attrs.items():
        storage.set_trial_user_attr(tid, key, v)


def calibration_status(out_dir: Path) -> dict:
    """Trials complete and pending, the best so far, and each evaluation batch's runs (cosim status)."""
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage
    from cosim.batch import folder_status
    from cosim.results import FolderLock
    info = json.loads((out_dir / "calibration.json").read_text(encoding="utf-8"))
    out = {"study": info["study"], "trials": info["calibration"]["trials"], "complete": 0, "pending": 0,
           "best_trial": None, "best_score": math.nan, "holder": FolderLock.holder(out_dir), "batches": []}
    if (out_dir / "optuna.journal").is_file():
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        st = optuna.load_study(study_name=info["study"],
                               storage=JournalStorage(JournalFileBackend(str(out_dir / "optuna.journal"))))
        trials = st.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
        out["complete"] = len(done)
        out["pending"] = sum(t.state == optuna.trial.TrialState.RUNNING for t in trials)
        if done:
            b = min(done, key=lambda t: t.value)
            out["best_trial"], out["best_score"] = b.number, float(b.value)
    for bdir in sorted((out_dir / "evaluations").glob("batch-*")):
        if not (bdir / "manifest.json").is_file():
            continue
        s = folder_status(bdir)["status"]
        out["batches"].append({"name": bdir.name, "runs": len(s), "ok": sum(v[0] == "ok" for v in s.values()),
                               "failed": sum(v[0] == "failed" for v in s.values())})
    return out


def calibration_table(ostudy, plan: CalibrationPlan) -> pd.DataFrame:
    rows = []
    for t in ostudy.get_trials(deepcopy=False):
        rec = {"trial": t.number, "state": t.state.name, "score": t.value if t.value is not None else math.nan,
               "batch": t.user_attrs.get("batch")}
        rec.update({f"param.{k}": v for k, v in t.params.items()})
        rec.update({k: v for k, v in t.user_attrs.items() if k.startswith("metric.")})
        rows.append(rec)
    df = pd.DataFrame(rows).sort_values("trial").reset_index(drop=True)
    df["best_so_far"] = df["score"].cummin()
    return df


def best_trial(table: pd.DataFrame) -> pd.Series:
    ok = table[table["state"] == "COMPLETE"]
    return ok.loc[ok["score"].idxmin()]


def best_parameters(table: pd.DataFrame, plan: CalibrationPlan) -> dict[str, Any]:
    best = best_trial(table)
    return {n: best[f"param.{n}"] for n in plan.space.names}


def parameter_snippet(params: dict[str, Any]) -> dict[str, dict]:
    """The best parameters as study tables: composites expanded into their unit parameters."""
    out: dict[str, dict] = {}
    for name, v in params.items():
        units = P.expand(name, v) if P.is_composite(name) else {name.split(".")[0]: {name.split(".")[1]: v}}
        for unit, vals in units.items():
            out.setdefault(unit, {}).update({k: (float(x) if isinstance(x, (float, np.floating)) else
                                                 int(x) if isinstance(x, (int, np.integer)) else x)
                                             for k, x in vals.items()})
    return out


def write_best(table: pd.DataFrame, plan: CalibrationPlan, path: Path) -> Path:
    import tomli_w
    best = best_trial(table)
    snippet = {u: {"parameters": v} for u, v in parameter_snippet(best_parameters(table, plan)).items()}
    head = (f"# The best trial ({int(best['trial'])}) of the calibration: score D = {best['score']:.3f} "
            f"(D <= 1: the targets are met on average). Paste into a study file.\n")
    path.write_text(head + tomli_w.dumps(snippet))
    return path


def evaluation_cost_s(specs: list[M.MetricSpec]) -> float:
    return sum(M.cost_s(s) for s in specs)
