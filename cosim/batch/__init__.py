"""Run a batch of runs (a study): every run is an independent task, in a child process or on Dask.

The batch is generic: a list of :class:`PlannedRun` (a RunConfig, its identity and run id) and a
description of the study they come from (its name and, for the manifest, whatever the
application records about it). Applications plan; this package executes.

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
  retried by a rerun; a run whose process was killed from outside is retried at once, by one rule
  for every executor (:func:`retry_after`); ``retry_failed`` retries every failed run.

Results do not depend on where or in which order runs execute: each run is deterministic, and
merged views are written in the study's run order.

The modules, one job each:

* ``plan``: what a batch is, planning its runs' identities, the folder and option checks;
* ``runner``: :func:`run_batch`, the batch into its folder through one executor;
* ``executor``: the :class:`Executor` interface and the rules every executor shares (retry, time limit);
* ``local``: the warm child processes of this machine; ``dask``: a Dask cluster's workers;
* ``progress``: the progress a batch shows; ``status``: a folder's runs (done, failed, running).
"""
from __future__ import annotations

from ..errors import ExecutionError
from .executor import RETRIES_NOT_THE_RUNS_FAULT, Executor, retry_after
from .plan import Batch, PlannedRun, check_options, identity_changes, manifest, plan_runs, preload_modules, prestart
from .runner import StudyOutcome, run_batch
from .status import folder_status

__all__ = ["Batch", "ExecutionError", "Executor", "PlannedRun", "RETRIES_NOT_THE_RUNS_FAULT", "StudyOutcome",
           "check_options", "folder_status", "identity_changes", "manifest", "plan_runs", "preload_modules",
           "prestart", "retry_after", "run_batch"]
