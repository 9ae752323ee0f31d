"""``kind = "calibrate"``: optuna (TPE, CMA-ES or random) proposes parameter sets within
``[calibrate.parameters]``; each trial's score is the distance D of its metrics to
``[calibrate.targets]`` (quadruped.identify.targets). Trials run ``batch`` at a time (ask and tell),
each batch of evaluations one cosim batch in ``evaluations/batch-K/`` (resumable); the optimisation
lives in ``optuna.journal`` in the results folder; each batch's sampler is seeded with seed + K.
After every batch the trials are also written to ``trials.json`` (quadruped.identify.ledger), which
``resume_from`` continues from on another machine."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cosim.batch import run_batch
from cosim.results import ResultStore, check_out_dir, write_json, write_parquet

from .. import metrics as M
from .. import parameters as P
from .evaluations import (NOTE, SETTLED, SPREAD, Evaluations, cached, evaluation_cost_s, evaluations_batch,
                          metric_values, plan_evaluations, search_study)
from .ledger import LEDGER_FILE, identity_differences, read_ledger, seed_journal, write_ledger
from .space import IdentifyError, Space, parse_space, probe_params
from .targets import ANGLE_KINDS, Target, parse_targets, score


@dataclass
class CalibrationPlan:
    space: Space
    targets: list[Target]
    sampler: str
    trials: int
    batch: int
    seed: int
    search_body: str = "exudyn"
    #: with search_body = "numba": how many of the best trials are re-scored on the Exudyn body
    rescore_best: int = 0
    #: settings evaluated first, before the sampler proposes any ([[calibrate.start]]): a previous best
    #: or a published fit, so that the calibration's own table scores them under today's protocols
    start: tuple[dict[str, Any], ...] = ()
    #: a trial ledger (quadruped.identify.ledger) that a new folder's journal is seeded from: a
    #: calibration continued on another machine
    resume_from: Path | None = None


def parse_start(table: Any, space: Space) -> tuple[dict[str, Any], ...]:
    """[[calibrate.start]]: each a complete setting of the space, every value inside its range."""
    if table is None:
        return ()
    if not isinstance(table, list) or not all(isinstance(t, dict) for t in table):
        raise IdentifyError("calibrate.start", "must be an array of tables ([[calibrate.start]]), each setting every "
                                               "parameter of [calibrate.parameters]")
    out = []
    for i, t in enumerate(table):
        where = f"calibrate.start[{i}]"
        extra = sorted(set(t) - set(space.names))
        if extra:
            from cosim.suggest import unknown
            raise IdentifyError(where, unknown("parameter of [calibrate.parameters]", extra[0], space.names))
        missing = [n for n in space.names if n not in t]
        if missing:
            raise IdentifyError(where, f"sets no value for {', '.join(missing)} (a start is a whole setting)")
        for n, b, c in zip(space.names, space.bounds, space.choices):
            v = t[n]
            if c is not None and v not in c:
                raise IdentifyError(f"{where}.{n}", f"must be one of {', '.join(map(str, c))}, got {v!r}")
            if c is None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not b[0] <= v <= b[1]):
                raise IdentifyError(f"{where}.{n}", f"must be a number in [{b[0]:g}, {b[1]:g}], got {v!r}")
        out.append({n: (t[n] if c is not None else float(t[n])) for n, c in zip(space.names, space.choices)})
    return tuple(out)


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
    search_study(study, "calibrate")  # checks search_body
    body = t.get("search_body", "exudyn")
    rescore = int(t.get("rescore_best", 5 if body != "exudyn" else 0))
    if rescore < 0 or (body == "exudyn" and rescore):
        raise IdentifyError("calibrate.rescore_best", "must be >= 0, and only with search_body = \"numba\" (the best "
                                                      "trials of a search on the twin re-scored on Exudyn)")
    start = parse_start(t.get("start"), space)
    if len(start) > trials:
        raise IdentifyError("calibrate.start", f"{len(start)} starts, more than the {trials} trials")
    resume_from = None
    if "resume_from" in t:
        r = t["resume_from"]
        if not isinstance(r, str) or not r:
            raise IdentifyError("calibrate.resume_from", f"must be the path of a trials.json, got {r!r}")
        resume_from = (Path(study.path).parent / r).resolve()
        if not resume_from.is_file():
            raise IdentifyError("calibrate.resume_from", f"{resume_from}: no such file (a {LEDGER_FILE} written "
                                                         f"by a calibration's cosim run)")
    return CalibrationPlan(space, targets, sampler, trials, batch, seed, body, min(rescore, trials), start,
                           resume_from)


def probe_evaluations(study) -> Evaluations:
    """The probe parameter set's evaluation, the middle of the box: what ``cosim validate`` builds and
    what identifies the folder (computed once per study)."""
    def make():
        plan = calibration_plan(study)
        return plan_evaluations(search_study(study, "calibrate"), [probe_params(plan.space)],
                                [t.spec for t in plan.targets])
    return cached(study, "evaluations", make)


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


#: the [calibrate] fields that say when to stop, or where earlier trials come from, not what a trial is
STOPPING = ("trials", "rescore_best", "resume_from")


def _identity(study, plan: CalibrationPlan) -> dict:
    """What the folder's trials depend on: the calibration table, the probe evaluation's run ids
    (those carry the units' code, FMU hashes, defaults and the orchestrator; only the trials'
    parameters differ between trials) and the scoring code's source (SCORING_MODULES). Not the
    number of trials nor of the trials re-scored: trial N is the same whatever the total (each
    batch's sampler is seeded by its batch number), so a calibration can be continued to more
    trials, or closed early, on the same journal."""
    table = {k: v for k, v in study.data["calibrate"].items() if k not in STOPPING}
    return {"calibrate": table, "probe_run_ids": [r.run_id for r in probe_evaluations(study).planned()],
            "scoring": scoring_source(), "study": study.name}


#: the modules that turn a trial's runs into its metrics and score: a trial told to the journal keeps
#: the score they gave, so a change to any of them makes the folder's (and a ledger's) trials stale
SCORING_MODULES = ("metrics.py", "analysis.py", "hysteresis.py", "paper.py", "identify/targets.py",
                   "identify/evaluations.py")


def scoring_source() -> str:
    from cosim.identity import source_hash
    here = Path(__file__).resolve().parent.parent
    return source_hash(tuple(str(here / m) for m in SCORING_MODULES))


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
        why = identity_differences(old.get("identity", {}), new, SCORING_MODULES)
        if not force:
            raise ResultsError(f"{out_dir}: its trials were computed under another identity ({'; '.join(why)}); "
                               f"use another --out, or --force to set them aside and start over")
    dest = out_dir / "superseded" / time.strftime("%Y%m%dT%H%M%S")
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("calibration.json", "optuna.journal", "evaluations", "calibration.parquet", "best.toml", RESCORE_FILE,
                 LEDGER_FILE, "manifest.json", "parts"):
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
        if study.overrides:  # the command line's --set over the file
            about["overrides"] = dict(study.overrides)
        write_json({"study": study.name, **about, "identity": _identity(study, plan),
                    "calibration": {"sampler": plan.sampler, "trials": plan.trials, "batch": plan.batch,
                                    "seed": plan.seed, "parameters": plan.space.names,
                                    "bounds": {n: list(b) if b is not None else list(c) for n, b, c in
                                               zip(plan.space.names, plan.space.bounds, plan.space.choices)},
                                    "angles": [t.spec.name for t in plan.targets if t.spec.kind in ANGLE_KINDS],
                                    "targets": {t.spec.name: {"value": t.value, "tol": t.tol, "weight": t.weight}
                                                for t in plan.targets},
                                    "target_order": [t.spec.name for t in plan.targets],
                                    "search_body": plan.search_body, "rescore_best": plan.rescore_best,
                                    "simulated_s_per_evaluation": evaluation_cost_s([t.spec for t in
                                                                                     plan.targets])}},
                   out_dir / "calibration.json")
        ostudy = open_calibration(out_dir, study.name, plan)
        identity = _identity(study, plan)
        if plan.resume_from is not None:
            try:
                added = seed_journal(ostudy, read_ledger(plan.resume_from, identity, "calibrate.resume_from",
                                                          SCORING_MODULES),
                                     plan.space, "calibrate.resume_from")
            except IdentifyError as e:
                from ..study.errors import StudyError
                raise StudyError(study.path, e.field, e.message) from None
            if added:
                stream.write(f"calibration: {added} trials from the ledger {plan.resume_from}\n")
        if plan.start and not ostudy.get_trials(deepcopy=False):  # once: the journal keeps them queued
            for setting in plan.start:
                ostudy.enqueue_trial(setting)
        specs = [t.spec for t in plan.targets]
        searched = search_study(study, "calibrate")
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
                # the batch number counts the trials asked so far (a queued start is not asked yet)
                k = sum(t.state != State.WAITING for t in trials) // plan.batch
                ostudy.sampler = _sampler(plan, k)
                asked = [ostudy.ask() for _ in range(min(plan.batch, plan.trials - len(done)))]
                numbers, params = [t.number for t in asked], [_suggest(t, plan.space) for t in asked]
            ev = plan_evaluations(searched, params, specs)
            stream.write(f"calibration: batch {k}, trials {numbers[0]}-{numbers[-1]} of {plan.trials} "
                         f"({len(ev.configs)} runs{', on the twin' if plan.search_body != 'exudyn' else ''})\n")
            bdir = out_dir / "evaluations" / f"batch-{k:03d}"
            run_batch(evaluations_batch(study, ev, f"{study.name}-batch-{k:03d}", about), bdir, stream=stream,
                      force=force, **kw)
            values = metric_values(ev, ResultStore(bdir), specs, study.analysis()["delta_13_reading"])
            for num, (_, row) in zip(numbers, values.iterrows()):
                measured = {t.spec.name: float(row[t.spec.name]) for t in plan.targets}
                settled = {t.spec.name: bool(row[t.spec.name + SETTLED]) for t in plan.targets}
                _record(ostudy, num, {**{f"metric.{n}": v for n, v in measured.items()},
                                      **{f"settled.{n}": v for n, v in settled.items()},
                                      **{f"spread.{t.spec.name}": float(row[t.spec.name + SPREAD]) for t in plan.targets},
                                      **{f"note.{t.spec.name}": str(row[t.spec.name + NOTE]) for t in plan.targets},
                                      "batch": k})
                ostudy.tell(num, score(plan.targets, measured, settled))
            write_ledger(ostudy, identity, out_dir / LEDGER_FILE)
        if plan.rescore_best:
            write_parquet(_rescore(study, plan, ostudy, out_dir, about, stream, force, kw), out_dir / RESCORE_FILE)
        table = calibration_table(ostudy, plan, out_dir)
        write_parquet(table, out_dir / "calibration.parquet")
        write_ledger(ostudy, identity, out_dir / LEDGER_FILE)
        write_best(table, plan, out_dir / "best.toml")
    return table


#: the columns of a trial re-scored on the Exudyn body (exudyn.score, exudyn.metric.NAME, ...), kept in
#: RESCORE_FILE beside the journal (optuna does not change a finished trial)
EXUDYN = "exudyn."
RESCORE_FILE = "rescore-exudyn.parquet"


def _rescore(study, plan: CalibrationPlan, ostudy, out_dir: Path, about: dict, stream, force: bool,
             kw: dict) -> pd.DataFrame:
    """Multi-fidelity: the ``rescore_best`` best trials of a search on the twin, evaluated again on the
    Exudyn body (the body of record) in evaluations/rescore-exudyn/ (resumable): one row per trial with
    its Exudyn score and metrics."""
    import optuna
    done = [t for t in ostudy.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    best = sorted(done, key=lambda t: (t.value, t.number))[:plan.rescore_best]
    specs = [t.spec for t in plan.targets]
    ev = plan_evaluations(study, [dict(t.params) for t in best], specs)
    stream.write(f"calibration: re-scoring the {len(best)} best trials ({', '.join(str(t.number) for t in best)}) "
                 f"on the Exudyn body ({len(ev.configs)} runs)\n")
    rdir = out_dir / "evaluations" / "rescore-exudyn"
    run_batch(evaluations_batch(study, ev, f"{study.name}-rescore-exudyn", about), rdir, stream=stream, force=force,
              **kw)
    values = metric_values(ev, ResultStore(rdir), specs, study.analysis()["delta_13_reading"])
    rows = []
    for t, (_, row) in zip(best, values.iterrows()):
        measured = {tg.spec.name: float(row[tg.spec.name]) for tg in plan.targets}
        settled = {tg.spec.name: bool(row[tg.spec.name + SETTLED]) for tg in plan.targets}
        rows.append({"trial": t.number, f"{EXUDYN}score": score(plan.targets, measured, settled),
                     **{f"{EXUDYN}metric.{n}": v for n, v in measured.items()},
                     **{f"{EXUDYN}settled.{n}": v for n, v in settled.items()},
                     **{f"{EXUDYN}spread.{tg.spec.name}": float(row[tg.spec.name + SPREAD]) for tg in plan.targets},
                     **{f"{EXUDYN}note.{tg.spec.name}": str(row[tg.spec.name + NOTE]) for tg in plan.targets}})
    return pd.DataFrame(rows)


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


def calibration_table(ostudy, plan: CalibrationPlan, out_dir: Path | None = None) -> pd.DataFrame:
    rows = []
    for t in ostudy.get_trials(deepcopy=False):
        rec = {"trial": t.number, "state": t.state.name, "score": t.value if t.value is not None else math.nan,
               "batch": t.user_attrs.get("batch")}
        rec.update({f"param.{k}": v for k, v in t.params.items()})
        rec.update({k: v for k, v in t.user_attrs.items() if k.startswith(("metric.", "settled.", "spread.", "note."))})
        rows.append(rec)
    df = pd.DataFrame(rows).sort_values("trial").reset_index(drop=True)
    if out_dir is not None and (Path(out_dir) / RESCORE_FILE).is_file():
        df = df.merge(pd.read_parquet(Path(out_dir) / RESCORE_FILE), on="trial", how="left")
    df["best_so_far"] = df["score"].cummin()
    return df


def best_trial(table: pd.DataFrame) -> pd.Series:
    """The best complete trial: by its Exudyn score where trials were re-scored on Exudyn (a search on
    the twin), else by its score."""
    ok = table[table["state"] == "COMPLETE"]
    col = f"{EXUDYN}score"
    if col in ok and ok[col].notna().any():
        return ok.loc[ok[col].idxmin()]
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
    ex = best.get(f"{EXUDYN}score")
    on = (f"score D = {ex:.3f} on the Exudyn body ({best['score']:.3f} on the twin the search ran on)"
          if ex is not None and ex == ex else f"score D = {best['score']:.3f}")
    head = (f"# The best trial ({int(best['trial'])}) of the calibration: {on} (D <= 1: the targets are met on "
            f"average). Paste into a study file.\n")
    path.write_text(head + tomli_w.dumps(snippet))
    return path
