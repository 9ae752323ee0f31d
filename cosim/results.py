"""Results on disk: one atomic, checksummed Parquet part per run, merged views, the manifest, a lock.

Layout of an output folder::

    manifest.json                 the study, its resolved runs with their identities, versions, git commit
    .lock                         held (flock) by the cosim process writing this folder; holds its pid
    parts/<run_id>/<table>.parquet  the tables the run's observers produced (e.g. events, timeseries)
    parts/<run_id>/run.json       the run's row; written last. It records the row count and sha256 of
                                  every other part of the run, so a deleted or damaged part is noticed
    runs.parquet, <table>.parquet merged views of the manifest's runs (merge())

Every file is written to a temporary name and renamed, so a killed process leaves either a
complete part or none. A run is complete only when its run.json reads and every part it lists
exists with the recorded checksum. Only ``wall_time_s`` and ``cpu_time_s`` of a run's row differ
between two runs of the same study; everything else is bit-identical.
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import io
import json
import os
import platform
import socket
import subprocess
import tempfile
import threading
import time
from importlib import metadata
from pathlib import Path
from typing import Iterable

import pandas as pd

from .errors import ResultsError  # noqa: F401  (raised here, re-exported)

MANIFEST = "manifest.json"

#: Failure reasons that say nothing about the run itself (wall clock, a dead process, a task that
#: never ran): a rerun of the study retries them. Other failures (fall, nan, bad parameters) are
#: results and are kept unless ``--retry-failed`` is given.
TRANSIENT_REASONS = ("timeout", "worker-death", "task-error", "crash", "interrupted")


def is_transient(reason: str) -> bool:
    return str(reason).split(":", 1)[0].strip() in TRANSIENT_REASONS


def _umask() -> int:
    """The process's umask, read without changing it where Linux says it (/proc/self/status)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:  # elsewhere: set and restore it (os.umask has no read-only form)
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


_UMASK_LOCK = threading.Lock()


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary name and rename. mkstemp creates the file 0600; it gets the mode a plain
    open() would have given it (0666 less the umask: 0644 usually), so that results are readable by the
    group as the reports are."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_umask())
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def parquet_bytes(df: pd.DataFrame, compression: str = "zstd") -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow", compression=compression)
    return buf.getvalue()


def write_parquet(df: pd.DataFrame, path: Path) -> None:
    _atomic_write_bytes(path, parquet_bytes(df))


def write_json(obj, path: Path) -> None:
    _atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n").encode())


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


RUN_RECORD = "run.json"
#: parts are small and written per run: a fast codec (the merged views use zstd)
PART_COMPRESSION = "snappy"


def _json_value(v):
    """A run row's value as JSON: numpy scalars as Python numbers; NaN and inf stay (Python's JSON)."""
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        return v.item()
    return v


def encode_run(run_id: str, run_row: dict, tables: dict[str, pd.DataFrame]) -> dict[str, bytes]:
    """The parts of one run as bytes (encoded where the run ran, written by the client).

    Each table becomes ``<name>.parquet`` with a leading run_id column. The run record
    ``run.json`` holds the run's row plus ``part_<name>_rows`` and ``part_<name>_sha256`` for each
    table and ``parts`` (their names), so that completeness is checked against it later."""
    files, row = {}, {k: _json_value(v) for k, v in run_row.items()}
    for name in sorted(tables):
        df = tables[name].copy()
        df.insert(0, "run_id", run_id)
        files[f"{name}.parquet"] = data = parquet_bytes(df, PART_COMPRESSION)
        row[f"part_{name}_rows"] = len(df)
        row[f"part_{name}_sha256"] = sha256_bytes(data)
    row["parts"] = ",".join(sorted(tables))
    files[RUN_RECORD] = json.dumps(row, sort_keys=False).encode()
    return files


class ResultStore:
    """One output folder. Complete runs verified in this process are remembered (keyed by the
    files' sizes and modification times), so resuming, merging and reporting read each part once."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)
        self._verified: dict[str, tuple[tuple, dict]] = {}

    def part(self, run_id: str) -> Path:
        return self.dir / "parts" / run_id

    # ---- completeness -----------------------------------------------------------------
    def run_row(self, run_id: str) -> dict | None:
        """The run's recorded row if the run is complete (every listed part present, checksums
        equal), else None."""
        return self.check(run_id)[0]

    @staticmethod
    def _stamp(d: Path) -> tuple:
        try:
            return tuple(sorted((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in d.iterdir()))
        except FileNotFoundError:
            return ()

    def check(self, run_id: str) -> tuple[dict | None, str]:
        """(row, "") for a complete run; (None, why) otherwise ('not run', 'events.parquet missing', ...)."""
        d = self.part(run_id)
        rp = d / RUN_RECORD
        if not rp.is_file():
            return None, "not run"
        stamp = self._stamp(d)
        hit = self._verified.get(run_id)
        if hit is not None and hit[0] == stamp:
            return dict(hit[1]), ""
        try:
            row = json.loads(rp.read_bytes())
            if not isinstance(row, dict):
                raise ValueError("not a record")
        except (ValueError, UnicodeDecodeError) as e:  # a damaged part is an incomplete run, never a crash
            return None, f"{RUN_RECORD} unreadable ({type(e).__name__})"
        if "parts" not in row:
            return None, "written by an older cosim (no part checksums)"
        for t in filter(None, str(row["parts"]).split(",")):
            p = d / f"{t}.parquet"
            if not p.is_file():
                return None, f"{t}.parquet missing"
            if sha256_bytes(p.read_bytes()) != row.get(f"part_{t}_sha256"):
                return None, f"{t}.parquet does not match the checksum in {RUN_RECORD}"
        self._verified[run_id] = (stamp, row)
        return dict(row), ""

    def complete_rows(self, run_ids: list[str]) -> dict[str, dict]:
        out = {}
        for r in run_ids:
            row = self.run_row(r)
            if row is not None:
                out[r] = row
        return out

    def incomplete(self, run_ids: list[str]) -> dict[str, str]:
        """Runs with some part on disk that is not complete, and why."""
        out = {}
        for r in run_ids:
            if self.part(r).is_dir():
                row, why = self.check(r)
                if row is None:
                    out[r] = why
        return out

    # ---- writing ----------------------------------------------------------------------
    def write_encoded(self, run_id: str, files: dict[str, bytes]) -> None:
        """Write a run's encoded parts; the run record last, so its presence marks completion."""
        d = self.part(run_id)
        (d / RUN_RECORD).unlink(missing_ok=True)  # an old, incomplete run must not look complete
        self._verified.pop(run_id, None)
        if d.is_dir():  # parts of an earlier attempt that this attempt does not write
            for old in d.glob("*.parquet"):
                if old.name not in files:
                    old.unlink()
        for name in sorted(files):
            if name != RUN_RECORD:
                _atomic_write_bytes(d / name, files[name])
        _atomic_write_bytes(d / RUN_RECORD, files[RUN_RECORD])
        self._verified[run_id] = (self._stamp(d), json.loads(files[RUN_RECORD]))

    def write_run(self, run_id: str, run_row: dict, tables: dict[str, pd.DataFrame]) -> None:
        self.write_encoded(run_id, encode_run(run_id, run_row, tables))

    # ---- reading ----------------------------------------------------------------------
    def manifest(self) -> dict:
        return read_manifest(self.dir)

    def run_ids(self) -> list[str]:
        """The manifest's runs, in study order (empty without a manifest)."""
        p = self.dir / MANIFEST
        if not p.is_file():
            return []
        return [r["run_id"] for r in self.manifest().get("runs", [])]

    def read(self, table: str, run_ids: list[str] | None = None) -> pd.DataFrame:
        """Concatenate the complete runs' parts of ``table`` in study order (the manifest's runs
        unless ``run_ids`` is given); ``runs`` is one row per run. Runs of other studies or
        incomplete runs are never read."""
        ids = run_ids if run_ids is not None else self.run_ids()
        rows = [(r, self.run_row(r)) for r in ids]
        if table == "runs":
            recs = [row for _, row in rows if row is not None]
            return pd.DataFrame(recs) if recs else pd.DataFrame()
        frames = []
        for r, row in rows:
            if row is None or table not in str(row.get("parts", "")).split(","):
                continue
            p = self.part(r) / f"{table}.parquet"
            try:
                frames.append(pd.read_parquet(p))
            except Exception as e:
                raise ResultsError(f"{p}: unreadable Parquet part ({type(e).__name__}: {e}); "
                                   f"rerun the study to recompute it") from None
        frames = [f for f in frames if len(f.columns)]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def tables_of(self, run_id: str) -> dict[str, pd.DataFrame]:
        """A complete run's part tables by name (empty if the run is not complete)."""
        row = self.run_row(run_id)
        if row is None:
            return {}
        return {t: self.read(t, [run_id]) for t in filter(None, str(row.get("parts", "")).split(","))}

    def table_names(self, run_ids: list[str] | None = None) -> list[str]:
        """'runs' plus every part table that some complete run wrote."""
        names: set[str] = set()
        for r in (run_ids if run_ids is not None else self.run_ids()):
            row = self.run_row(r)
            if row is not None:
                names |= set(filter(None, str(row.get("parts", "")).split(",")))
        return ["runs"] + sorted(names)

    def merge(self, run_ids: list[str] | None = None) -> None:
        """Merged views of the runs (study order): runs.parquet and one file per part table."""
        for t in self.table_names(run_ids):
            df = self.read(t, run_ids)
            target = self.dir / f"{t}.parquet"
            if len(df.columns):
                write_parquet(df, target)
            else:
                target.unlink(missing_ok=True)

    def write_manifest(self, manifest: dict) -> None:
        write_json(manifest, self.dir / MANIFEST)


def read_manifest(out_dir: str | Path) -> dict:
    """The folder's manifest.json; a clear ResultsError names it when it is not a cosim manifest."""
    p = Path(out_dir) / MANIFEST
    try:
        man = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultsError(f"{Path(out_dir)}: no {MANIFEST} (not a cosim output folder)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultsError(f"{p}: not a cosim manifest ({type(e).__name__}: {e}); move it away, or use "
                           f"another --out") from None
    if not isinstance(man, dict) or not isinstance(man.get("runs"), list) or "study" not in man:
        raise ResultsError(f"{p}: not a cosim manifest (no 'study' and 'runs'); move it away, or use another --out")
    return man


def study_folders(root: str | Path) -> list[Path]:
    """The results folders (with a manifest.json) directly under ``root``, by name: a folder of studies
    such as ``cosim reproduce`` writes."""
    root = Path(root)
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / MANIFEST).is_file())


def check_out_dir(out_dir: Path) -> None:
    """--out must be a writable folder (or creatable); a clear ResultsError otherwise."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ResultsError(f"--out {out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ResultsError(f"--out {out_dir}: cannot create the folder ({e.strerror})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise ResultsError(f"--out {out_dir}: the folder is not writable")


class FolderLock:
    """An exclusive lock on an output folder (flock on DIR/.lock, released when the process dies).

    A second cosim process on the same folder gets a ResultsError naming the owner's pid."""

    def __init__(self, out_dir: Path, what: str = "cosim run"):
        self.path = Path(out_dir) / ".lock"
        self.what = what
        self._fd: int | None = None

    def __enter__(self) -> "FolderLock":
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            owner = ""
            try:
                owner = os.pread(fd, 512, 0).decode(errors="replace").strip()
            finally:
                os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ResultsError(f"{self.path.parent}: in use by another cosim process ({owner or 'unknown'}); "
                                   f"wait for it to finish, or use another --out") from None
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{self.what}, pid {os.getpid()} on {socket.gethostname()}, since "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    @staticmethod
    def holder(out_dir: Path) -> str | None:
        """Who holds the folder's lock now, or None when nobody does."""
        p = Path(out_dir) / ".lock"
        if not p.is_file():
            return None
        fd = os.open(p, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:
                return os.pread(fd, 512, 0).decode(errors="replace").strip() or "another process"
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)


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


#: The distributions the core itself computes with; an application adds its own (Batch.packages).
CORE_PACKAGES = ("fmpy", "numpy", "pandas", "pyarrow", "numba", "dask", "distributed")


def package_versions(packages: Iterable[str] = ()) -> dict[str, str]:
    """Python's version, the core's (``cosim``), and each installed distribution of the core's own and
    of ``packages`` (the caller's: its application, the libraries its units compute with)."""
    from . import __version__
    out = {"python": platform.python_version(), "cosim": __version__}
    for p in dict.fromkeys((*CORE_PACKAGES, *packages)):
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            pass
    return out
