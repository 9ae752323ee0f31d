"""A real Dask cluster on loopback for tests: a `dask scheduler` and N `dask worker` processes
(each with its nanny), started as separate commands, as a user would on a cluster."""
from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time


@contextlib.contextmanager
def loopback_cluster(n: int, env: dict | None = None):
    """Yields the scheduler's address once n workers are connected; stops every process after."""
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, **(env or {}))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], **quiet)]
    try:
        time.sleep(1.5)
        for _ in range(n):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads",
                                           "1", "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], **quiet))
        from distributed import Client
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(n, timeout=60)
        yield addr
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
