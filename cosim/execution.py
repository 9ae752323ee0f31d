"""Run a whole study: every run is an independent task, in-process or on a Dask cluster.

Nothing is lost: the client writes each run's Parquet part atomically as soon as the run
returns, and a rerun of the same study skips the runs whose parts are complete (runs are
identified by the hash of their resolved configuration). Results do not depend on where or
in which order runs execute: each run is deterministic, and merged views are written in the
study's run order.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

from .fmu_unit import read_fmu_description, sha256_file
from .master import Observer, RunStatus, StopRun
from .results import ResultStore, git_commit, package_versions
from .runner import RunOutput, ensure_fmu, execute
from .study import RunSpec, Study

PROGRESS_TOPIC = "cosim-progress"
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1"}


def manifest(study: Study, fmu_path: Path, runs) -> dict:
    md = read_fmu_description(fmu_path)
    return {
        "study_file": str(study.path),
        "study_text": study.text,
        "quick": study.quick,
        "runs": [{"run_id": r.run_id, "index": r.index, "config": r.config} for r in runs],
        "fmu": {"path": str(fmu_path), "guid": md.guid, "sha256": sha256_file(fmu_path),
                "model_name": md.modelName},
        "versions": package_versions(),
        "git_commit": git_commit(),
    }


class WallClockLimit(Observer):
    """Fails a run that takes longer than ``limit_s`` of wall time."""

    period = 1000

    def __init__(self, limit_s: float):
        self.limit_s = limit_s

    def on_start(self, master) -> None:
        self._t0 = time.perf_counter()

    def on_period(self, master) -> None:
        if time.perf_counter() - self._t0 > self.limit_s:
            raise StopRun(f"timeout: more than {self.limit_s:g} s of wall time at t = {master.time:.2f} s",
                          RunStatus.FAILED)


class _PublishProgress(Observer):
    """Sends a run's simulated-time progress from a worker to the client (a Dask queue)."""

    period = 10000  # every simulated second

    def __init__(self, run_id: str, steps: int):
        from distributed import Queue
        self.run_id, self.steps, self.queue = run_id, steps, Queue(PROGRESS_TOPIC)

    def on_period(self, master) -> None:
        try:
            self.queue.put((self.run_id, master.n, self.steps), timeout=1)
        except Exception:  # progress is best effort; never fail a run for it
            pass


def _fmu_on_worker(fmu_bytes: bytes, sha: str) -> Path:
    """Write the FMU once per machine (content-addressed); FmuUnit then extracts it once per process."""
    d = Path(tempfile.gettempdir()) / f"cosim-fmu-{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    p = d / f"{sha}.fmu"
    if not p.is_file() or p.stat().st_size != len(fmu_bytes):
        tmp = d / f".{sha}.{os.getpid()}.tmp"
        tmp.write_bytes(fmu_bytes)
        os.replace(tmp, p)
    return p


def _pin_threads() -> None:
    os.environ.update(BLAS_ENV)
    try:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except Exception:  # threadpoolctl is optional; the environment is set before workers start
        pass


def run_task(spec: RunSpec, fmu_bytes: bytes, sha: str, source: str, timeout_s: float | None,
             publish: bool) -> RunOutput:
    """One run on a Dask worker."""
    _pin_threads()
    fmu = _fmu_on_worker(fmu_bytes, sha)
    extra = [WallClockLimit(timeout_s)] if timeout_s else []
    if publish:
        try:
            extra.append(_PublishProgress(spec.run_id, spec.config["steps"]))
        except Exception:
            pass
    return execute(spec, fmu, source=source, extra_observers=extra)


def _failed(spec: RunSpec, reason: str) -> RunOutput:
    import pandas as pd
    from .runner import _param_columns
    row = {"run_id": spec.run_id, "index": spec.index, "study": spec.study, "status": RunStatus.FAILED.value,
           "reason": reason, "steps": 0, "sim_time_s": 0.0, "wall_time_s": float("nan"),
           "distance_m": float("nan"), "mean_speed_m_s": float("nan")}
    row.update(_param_columns(spec.config))
    return RunOutput(row, pd.DataFrame(), None)


class _Bar:
    """One status line over runs: done, failed, ETA, and the running runs' simulated progress."""

    def __init__(self, total: int, stream, enabled: bool):
        self.total, self.stream, self.enabled = total, stream, enabled
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.running: dict[str, float] = {}
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._last = 0.0

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < (0.5 if self.tty else 30.0):
            return
        self._last = now
        n = self.done + self.failed
        el = now - self.t0
        eta = el / n * (self.total - n) if n else float("nan")
        bar = "#" * int(25 * n / max(1, self.total))
        run = " ".join(f"{r[:6]}:{100 * f:3.0f}%" for r, f in sorted(self.running.items())[:4])
        line = (f"runs [{bar:<25}] {n}/{self.total} done {self.done} failed {self.failed} "
                f"elapsed {el:5.0f} s ETA {eta:5.0f} s {run}")
        self.stream.write(("\r" + line + "\033[K") if self.tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.update(force=True)
            if self.tty:
                self.stream.write("\n")


def run_study(study: Study, out_dir: Path, progress: bool = True, stream=None, serial: bool = True,
              workers: int | None = None, scheduler: str | None = None, timeout_s: float | None = None
              ) -> ResultStore:
    """Run every pending run of ``study``; completed runs found in ``out_dir`` are kept.

    ``serial``: in this process. Otherwise on Dask: an embedded LocalCluster with ``workers``
    single-threaded worker processes (default: one per core), or the cluster at ``scheduler``.
    """
    stream = stream or sys.stderr
    fmu = ensure_fmu(study)
    runs = study.runs()
    store = ResultStore(out_dir)
    store.write_manifest(manifest(study, fmu, runs))
    done = store.done_ids()
    todo = [r for r in runs if r.run_id not in done]
    if done:
        stream.write(f"{len(runs) - len(todo)} of {len(runs)} runs already complete in {out_dir}; resuming\n")
    if not serial and scheduler is None and len(todo) <= 1:
        serial = True  # a cluster for one run only costs its start-up; results are the same
    bar = _Bar(len(todo), stream, progress and len(todo) > 1)

    def finished(spec: RunSpec, out: RunOutput) -> None:
        store.write_run(spec.run_id, out.run_row, out.events, out.timeseries)
        if out.run_row["status"] == RunStatus.OK.value:
            bar.done += 1
        else:
            bar.failed += 1
        bar.running.pop(spec.run_id, None)
        bar.update(force=True)

    try:
        if serial:
            for spec in todo:
                extra = [WallClockLimit(timeout_s)] if timeout_s else []
                finished(spec, execute(spec, fmu, source=str(study.path), progress=progress and len(todo) == 1,
                                       extra_observers=extra))
        elif todo:
            _run_dask(todo, fmu, str(study.path), finished, bar, workers, scheduler, timeout_s, progress)
    finally:
        bar.close()
        store.merge([r.run_id for r in runs])
    return store


def _run_dask(todo, fmu: Path, source: str, finished, bar: _Bar, workers, scheduler, timeout_s, progress):
    import dask
    from distributed import Client, LocalCluster, Queue, wait
    from distributed.client import FIRST_COMPLETED

    data = fmu.read_bytes()
    sha = sha256_file(fmu)
    cluster = None
    with dask.config.set({"distributed.nanny.pre-spawn-environ": BLAS_ENV,
                          "distributed.worker.daemon": False, "distributed.admin.log-length": 0,
                          "distributed.logging.distributed": "error"}):
        if scheduler:
            client = Client(scheduler, timeout="20s")
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=40)
            client = Client(cluster)
        try:
            sub = Queue(PROGRESS_TOPIC, client=client) if progress else None
            fmu_future = client.scatter(data, broadcast=True, hash=False)
            futures = {client.submit(run_task, spec, fmu_future, sha, source, timeout_s, progress,
                                     key=f"cosim-run-{spec.run_id}", pure=False): spec for spec in todo}
            pending = set(futures)
            while pending:
                try:
                    done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                except TimeoutError:  # distributed raises instead of returning an empty set
                    done = set()
                for fut in done:
                    spec = futures[fut]
                    try:
                        out = fut.result()
                    except Exception as e:  # KilledWorker (worker death) or an error outside the run
                        kind = "worker-death" if type(e).__name__ == "KilledWorker" else "task-error"
                        out = _failed(spec, f"{kind}: {type(e).__name__}: {e}")
                    finished(spec, out)
                if sub is not None:
                    running = {futures[f].run_id for f in pending}
                    for rid, n, steps in sub.get(batch=True):  # all waiting items, never blocks
                        if rid in running:
                            bar.running[rid] = n / max(1, steps)
                bar.update()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
