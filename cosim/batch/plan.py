"""A batch and its plan: the runs with their identities, the manifest, and the checks made before
anything runs (the options, the output folder: one study and one identity per folder)."""
from __future__ import annotations

import math
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import identity as ident
from ..child import pool
from ..config import RunConfig
from ..errors import ExecutionError
from ..master import RunStatus
from ..results import ResultStore, check_out_dir, git_commit, is_transient, package_versions, read_manifest

_ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss|inproc)://[^\s/]+$")


@dataclass(frozen=True)
class PlannedRun:
    run_id: str
    config: RunConfig
    identity: dict


@dataclass
class Batch:
    """The runs of one study. ``name`` is the study's name (a folder holds one study); ``about`` is the
    application's description of the study for the manifest (its file, its text, variant, ...)."""

    name: str
    runs: list[PlannedRun]
    about: dict = field(default_factory=dict)
    source: str = ""  # the study file, for error messages
    #: distributions whose versions the manifest records besides the core's (the application's own,
    #: the libraries its units compute with)
    packages: tuple[str, ...] = ()


def plan_runs(configs: list[RunConfig]) -> list[PlannedRun]:
    """Give every configuration its full identity and the run id hashed from it."""
    out = []
    for cfg in configs:
        cfg, idn, rid = ident.identify(cfg)
        out.append(PlannedRun(rid, cfg, idn))
    return out


def manifest(batch: Batch) -> dict:
    fmus = {u.fmu_sha256: {"path": u.fmu, "unit": u.name} for r in batch.runs for u in r.config.units if u.fmu}
    return {
        "study": batch.name,
        **batch.about,
        "runs": [{"run_id": r.run_id, "index": r.config.index, "config": r.config.to_dict(), "identity": r.identity}
                 for r in batch.runs],
        "fmus": fmus,
        "versions": package_versions(batch.packages),
        "git_commit": git_commit(),
    }


def identity_changes(old_manifest: dict, runs: list[PlannedRun]) -> list[str]:
    """Why the folder's runs are not this plan's runs, in words (what changed)."""
    old = [r.get("identity") or {"config": r.get("config")} for r in old_manifest.get("runs", [])]
    return ident.describe_changes(old, [r.identity for r in runs])


def check_folder(out_dir: Path, batch: Batch, force: bool = False) -> list[str]:
    """Refuse to mix: the folder must hold nothing, or this study's runs under the same identity.

    With ``force`` a folder of another identity (or study) is accepted: the parts that are not in this
    plan and the old manifest are moved to ``superseded/<time>/``; parts still in the plan are kept
    (their id is their identity). Returns a line per change when something was set aside."""
    check_out_dir(out_dir)
    man_path = out_dir / "manifest.json"
    parts = out_dir / "parts"
    if not man_path.exists():
        if parts.is_dir() and any(parts.iterdir()) and not force:
            raise ExecutionError(f"{out_dir}: has parts/ but no manifest.json (not a folder of this study); "
                                 f"use another --out, or --force to set them aside")
        return []
    old = read_manifest(out_dir)
    runs = batch.runs
    new_ids = [r.run_id for r in runs]
    old_ids = [r.get("run_id") for r in old["runs"]]
    if old["study"] != batch.name:
        why = [f"this folder holds the results of study '{old['study']}' ({old.get('study_file', '?')}), "
               f"not of '{batch.name}' ({batch.source or '?'}): a folder belongs to one study"]
    elif old_ids != new_ids:
        why = identity_changes(old, runs) or ["the runs of the study changed"]
    else:
        return []
    if not force:
        raise ExecutionError(f"{out_dir}: refusing to mix results of different identities:\n  - "
                             + "\n  - ".join(why)
                             + f"\nUse --out NEW for a fresh folder, or --force to set the {len(old_ids)} old "
                               f"run(s) aside (moved to {out_dir}/superseded/) and compute this study.")
    dest = out_dir / "superseded" / time.strftime("%Y%m%d-%H%M%S")
    dest.mkdir(parents=True, exist_ok=True)
    keep = set(new_ids)
    if parts.is_dir():
        for d in parts.iterdir():
            if d.name not in keep:
                (dest / "parts").mkdir(exist_ok=True)
                shutil.move(str(d), str(dest / "parts" / d.name))
    shutil.move(str(man_path), str(dest / "manifest.json"))
    return why


def check_options(workers, scheduler, timeout_s) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ExecutionError(f"--workers must be an integer >= 1, got {workers!r}")
    if timeout_s is not None and not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s)
                                      and timeout_s > 0):
        raise ExecutionError(f"--timeout must be a number of seconds > 0, got {timeout_s!r}")
    if scheduler is not None and not _ADDRESS.match(str(scheduler)):
        raise ExecutionError(f"--scheduler {scheduler!r}: not a Dask scheduler address; expected e.g. "
                             f"tcp://HOST:8786")


def pending_runs(store: ResultStore, runs: list[PlannedRun], retry_failed: bool = False) -> tuple[list, dict]:
    """The runs to compute now, and why each earlier attempt is not kept ({run_id: reason})."""
    todo, why = [], {}
    for r in runs:
        row, problem = store.check(r.run_id)
        if row is None:
            todo.append(r)
            if problem != "not run":
                why[r.run_id] = problem
        elif row["status"] != RunStatus.OK.value and (retry_failed or is_transient(row["reason"])):
            todo.append(r)
            why[r.run_id] = f"retrying the failed run ({row['reason'][:60]})"
    return todo, why


def preload_modules(batch: Batch) -> tuple[str, ...]:
    """What a run process should import before its first task: the run machinery and every unit
    type's and observer's module that the batch names."""
    mods = ["cosim.run"]
    for r in batch.runs[:1] + batch.runs[-1:]:
        mods += [u.type.split(":")[0] for u in r.config.units if u.type]
        mods += [o.type.split(":")[0] for o in r.config.observers]
    return tuple(dict.fromkeys(mods))


def prestart(batch: Batch, workers: int = 1) -> None:
    """Start the warm run processes now (they import while the caller validates and plans)."""
    pool(max(1, workers), preload=preload_modules(batch))
