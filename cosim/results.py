"""Results on disk: one atomic Parquet part per run, merged views, and the manifest.

Layout of an output folder::

    manifest.json                 the study text, resolved runs, FMU GUID/sha256, versions, git commit
    parts/<run_id>/events.parquet one row per landing
    parts/<run_id>/timeseries.parquet (when recorded)
    parts/<run_id>/run.parquet    one row; written last, so its presence marks the run complete
    runs.parquet, events.parquet, timeseries.parquet   merged views (rebuilt by merge())

Every file is written to a temporary name and renamed, so a killed process leaves
either a complete part or none. Only ``wall_time_s`` in run.parquet differs between
two runs of the same study; everything else is bit-identical.
"""
from __future__ import annotations

import json
import os
import platform
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path

import pandas as pd

TABLES = ("runs", "events", "timeseries")


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_parquet(df: pd.DataFrame, path: Path) -> None:
    import io
    buf = io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow", compression="zstd")
    _atomic_write_bytes(path, buf.getvalue())


def write_json(obj, path: Path) -> None:
    _atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n").encode())


class ResultStore:
    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)

    def part(self, run_id: str) -> Path:
        return self.dir / "parts" / run_id

    def is_done(self, run_id: str) -> bool:
        return (self.part(run_id) / "run.parquet").is_file()

    def done_ids(self) -> set[str]:
        parts = self.dir / "parts"
        if not parts.is_dir():
            return set()
        return {p.name for p in parts.iterdir() if (p / "run.parquet").is_file()}

    def write_run(self, run_id: str, run_row: dict, events: pd.DataFrame,
                  timeseries: pd.DataFrame | None) -> None:
        d = self.part(run_id)
        events = events.copy()
        events.insert(0, "run_id", run_id)
        write_parquet(events, d / "events.parquet")
        if timeseries is not None:
            ts = timeseries.copy()
            ts.insert(0, "run_id", run_id)
            write_parquet(ts, d / "timeseries.parquet")
        write_parquet(pd.DataFrame([run_row]), d / "run.parquet")  # last: marks completion

    def read(self, table: str, run_ids: list[str] | None = None) -> pd.DataFrame:
        """Concatenate the parts of ``table`` in run order (the order of ``run_ids``, else sorted)."""
        name = "run" if table == "runs" else table
        ids = run_ids if run_ids is not None else sorted(self.done_ids())
        frames = [pd.read_parquet(self.part(r) / f"{name}.parquet") for r in ids
                  if (self.part(r) / f"{name}.parquet").is_file() and self.is_done(r)]
        frames = [f for f in frames if len(f.columns)]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def merge(self, run_ids: list[str] | None = None) -> None:
        for t in TABLES:
            df = self.read(t, run_ids)
            if len(df.columns):
                write_parquet(df, self.dir / f"{t}.parquet")

    def write_manifest(self, manifest: dict) -> None:
        write_json(manifest, self.dir / "manifest.json")


def git_commit() -> str:
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "") if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for p in ("quadruped-cosim", "fmpy", "exudyn", "numpy", "pandas", "pyarrow", "numba", "matplotlib",
              "dask", "distributed"):
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            pass
    return out
