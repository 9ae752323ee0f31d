"""The executor of a Dask cluster: an existing one (``--scheduler``) or an embedded LocalCluster
(``--dask``), each run a task on a worker, executed there in the worker's own child process.

The FMUs travel with the tasks (by sha256: a restarted worker gets them again); progress comes back
through a Dask queue; a worker's death is Dask's to retry (``retries=1``), a kill of the run's own
process under a worker is retried by the rule of every executor (cosim.batch.executor).

This module is also the embedded cluster's worker preload (:func:`dask_setup`): the workers share
the terminal of the ``cosim run`` that started them, so Ctrl-C is left to the client (which shuts
the cluster down in order), the workers' own output goes to a log file, and a worker whose client
died exits instead of retrying the lost connection.
"""
from __future__ import annotations

import os
import signal
import tempfile
from dataclasses import replace
from pathlib import Path

from ..child import SINGLE_THREAD_ENV, exit_with_parent, shared_child
from ..config import RunConfig
from ..errors import ExecutionError
from ..fmu_cache import stored_fmu
from .executor import Executor, Finished, Message, failed, run_in_child
from .plan import PlannedRun

PROGRESS_TOPIC = "cosim-progress"
SCHEDULER_TIMEOUT_S = 10.0


def connect(scheduler: str, timeout_s: float = SCHEDULER_TIMEOUT_S):
    """A Dask client for ``scheduler``; an unreachable one is an ExecutionError after ``timeout_s``."""
    from distributed import Client
    try:
        return Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as e:
        raise ExecutionError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within {timeout_s:g} s "
                             f"({type(e).__name__}: {e})") from None


class DaskExecutor(Executor):
    """The runs as Dask tasks: on ``client``'s cluster, or on an embedded LocalCluster of ``workers``
    processes started for the batch (and closed after it). The dashboard's address is written to
    ``stream`` once."""

    def __init__(self, client=None, workers: int | None = None, stream=None, source: str = "",
                 timeout_s: float | None = None):
        super().__init__(source, timeout_s)
        self.client, self.workers, self.stream = client, workers, stream

    def run(self, todo: list[PlannedRun], finished: Finished, message: Message) -> None:
        if not todo:
            return
        from distributed import Client, Queue, wait
        from distributed.client import FIRST_COMPLETED

        fmus = fmu_payload(todo)
        client, cluster = self.client, None
        if client is None:
            cluster = local_cluster(self.workers or os.cpu_count() or 1)
            client = Client(cluster)
        if client.dashboard_link and self.stream is not None:  # once per batch, before any progress
            self.stream.write(f"Dask dashboard: {client.dashboard_link}\n")
            self.stream.flush()
        try:
            sub = Queue(PROGRESS_TOPIC, client=client)
            futures = {client.submit(dask_task, run, fmus, self.source, self.timeout_s, retries=1,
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
                        out = failed(run, f"{kind}: {type(e).__name__}: {e}")
                    finished(run, out)
        finally:
            if cluster is not None:
                client.close()
                cluster.close()


def fmu_payload(runs: list[PlannedRun]) -> dict[str, bytes]:
    """Every FMU the runs use, by sha256 (it travels with the tasks: a restarted worker gets it again)."""
    out = {}
    for r in runs:
        for u in r.config.units:
            if u.fmu and u.fmu_sha256 not in out:
                out[u.fmu_sha256] = Path(u.fmu).read_bytes()
    return out


def localize(cfg: RunConfig, fmus: dict[str, bytes]) -> RunConfig:
    """The configuration with each FMU path pointing at this machine's stored copy (same content)."""
    return cfg.with_units(tuple(replace(u, fmu=str(stored_fmu(fmus[u.fmu_sha256], u.fmu_sha256))) if u.fmu else u
                                for u in cfg.units))


def dask_task(run: PlannedRun, fmus: dict[str, bytes], source: str, timeout_s: float | None) -> dict:
    """One run on a Dask worker, in the worker's own child process."""
    run = replace(run, config=localize(run.config, fmus))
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
    args = (run.config, run.run_id, run.identity, source, timeout_s)
    return run_in_child(shared_child(), run, args, timeout_s, on_message)


# ---------------------------------------------------------------- the embedded cluster

def local_cluster(n: int):
    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.worker.daemon": False, "distributed.admin.log-length": 0,
                          "distributed.logging.distributed": "error",
                          "distributed.scheduler.allowed-failures": 3}):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=50, env=SINGLE_THREAD_ENV, preload=[__name__])


def log_dir() -> Path:
    d = Path(tempfile.gettempdir()) / f"cosim-dask-{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def dask_setup(worker) -> None:  # called by distributed in each worker process of the embedded cluster
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd = os.open(log_dir() / f"worker-{os.getpid()}.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    exit_with_parent(os.getppid())
