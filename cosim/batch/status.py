"""A folder's runs: done, failed, pending, incomplete and running (``cosim status``), and the markers
of the runs in progress that a batch keeps for it."""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Callable

from ..results import FolderLock, ResultStore, read_manifest, write_json
from .plan import PlannedRun, identity_changes


class RunningMarkers:
    """Markers of runs in progress (``.running/<run_id>.json``: pid and host), for ``cosim status``
    and for killing the process that holds a run."""

    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir) / ".running"

    def start(self, run_id: str, pid: int, host: str, worker: str = "", worker_pid: int | None = None) -> None:
        write_json({"run_id": run_id, "pid": pid, "host": host, "worker": worker, "worker_pid": worker_pid,
                    "since": time.time()}, self.dir / f"{run_id}.json")

    def end(self, run_id: str) -> None:
        (self.dir / f"{run_id}.json").unlink(missing_ok=True)

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    def read(self) -> dict[str, dict]:
        out = {}
        if self.dir.is_dir():
            for p in self.dir.glob("*.json"):
                try:
                    out[p.stem] = json.loads(p.read_text())
                except (OSError, ValueError):
                    pass
        return out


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
    running = RunningMarkers(out_dir).read() if holder else {}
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
