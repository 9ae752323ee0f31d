"""Studies to batches: plan a study's runs with their identities, validate, and execute them on the core.

The core (cosim.batch) runs any batch of RunConfigs with its guarantees (docs/reliability.md);
this module adds what is the quadruped application's: the controller contract, the study file in
the manifest, and planning a folder's study anew for ``cosim status``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from cosim.batch import Batch, StudyOutcome, folder_status, plan_runs, run_batch
from cosim.child import ChildCrashed, ChildError, shared_child
from cosim.results import ResultStore
from cosim.system import ValidationError

from .provenance import PACKAGES
from .study import Study, StudyError, load_study


def batch(study: Study) -> Batch:
    """The study's runs with their full identities, and what the manifest records about the study."""
    about = {"study_file": str(study.path), "study_text": study.text, "quick": study.quick, "kind": study.kind,
             "analysis": study.analysis()}
    if study.overrides:  # the command line's --set, --duration, --step-size over the file
        about["overrides"] = dict(study.overrides)
    if study.kind == "sensitivity":  # the samples' evaluations, with which runs make which metric
        from .identify import sensitivity_batch
        return sensitivity_batch(study, about)
    return Batch(study.name, plan_runs(study.runs()), about, source=str(study.path), packages=PACKAGES)


def prestart(study: Study, workers: int = 1) -> None:
    """Start the warm run processes before validating and planning (their imports overlap that)."""
    from cosim.batch import preload_modules
    from cosim.child import pool
    pool(max(1, workers), preload=preload_modules(Batch(study.name, [_light(r) for r in study.runs()[:1]])))


def _light(cfg):
    from cosim.batch import PlannedRun
    return PlannedRun("", cfg, {})


def run_study_outcome(study: Study, out_dir: Path, **kw) -> StudyOutcome:
    out = run_batch(batch(study), Path(out_dir), **kw)
    if study.kind == "sensitivity":
        from .identify import finish_sensitivity
        finish_sensitivity(study, Path(out_dir))
    return out


def run_study(study: Study, out_dir: Path, progress: bool = True, stream=None, serial: bool = True,
              workers: int | None = None, scheduler: str | None = None, timeout_s: float | None = None,
              force: bool = False, retry_failed: bool = False, dask: bool = False) -> ResultStore:
    """Run every pending run of ``study`` into ``out_dir`` (cosim.batch.run_batch); returns the store."""
    return run_study_outcome(study, out_dir, progress=progress, stream=stream, serial=serial, workers=workers,
                             scheduler=scheduler, timeout_s=timeout_s, force=force, retry_failed=retry_failed,
                             dask=dask).store


def replan(manifest: dict):
    """The manifest's study planned with the current code and FMUs (for cosim status)."""
    path = Path(manifest.get("study_file", ""))
    if not path.is_file():
        raise StudyError(path, "", "the study file is gone: cannot compare with the current model")
    if manifest.get("ssp"):
        from .ssp import ssp_batch
        return ssp_batch(path).runs
    from .study.overrides import from_record
    return batch(load_study(path, quick=bool(manifest.get("quick")),
                            overrides=from_record(manifest.get("overrides") or {}))).runs


def status(out_dir: Path) -> dict:
    return folder_status(Path(out_dir), replan)


#: controller parameters that must agree with the body's posture (set on both by system.knees and
#: system.hip_height), passed to the behaviour stage although the contract does not list them
POSTURE_COUPLED = frozenset({"knee_dir_fore", "knee_dir_hind", "hip_height"})


def validate(study: Study) -> list[int]:
    """Everything short of running: the contract of each unit that declares one (its interface),
    then every distinct run set-up built, connected and initialised in a child process, then the
    contract's behaviour (the controller driven alone against the study's body, with the contract's
    and the posture's parameters that every run shares: values a study varies on purpose, and
    non-contract tuning such as a stance-line offset, are the study's choice, not the controller's
    conformance). Raises ValidationError with every problem of the stage that failed."""
    from .behaviour import Posture
    from .contract import CONTRACTS, FAIL, behaviour_rows, check_fmu, non_contract_parameters, requirements
    runs = study.runs()
    h = runs[0].step_size_s
    per_unit: dict[str, list[dict]] = {}
    for r in runs:
        for u in r.units:
            per_unit.setdefault(u.name, []).append(dict(u.parameters))
    missing = object()
    shared = {name: {k: v for k, v in ps[0].items() if all(p.get(k, missing) == v for p in ps)}
              for name, ps in per_unit.items()}
    contracted = [(name, u) for name, u in study.system.units.items() if u.contract and u.fmu_path is not None]

    def rows_text(name, u, rows):
        return [f"{name} FMU {u.fmu_path} ({name}.fmu): {r.item}: expected {r.expected}, found {r.found}"
                for r in rows]
    problems = []
    for name, u in contracted:
        rep = check_fmu(u.fmu_path, u.contract, step_size_s=h, features=requirements(study))
        problems += rows_text(name, u, rep.problems)
        for pname, where in non_contract_parameters(study).items():
            print(f"cosim: warning: {study.path}: {name} parameter '{pname}' ({', '.join(where)}) is not in "
                  f"the {u.contract} contract: a controller swapped in may not have it "
                  f"(docs/controller-contract.md)", file=sys.stderr)
    if problems:
        raise ValidationError(problems, str(study.path))
    problems = check_setups_isolated(runs, str(study.path))
    if problems:
        raise ValidationError(problems, str(study.path))
    posture = Posture.of_body(shared["body"]) if "body" in shared else None
    for name, u in contracted:
        # the controller as its contract sees it: contract parameters, and the posture it shares with
        # the body (knees and stance depth, which system.knees / system.hip_height set on both). The
        # study's other non-contract tuning (stance-line offsets, coupling gains, landing constants)
        # is its own choice; it was warned about above.
        known = {v.name for v in CONTRACTS[u.contract].variables if v.causality == "parameter"} | POSTURE_COUPLED
        pars = {k: v for k, v in shared.get(name, {}).items() if k in known}
        problems += rows_text(name, u, [r for r in behaviour_rows(u.fmu_path, pars, posture, h)
                                        if r.status == FAIL])
    if problems:
        raise ValidationError(problems, str(study.path))
    return [r.index for r in runs]


def check_setups_isolated(runs, source: str) -> list[str]:
    """Build and initialise every distinct run set-up in a child process (an FMU that crashes on
    instantiation cannot take the orchestrator with it)."""
    try:
        return shared_child().call("cosim.run:check_setups", (runs, source))
    except ChildCrashed as e:
        return [f"the process crashed while instantiating and initialising the units ({e.reason})"]
    except ChildError as e:
        return [f"setting up the units failed: {str(e).splitlines()[0]}"]


def print_warnings(study: Study, stream=None) -> None:
    for w in study.warnings:
        print(f"cosim: warning: {w}", file=stream or sys.stderr)
