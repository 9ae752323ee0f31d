"""One batch into its output folder: lock the folder, check it, write the manifest, compute the
pending runs through one executor, record each run's parts as it finishes, merge the views."""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..master import RunStatus
from ..results import FolderLock, ResultStore, check_out_dir
from .dask import DaskExecutor, connect
from .executor import Executor
from .local import LocalPool
from .plan import Batch, PlannedRun, check_folder, check_options, manifest, pending_runs, preload_modules
from .progress import Progress
from .status import RunningMarkers


@dataclass
class StudyOutcome:
    store: ResultStore
    total: int
    ok: int
    failed: int
    reasons: dict[str, str] = field(default_factory=dict)


def executor_for(batch: Batch, todo: list[PlannedRun], serial: bool, workers: int | None, client, dask: bool,
                 timeout_s: float | None, stream) -> Executor:
    """``serial``: one child process, one run after another; ``client`` (a Dask scheduler's) or
    ``dask`` (an embedded LocalCluster): the Dask executor; otherwise ``workers`` warm child processes
    of this machine (default: one per core)."""
    if not serial and client is None and len(todo) <= 1:
        serial = True  # a second process for one run only costs its start-up; results are the same
    if serial:
        return LocalPool(1, preload_modules(batch), batch.source, timeout_s)
    if client is not None or dask:
        return DaskExecutor(client, workers, stream, batch.source, timeout_s)
    return LocalPool(workers or os.cpu_count() or 1, preload_modules(batch), batch.source, timeout_s)


def run_batch(batch: Batch, out_dir: Path, progress: bool = True, stream=None, serial: bool = True,
              workers: int | None = None, scheduler: str | None = None, timeout_s: float | None = None,
              force: bool = False, retry_failed: bool = False, dask: bool = False) -> StudyOutcome:
    """Run every pending run of ``batch`` into ``out_dir`` (see cosim.batch's docstring).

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
            bar = Progress(len(todo), stream, progress)
            running = RunningMarkers(out_dir)
            running.clear()

            def finished(run: PlannedRun, result: dict) -> None:
                store.write_encoded(run.run_id, result["files"])
                running.end(run.run_id)
                bar.finished(run.run_id, result["status"] == RunStatus.OK.value)

            def message(m, worker: str = "") -> None:
                if m[0] == "start":
                    running.start(m[1], m[2], m[3], worker, m[4] if len(m) > 4 else None)
                    bar.started(m[1])
                elif m[0] == "progress":
                    bar.advanced(m[1], m[2] / max(1, m[3]))

            try:
                executor_for(batch, todo, serial, workers, client, dask, timeout_s, stream).run(todo, finished,
                                                                                                message)
            finally:
                bar.close()
                running.clear()
                store.merge([r.run_id for r in runs])
        finally:
            if client is not None:
                client.close()
    return outcome(store, runs)


def outcome(store: ResultStore, runs: list[PlannedRun]) -> StudyOutcome:
    rows = store.complete_rows([r.run_id for r in runs])
    ok = sum(1 for r in rows.values() if r["status"] == RunStatus.OK.value)
    failed = {rid: r["reason"] for rid, r in rows.items() if r["status"] != RunStatus.OK.value}
    return StudyOutcome(store, len(runs), ok, len(failed), failed)
