"""Preloaded into the embedded cluster's worker processes (``LocalCluster(preload=[...])``).

The worker processes share the terminal of the ``cosim run`` that started them. So that an
interrupt or a killed client leaves a clean terminal: Ctrl-C is left to the client (which shuts
the cluster down in order), the workers' own output goes to a log file, and a worker whose client
died exits instead of retrying the lost connection.
"""
from __future__ import annotations

import os
import signal
import tempfile
import threading
import time
from pathlib import Path


def log_dir() -> Path:
    d = Path(tempfile.gettempdir()) / f"cosim-dask-{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def _orphan_watch(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(0)


def dask_setup(worker) -> None:  # called by distributed in each worker process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd = os.open(log_dir() / f"worker-{os.getpid()}.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    threading.Thread(target=_orphan_watch, args=(os.getppid(),), daemon=True).start()
