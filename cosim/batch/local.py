"""The executor of this machine: warm child processes (cosim.child), each taking the next run when it
is free.

A crash fails its run (``crash: signal 11 (SIGSEGV)``) and the child is restarted for the next; a
child killed from outside (SIGKILL, e.g. by the out-of-memory killer) has its run retried
(cosim.batch.executor.retry_after, the rule of every executor); a child that exceeds the hard time
limit is killed (``timeout``).
"""
from __future__ import annotations

import time
from multiprocessing.connection import wait as wait_any

from ..child import Child, pool
from ..errors import ChildCrashed, ChildError, NeedsFreshProcess
from .executor import RUN_TASK, Executor, Finished, Message, failed, hard_limit, retry_after
from .plan import PlannedRun


class LocalPool(Executor):
    """``workers`` warm child processes of this machine (one: the runs one after another)."""

    def __init__(self, workers: int, preload: tuple[str, ...] = (), source: str = "",
                 timeout_s: float | None = None):
        super().__init__(source, timeout_s)
        self.workers, self.preload = max(1, workers), preload

    def run(self, todo: list[PlannedRun], finished: Finished, message: Message) -> None:
        kids = pool(min(self.workers, max(1, len(todo))), preload=self.preload)
        queue = list(todo)
        busy: dict[Child, tuple[PlannedRun, float | None]] = {}
        tries: dict[str, int] = {}
        hard = hard_limit(self.timeout_s)

        def again(run: PlannedRun, error: BaseException) -> bool:
            """Queue the run again if retry_after says so."""
            if not retry_after(error, tries.get(run.run_id, 0)):
                return False
            tries[run.run_id] = tries.get(run.run_id, 0) + 1
            queue.insert(0, run)
            return True

        def take(child: Child) -> None:
            run = queue.pop(0)
            try:
                child.submit(RUN_TASK, self.task_args(run))
            except ChildCrashed as e:  # the child died before it took the run: the run itself is not at fault
                if not again(run, NeedsFreshProcess(e.reason)):
                    finished(run, failed(run, e.reason))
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
                            finished(run, failed(run, e.reason))
                    except NeedsFreshProcess as e:
                        del busy[child]
                        if not again(run, e):
                            finished(run, failed(run, "task-error: needs a fresh process even in a new one"))
                    except ChildError as e:
                        del busy[child]
                        finished(run, failed(run, f"task-error: {str(e).splitlines()[0]}"))
                now = time.monotonic()
                for child, (run, deadline) in list(busy.items()):
                    if deadline is not None and now > deadline:
                        child.stop()
                        del busy[child]
                        finished(run, failed(run, f"timeout: killed after {hard:g} s of wall time"))
        except BaseException:
            for child in busy:  # their runs will not be recorded: stop them, a rerun resumes
                child.stop()
            raise
