"""Where a batch's runs execute, behind one interface, and the rules every executor shares.

An :class:`Executor` takes the runs to compute and reports each one back, exactly once, through
``finished(run, result)`` (``result``: the run's encoded parts, a failed run's included), and
what the running runs say through ``message(msg, where)`` (``("start", run_id, pid, host[,
worker_pid])``, ``("progress", run_id, step, steps)``). The executors: the warm child processes
of this machine (cosim.batch.local) and the workers of a Dask cluster (cosim.batch.dask).

The shared rules: a run executes in a child process as ``cosim.run:child_task``; it gets a hard
wall-clock limit above its own ``--timeout`` (:func:`hard_limit`); a run whose process was killed
from outside is retried (:func:`retry_after`); anything else that ends the process ends the run as
failed, with why (:func:`failed`).
"""
from __future__ import annotations

import signal
from abc import ABC, abstractmethod
from typing import Callable

from ..errors import ChildCrashed, ChildError, ChildTimeout, NeedsFreshProcess
from ..run import encoded, failed_output
from .plan import PlannedRun

#: The task a run process executes for one run (cosim.run.child_task).
RUN_TASK = "cosim.run:child_task"
#: Extra wall time a child gets beyond --timeout before it is killed (the run's own observer fails it
#: gracefully at --timeout, with its results so far; the kill is for code that never returns).
KILL_GRACE_S = 30.0
#: How often a run is retried when its process was killed from outside (SIGKILL: the out-of-memory
#: killer, an operator) or the run needs a fresh process: neither is the run's fault. One rule for
#: every executor (the local pool and the child under a Dask worker); a Dask worker's own death is
#: Dask's to retry (``retries=1`` on each task).
RETRIES_NOT_THE_RUNS_FAULT = 1

Finished = Callable[[PlannedRun, dict], None]
Message = Callable[..., None]


class Executor(ABC):
    """Runs the pending runs of a batch; see the module docstring for what it reports."""

    def __init__(self, source: str = "", timeout_s: float | None = None):
        self.source, self.timeout_s = source, timeout_s

    @abstractmethod
    def run(self, todo: list[PlannedRun], finished: Finished, message: Message) -> None:
        """Compute every run of ``todo`` and report each through ``finished``; returns when all are
        reported. An interrupt stops the runs still in progress (a rerun resumes them)."""

    def task_args(self, run: PlannedRun) -> tuple:
        """The arguments of :data:`RUN_TASK` for ``run``."""
        return run.config, run.run_id, run.identity, self.source, self.timeout_s


def retry_after(error: BaseException, tries: int) -> bool:
    """Whether a run whose process failed with ``error`` after ``tries`` retries is tried again."""
    if tries >= RETRIES_NOT_THE_RUNS_FAULT:
        return False
    if isinstance(error, ChildCrashed):
        return error.returncode == -signal.SIGKILL  # killed from outside; a crash of its own fails the run
    return isinstance(error, NeedsFreshProcess)


def hard_limit(timeout_s: float | None) -> float | None:
    """The wall time after which a run's process is killed (None: no limit)."""
    return timeout_s * 1.1 + KILL_GRACE_S if timeout_s else None


def failed(run: PlannedRun, reason: str) -> dict:
    """The encoded result of a run that produced none (crash, timeout, a dead worker)."""
    return encoded(failed_output(run.config, run.run_id, reason), run.run_id)


def run_in_child(child, run: PlannedRun, args: tuple, timeout_s: float | None, on_message) -> dict:
    """One run in ``child``, waited for; a crash, a kill or an error outside the run becomes a failed
    run, after the retries of :func:`retry_after`."""
    tries = 0
    while True:
        try:
            return child.call(RUN_TASK, args, on_message=on_message, timeout_s=hard_limit(timeout_s))
        except ChildCrashed as e:
            if retry_after(e, tries):
                tries += 1
                continue
            reason = e.reason
        except ChildTimeout as e:
            reason = str(e)
        except ChildError as e:
            reason = f"task-error: {str(e).splitlines()[0]}"
        return failed(run, reason)
