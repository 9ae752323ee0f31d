"""A warm child process that runs tasks and can die alone.

A controller FMU is foreign native code: a segfault or an abort inside it must end the run
that caused it, not the orchestrator or the Dask worker. So runs execute in a child
process started once (imports, numba caches and extracted FMUs stay warm across runs) and
restarted when it dies. The parent sees a crash as :class:`ChildCrashed` with the signal
(``crash: signal 11 (SIGSEGV)``), a wall-clock overrun as :class:`ChildTimeout` (the child
is killed), an exception inside the task as :class:`ChildError`.

Protocol over a socket pair (multiprocessing.connection framing, pickled tuples):
parent -> child ``("call", "module:function", args, kwargs)``; child -> parent any number of
``("msg", payload)`` (progress) then ``("ok", result)``, ``("err", text)`` or ``("fresh", text)``
(the task needs a new process, e.g. two pythonfmu FMUs whose scripts share a module name).
The child ignores SIGINT (the parent handles interrupts and stops it) and exits when its
parent dies.
"""
from __future__ import annotations

import atexit
import importlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any, Callable

from .errors import ChildCrashed, ChildError, ChildTimeout, NeedsFreshProcess  # noqa: F401  (re-exported)


#: One thread per numerical library in a run process: the runs are the parallelism.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1"}


class Child:
    """One child process; ``call`` runs ``module:function(*args, emit=..., **kwargs)`` in it."""

    def __init__(self, env: dict[str, str] | None = None):
        self.env = {**os.environ, **SINGLE_THREAD_ENV, **(env or {})}
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def start(self, preload: tuple[str, ...] = ()) -> None:
        """Start the child (if it is not running); it imports the ``preload`` modules before it waits
        for tasks, so that their import time overlaps whatever the parent does meanwhile."""
        if self.alive():
            return
        self.stop()
        parent_sock, child_sock = socket.socketpair()
        fd = child_sock.fileno()
        self._proc = subprocess.Popen([sys.executable, "-m", "cosim.child", str(fd), str(os.getpid()), *preload],
                                      pass_fds=(fd,), env=self.env, stdin=subprocess.DEVNULL)
        child_sock.close()
        self._conn = Connection(parent_sock.detach())

    def stop(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:
                pass
            self._conn = None
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.terminate()
                try:
                    self._proc.wait(5)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
            self._proc = None

    # ---- asynchronous use: submit, then take messages until the result (a pool waits on many) ----
    @property
    def connection(self) -> Connection | None:
        return self._conn

    def submit(self, target: str, args: tuple = (), kwargs: dict | None = None) -> None:
        """Start a task (the child starts if needed); then :meth:`receive` until it returns."""
        self.start()
        try:
            self._conn.send(("call", target, args, kwargs or {}))
        except OSError:
            raise self._crashed() from None

    def receive(self, timeout_s: float = 0.0) -> tuple[str, Any] | None:
        """The next message of the running task: ("msg", payload), ("ok", result), or None when nothing
        came within ``timeout_s``. Raises ChildCrashed, ChildError or NeedsFreshProcess."""
        conn, proc = self._conn, self._proc
        try:
            ready = conn.poll(timeout_s)
        except OSError:
            raise self._crashed() from None
        if not ready:
            if proc.poll() is not None:
                raise self._crashed()
            return None
        try:
            kind, *payload = conn.recv()
        except (EOFError, OSError):
            raise self._crashed() from None
        if kind == "err":
            raise ChildError(payload[0])
        if kind == "fresh":
            self.stop()
            raise NeedsFreshProcess(payload[0])
        return kind, payload[0]

    def call(self, target: str, args: tuple = (), kwargs: dict | None = None,
             on_message: Callable[[Any], None] | None = None, timeout_s: float | None = None) -> Any:
        """Run the task; returns its result or raises ChildCrashed, ChildTimeout or ChildError."""
        for attempt in (0, 1):
            try:
                return self._call_once(target, args, kwargs or {}, on_message, timeout_s)
            except NeedsFreshProcess:
                self.stop()
                if attempt:
                    raise ChildError("the task needs a fresh process even in a new one") from None
        raise AssertionError("unreachable")

    def _call_once(self, target, args, kwargs, on_message, timeout_s):
        self.submit(target, args, kwargs)
        deadline = time.monotonic() + timeout_s if timeout_s else None
        while True:
            wait = 0.5 if deadline is None else max(0.0, min(0.5, deadline - time.monotonic()))
            got = self.receive(wait)
            if got is None:
                if deadline is not None and time.monotonic() >= deadline:
                    self.stop()
                    raise ChildTimeout(f"timeout: killed after {timeout_s:g} s of wall time")
                continue
            kind, payload = got
            if kind == "msg":
                if on_message is not None:
                    on_message(payload)
            else:
                return payload

    def _crashed(self) -> ChildCrashed:
        proc = self._proc
        code = None
        if proc is not None:
            try:
                code = proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
        self._proc = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        return ChildCrashed(code)


_POOL: list[Child] = []


def shared_child() -> Child:
    """The process-wide child (started on first use, restarted after a crash, stopped at exit)."""
    return pool(1)[0]


def pool(n: int, preload: tuple[str, ...] | None = None) -> list[Child]:
    """The process-wide pool of ``n`` children (the first is :func:`shared_child`); kept warm across
    the studies of one process. With ``preload`` they are started now and import those modules,
    so that their start-up runs while the caller does other work."""
    while len(_POOL) < n:
        c = Child()
        atexit.register(c.stop)
        _POOL.append(c)
    out = _POOL[:n]
    if preload is not None:
        for c in out:
            c.start(preload)
    return out


# ---------------------------------------------------------------- the child's side

def exit_with_parent(parent_pid: int, period_s: float = 1.0) -> threading.Thread:
    """Exit this process (``os._exit(0)``) once its parent ``parent_pid`` is gone: a watcher thread
    that polls the parent pid. The one orphan watcher of the core: a run process whose orchestrator
    died, and an embedded Dask cluster's worker whose client died, both end alone."""
    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent_pid:
                os._exit(0)
    t = threading.Thread(target=watch, name="exit-with-parent", daemon=True)
    t.start()
    return t


def _resolve(target: str) -> Callable:
    mod, _, name = target.partition(":")
    return getattr(importlib.import_module(mod), name)


def serve(fd: int, parent_pid: int, preload: tuple[str, ...] = ()) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the child
    exit_with_parent(parent_pid)
    conn = Connection(fd)
    for mod in preload:  # warm: import now, while the parent prepares the first task
        try:
            importlib.import_module(mod)
        except Exception:  # an import error shows when a task needs the module
            pass

    def send(msg) -> None:
        try:
            conn.send(msg)
        except (OSError, EOFError):  # the parent is gone: nothing to report to, leave quietly
            os._exit(0)

    def emit(payload) -> None:
        send(("msg", payload))

    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        _, target, args, kwargs = msg
        try:
            result = _resolve(target)(*args, emit=emit, **kwargs)
        except NeedsFreshProcess as e:
            send(("fresh", str(e)))
            return
        except BaseException as e:  # reported to the parent; the child stays usable
            tb = traceback.format_exc(limit=-3)
            send(("err", f"{type(e).__name__}: {e}\n{tb}"))
            continue
        send(("ok", result))


if __name__ == "__main__":
    # run the imported module's serve, not this __main__ copy: the task modules raise
    # cosim.child.NeedsFreshProcess, which must be the class serve() catches
    from cosim.child import serve as _serve
    _serve(int(sys.argv[1]), int(sys.argv[2]), tuple(sys.argv[3:]))
