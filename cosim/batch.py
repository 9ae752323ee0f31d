"""Run a batch of runs (a study): every run is an independent task, in a child process or on Dask.

The batch is generic: a list of :class:`PlannedRun` (a RunConfig, its identity and run id) and a
description of the study they come from (its name and, for the manifest, whatever the
application records about it). Applications plan; this module executes.

Guarantees (docs/reliability.md):

* **identity** — each run is identified by the hash of everything that determines its result
  (cosim.identity); a folder whose runs were computed under another identity is refused with what
  changed, unless ``force`` sets the old runs aside;
* **one study per folder**, **one writer per folder** (a lock file holding the pid);
* **atomic, checked parts** — a run is complete only when all its parts agree with its run.json;
  anything else is rerun;
* **isolation** — runs execute in a child process (cosim.child) that can die alone: a segfaulting
  FMU fails its run with ``crash: signal 11 (SIGSEGV)`` and the study goes on;
* **retry** — failures for a transient reason (timeout, crash, worker death, task error) are
  retried by a rerun; ``retry_failed`` retries every failed run.

Results do not depend on where or in which order runs execute: each run is deterministic, and
merged views are written in the study's run order.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import identity as ident
from .errors import ExecutionError  # noqa: F401  (raised here, re-exported)
from .child import Child, ChildCrashed, ChildError, ChildTimeout, NeedsFreshProcess, pool, shared_child
from .config import RunConfig
from .fmu_cache import stored_fmu
from .master import RunStatus
from .results import (FolderLock, ResultStore, check_out_dir, git_commit, is_transient, package_versions,
                      read_manifest, write_json)

PROGRESS_TOPIC = "cosim-progress"
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1"}
#: Extra wall time a child gets beyond --timeout before it is killed (the run's own observer fails it
#: gracefully at --timeout, with its results so far; the kill is for code that never returns).
KILL_GRACE_S = 30.0
SCHEDULER_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss|inproc)://[^\s/]+$")


#: How often a run is retried when its process was killed from outside (SIGKILL: the out-of-memory
#: killer, an operator) or the run needs a fresh process: neither is the run's fault. One rule for
#: every executor (the local pool and the child under a Dask worker); a Dask worker's own death is
#: Dask's to retry (``retries=1`` on each task).
RETRIES_NOT_THE_RUNS_FAULT = 1


def retry_after(error: BaseException, tries: int) -> bool:
    """Whether a run whose process failed with ``error`` after ``tries`` retries is tried again."""
    if tries >= RETRIES_NOT_THE_RUNS_FAULT:
        return False
    if isinstance(error, ChildCrashed):
        return error.returncode == -signal.SIGKILL  # killed from outside; a crash of its own fails the run
    return isinstance(error, NeedsFreshProcess)


@dataclass
class StudyOutcome:
    store: ResultStore
    total: int
    ok: int
    failed: int
    reasons: dict[str, str] = field(default_factory=dict)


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


def connect(scheduler: str, timeout_s: float = SCHEDULER_TIMEOUT_S):
    """A Dask client for ``scheduler``; an unreachable one is an ExecutionError after ``timeout_s``."""
    from distributed import Client
    try:
        return Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as e:
        raise ExecutionError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within {timeout_s:g} s "
                             f"({type(e).__name__}: {e})") from None


class _Bar:
    """Progress over runs: done out of total, failures so far, the ETA, and the running runs' own
    progress. On a terminal a tqdm bar; otherwise one line per decile of the runs (a log file
    stays short)."""

    def __init__(self, total: int, stream, enabled: bool):
        self.total, self.stream, self.enabled = total, stream, enabled and total > 0
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.running: dict[str, float] = {}
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._shown = 0       # runs finished as last shown
        self._decile = 0      # non-TTY: deciles written
        self._last = 0.0
        self._tqdm = None
        if self.enabled and self.tty:
            from tqdm import tqdm
            self._tqdm = tqdm(total=total, file=stream, unit="run", dynamic_ncols=True, smoothing=0.1,
                              bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} runs [{elapsed}<{remaining}]{postfix}")
            self._tqdm.set_postfix_str("failed 0", refresh=False)

    def _postfix(self) -> str:
        run = " ".join(f"{r[:6]} {100 * f:.0f}%" for r, f in sorted(self.running.items())[:3])
        return f"failed {self.failed}" + (f"; running {run}" if run else "")

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        n = self.done + self.failed
        now = time.perf_counter()
        if self._tqdm is not None:
            if n > self._shown:
                self._tqdm.update(n - self._shown)
                self._shown = n
            if force or now - self._last >= 0.5:
                self._last = now
                self._tqdm.set_postfix_str(self._postfix())
            return
        while self._decile < 10 and n * 10 >= (self._decile + 1) * self.total:
            self._decile += 1
            el = now - self.t0
            eta = el / n * (self.total - n) if n else float("nan")
            self.stream.write(f"runs: {n}/{self.total} done ({10 * self._decile}%), {self.failed} failed, "
                              f"elapsed {el:.0f} s, ETA {eta:.0f} s\n")
            self.stream.flush()

    def close(self) -> None:
        if self._tqdm is not None:
            self.update(force=True)
            self._tqdm.close()
            self._tqdm = None


class _Running:
    """Markers of runs in progress (``.running/<run_id>.json``: pid and host), for ``cosim status``
    and for killing the process that holds a run."""

    def __init__(self, out_dir: Path):
        self.dir = out_dir / ".running"

    def start(self, run_id: str, pid: int, host: str, worker: str = "", worker_pid: int | None = None) -> None:
        write_json({"run_id": run_id, "pid": pid, "host": host, "worker": worker, "worker_pid": worker_pid,
                    "since": time.time()}, self.dir / f"{run_id}.json")

    def end(self, run_id: str) -> None:
        (self.dir / f"{run_id}.json").unlink(missing_ok=True)

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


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


def run_batch(batch: Batch, out_dir: Path, progress: bool = True, stream=None, serial: bool = True,
              workers: int | None = None, scheduler: str | None = None, timeout_s: float | None = None,
              force: bool = False, retry_failed: bool = False, dask: bool = False) -> StudyOutcome:
    """Run every pending run of ``batch`` into ``out_dir`` (see the module docstring).

    ``serial``: one child process, one run after another. Otherwise ``workers`` warm child processes
    of this machine run the runs in parallel (default: one per core), or, with ``scheduler``, the
    workers of that Dask cluster (each runs its runs in a child process of its own); ``dask`` uses an
    embedded Dask LocalCluster instead of the children (its dashboard, the Dask code path)."""
    stream = stream or sys.stderr
    out_dir = Path(out_dir)
    check_options(workers, scheduler, timeout_s)
    runs = batch.runs
    check_out_dir(out_dir)
    with FolderLock(out_dir):
        set_aside = check_folder(out_dir, batch, force)
        if set_aside:
            stream.write(f"--force: set aside the old results of {out_dir} ({'; '.join(set_aside)[:200]})\n")
        client = connect(scheduler) if scheduler else None
        store = ResultStore(out_dir)
        try:
            store.write_manifest(manifest(batch))
            todo, why = pending_runs(store, runs, retry_failed)
            n_done = len(runs) - len(todo)
            if n_done:
                stream.write(f"{n_done} of {len(runs)} runs already complete in {out_dir}; resuming\n")
            for rid, w in list(why.items())[:10]:
                stream.write(f"  rerunning {rid}: {w}\n")
            if not serial and scheduler is None and len(todo) <= 1:
                serial = True  # a second process for one run only costs its start-up; results are the same
            bar = _Bar(len(todo), stream, progress)
            running = _Running(out_dir)
            running.clear()

            def finished(run: PlannedRun, result: dict) -> None:
                store.write_encoded(run.run_id, result["files"])
                running.end(run.run_id)
                if result["status"] == RunStatus.OK.value:
                    bar.done += 1
                else:
                    bar.failed += 1
                bar.running.pop(run.run_id, None)
                bar.update(force=True)

            def message(m, worker: str = "") -> None:
                if m[0] == "start":
                    running.start(m[1], m[2], m[3], worker, m[4] if len(m) > 4 else None)
                    bar.running[m[1]] = 0.0
                elif m[0] == "progress" and m[1] in bar.running:
                    bar.running[m[1]] = m[2] / max(1, m[3])
                    bar.update()

            try:
                if serial:
                    _run_pool(todo, batch, finished, message, 1, timeout_s)
                elif scheduler or dask:
                    if todo:
                        _run_dask(todo, batch.source, finished, message, bar, workers, client, timeout_s)
                else:
                    _run_pool(todo, batch, finished, message, workers or os.cpu_count() or 1, timeout_s)
            finally:
                bar.close()
                running.clear()
                store.merge([r.run_id for r in runs])
        finally:
            if client is not None:
                client.close()
    return _outcome(store, runs)


def _outcome(store: ResultStore, runs: list[PlannedRun]) -> StudyOutcome:
    rows = store.complete_rows([r.run_id for r in runs])
    ok = sum(1 for r in rows.values() if r["status"] == RunStatus.OK.value)
    failed = {rid: r["reason"] for rid, r in rows.items() if r["status"] != RunStatus.OK.value}
    return StudyOutcome(store, len(runs), ok, len(failed), failed)


def _hard_limit(timeout_s: float | None) -> float | None:
    return timeout_s * 1.1 + KILL_GRACE_S if timeout_s else None


def _in_child(child, run: PlannedRun, source: str, timeout_s, on_message) -> dict:
    """One run in ``child``; a crash, a kill or an error outside the run becomes a failed run, after
    the retries of :func:`retry_after`."""
    from .run import encoded, failed_output
    tries = 0
    while True:
        try:
            return child.call("cosim.run:child_task", (run.config, run.run_id, run.identity, source, timeout_s),
                              on_message=on_message, timeout_s=_hard_limit(timeout_s))
        except ChildCrashed as e:
            if retry_after(e, tries):
                tries += 1
                continue
            reason = e.reason
        except ChildTimeout as e:
            reason = str(e)
        except ChildError as e:
            reason = f"task-error: {str(e).splitlines()[0]}"
        return encoded(failed_output(run.config, run.run_id, reason), run.run_id)


def _run_pool(todo: list[PlannedRun], batch: Batch, finished, message, n: int, timeout_s) -> None:
    """The runs on ``n`` warm child processes of this machine, each taking the next run when it is free.

    A crash fails its run (``crash: signal 11 (SIGSEGV)``) and the child is restarted for the next; a
    child killed from outside (SIGKILL, e.g. by the out-of-memory killer) has its run retried
    (:func:`retry_after`, the rule of every executor); a child that exceeds the hard time limit is
    killed (``timeout``)."""
    from multiprocessing.connection import wait as wait_any
    from .run import encoded, failed_output

    kids = pool(max(1, min(n, len(todo))), preload=preload_modules(batch))
    queue = list(todo)
    busy: dict[Child, tuple[PlannedRun, float | None]] = {}
    tries: dict[str, int] = {}
    hard = _hard_limit(timeout_s)

    def fail(run: PlannedRun, reason: str) -> None:
        finished(run, encoded(failed_output(run.config, run.run_id, reason), run.run_id))

    def again(run: PlannedRun, error: BaseException) -> bool:
        """Queue the run again if :func:`retry_after` says so."""
        if not retry_after(error, tries.get(run.run_id, 0)):
            return False
        tries[run.run_id] = tries.get(run.run_id, 0) + 1
        queue.insert(0, run)
        return True

    def take(child: Child) -> None:
        run = queue.pop(0)
        try:
            child.submit("cosim.run:child_task", (run.config, run.run_id, run.identity, batch.source, timeout_s))
        except ChildCrashed as e:  # the child died before it took the run: the run itself is not at fault
            if tries.get(run.run_id, 0) >= RETRIES_NOT_THE_RUNS_FAULT:
                fail(run, e.reason)
            else:
                tries[run.run_id] = tries.get(run.run_id, 0) + 1
                queue.insert(0, run)
            return
        busy[child] = (run, time.monotonic() + hard if hard else None)

    try:
        while queue or busy:
            for c in kids:
                if c not in busy and queue:
                    take(c)
            if not busy:
                continue
            conns = {c.connection: c for c in busy}
            for conn in wait_any(list(conns), timeout=0.5):
                child = conns[conn]
                run, _ = busy[child]
                try:
                    while True:
                        got = child.receive(0.0)
                        if got is None:
                            break
                        kind, payload = got
                        if kind == "msg":
                            m = payload
                            message((*m, m[2]) if m[0] == "start" else m, "local")
                        else:
                            del busy[child]
                            finished(run, payload)
                            break
                except ChildCrashed as e:
                    del busy[child]
                    if not again(run, e):
                        fail(run, e.reason)
                except NeedsFreshProcess as e:
                    del busy[child]
                    if not again(run, e):
                        fail(run, "task-error: needs a fresh process even in a new one")
                except ChildError as e:
                    del busy[child]
                    fail(run, f"task-error: {str(e).splitlines()[0]}")
            now = time.monotonic()
            for child, (run, deadline) in list(busy.items()):
                if deadline is not None and now > deadline:
                    child.stop()
                    del busy[child]
                    fail(run, f"timeout: killed after {hard:g} s of wall time")
    except BaseException:
        for child in busy:  # their runs will not be recorded: stop them, a rerun resumes
            child.stop()
        raise


# ---------------------------------------------------------------- Dask

def _fmu_payload(runs: list[PlannedRun]) -> dict[str, bytes]:
    """Every FMU the runs use, by sha256 (it travels with the tasks: a restarted worker gets it again)."""
    out = {}
    for r in runs:
        for u in r.config.units:
            if u.fmu and u.fmu_sha256 not in out:
                out[u.fmu_sha256] = Path(u.fmu).read_bytes()
    return out


def _localize(cfg: RunConfig, fmus: dict[str, bytes]) -> RunConfig:
    """The configuration with each FMU path pointing at this machine's stored copy (same content)."""
    from dataclasses import replace
    return cfg.with_units(tuple(replace(u, fmu=str(stored_fmu(fmus[u.fmu_sha256], u.fmu_sha256))) if u.fmu else u
                                for u in cfg.units))


def dask_task(run: PlannedRun, fmus: dict[str, bytes], source: str, timeout_s: float | None) -> dict:
    """One run on a Dask worker, in the worker's own child process."""
    from dataclasses import replace
    run = replace(run, config=_localize(run.config, fmus))
    queue = None
    try:
        from distributed import Queue
        queue = Queue(PROGRESS_TOPIC)
    except Exception:  # progress is best effort
        queue = None

    def on_message(m) -> None:
        if m[0] == "start":  # the worker's own pid too: the process whose death a retry covers
            m = (*m, os.getpid())
        if queue is not None:
            try:
                queue.put(m, timeout=1)
            except Exception:
                pass
    return _in_child(shared_child(), run, source, timeout_s, on_message)


def _local_cluster(n: int):
    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.worker.daemon": False, "distributed.admin.log-length": 0,
                          "distributed.logging.distributed": "error",
                          "distributed.scheduler.allowed-failures": 3}):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=50, env=BLAS_ENV, preload=["cosim.dask_preload"])


def _run_dask(todo: list[PlannedRun], source: str, finished, message, bar: "_Bar", workers, client,
              timeout_s) -> None:
    from distributed import Client, Queue, wait
    from distributed.client import FIRST_COMPLETED
    from .run import encoded, failed_output

    fmus = _fmu_payload(todo)
    cluster = None
    own = client is None
    if own:
        cluster = _local_cluster(workers or os.cpu_count() or 1)
        client = Client(cluster)
    if client.dashboard_link:  # once per batch, before any progress
        bar.stream.write(f"Dask dashboard: {client.dashboard_link}\n")
        bar.stream.flush()
    try:
        sub = Queue(PROGRESS_TOPIC, client=client)
        futures = {client.submit(dask_task, run, fmus, source, timeout_s, retries=1,
                                 key=f"cosim-run-{run.run_id}", pure=False): run for run in todo}
        pending = set(futures)
        while pending:
            try:
                done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            except TimeoutError:  # distributed raises instead of returning an empty set
                done = set()
            for m in sub.get(batch=True):  # all waiting items, never blocks
                message(m, "dask")
            for fut in done:
                run = futures[fut]
                try:
                    out = fut.result()
                except Exception as e:  # KilledWorker (worker death) or an error outside the run
                    kind = "worker-death" if type(e).__name__ == "KilledWorker" else "task-error"
                    out = encoded(failed_output(run.config, run.run_id, f"{kind}: {type(e).__name__}: {e}"),
                                  run.run_id)
                finished(run, out)
            bar.update()
    finally:
        if own:
            client.close()
            cluster.close()


def folder_status(out_dir: Path, replan: Callable[[dict], list[PlannedRun]] | None = None) -> dict:
    """Done, failed, pending, incomplete and running runs of a folder; with ``replan`` (the
    application's planning of the manifest's study with the current code and FMUs), whether its
    identity is still current."""
    man = read_manifest(out_dir)
    store = ResultStore(out_dir)
    ids = [r["run_id"] for r in man["runs"]]
    status = {}
    for rid in ids:
        row, why = store.check(rid)
        if row is None:
            status[rid] = ("incomplete", why) if why != "not run" else ("pending", "")
        else:
            status[rid] = (row["status"], row["reason"] if row["status"] != "ok" else "")
    holder = FolderLock.holder(out_dir)
    running = {}
    rdir = Path(out_dir) / ".running"
    if holder and rdir.is_dir():
        for p in rdir.glob("*.json"):
            try:
                running[p.stem] = json.loads(p.read_text())
            except (OSError, ValueError):
                pass
    stale: list[str] = []
    if replan is not None:
        try:
            runs = replan(man)
        except Exception as e:  # the study file may be gone or broken: say so, it is not fatal here
            stale = [f"cannot plan the study anew ({e})"]
        else:
            if ids != [r.run_id for r in runs]:
                stale = identity_changes(man, runs) or ["the runs of the study changed"]
    return {"manifest": man, "status": status, "holder": holder, "running": running, "stale": stale}
