"""A results folder's tables as CSV files (``cosim export DIR --format csv``), for tools that do not read
Parquet (a spreadsheet, another simulator's plotting, fmpy's CSV habits).

One file per run and table, so that a run's time series is one CSV with its time column first, as
fmpy writes a simulation's result::

    OUT/runs.csv                 one row per complete run (its status, parameters, description)
    OUT/<run_id>/<table>.csv     each table the run recorded (events, timeseries, motion, ...)

Values are written as pandas writes them, the shortest text that reads back as the same float, so
a CSV read back equals the Parquet part bit for bit. Only complete runs are written (their parts
checked against their checksums, cosim.results); the others are returned with why.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .errors import ResultsError
from .results import ResultStore, read_manifest, study_folders
from .suggest import unknown

FORMATS = ("csv",)
#: a run row's bookkeeping (the parts' row counts and checksums): not part of an export
_BOOKKEEPING = ("part_", "parts")


@dataclass
class Exported:
    out: Path
    runs: int = 0
    files: list[Path] = field(default_factory=list)
    #: runs of the manifest left out, and why (not run, incomplete, damaged)
    left_out: dict[str, str] = field(default_factory=dict)


def export_csv(results_dir: str | Path, out: str | Path | None = None,
               tables: list[str] | None = None) -> Exported:
    """Write the complete runs' tables of ``results_dir`` as CSV into ``out`` (default DIR/csv);
    ``tables`` chooses some (default: every table a run recorded, and runs)."""
    d = Path(results_dir)
    if not d.is_dir():
        raise ResultsError(f"{d}: no such folder")
    if not (d / "manifest.json").is_file() and study_folders(d):
        subs = study_folders(d)
        raise ResultsError(f"{d}: a folder of {len(subs)} study folder{'s' if len(subs) != 1 else ''}, not a study's "
                           f"results; export one of them, "
                           f"e.g. `cosim export {subs[0]} --format csv`")
    man = read_manifest(d)   # a clear error when DIR is not a results folder
    store = ResultStore(d)
    ids = [r["run_id"] for r in man["runs"]]
    rows = store.complete_rows(ids)
    available = store.table_names(ids)
    chosen = available if tables is None else list(dict.fromkeys(tables))
    for t in chosen:
        if t not in available:
            raise ResultsError(f"{d}: {unknown('table', t, available)}")
    out = Path(out) if out is not None else d / "csv"
    if out.exists() and not out.is_dir():
        raise ResultsError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    res = Exported(out, runs=len(rows))
    res.left_out = {rid: store.check(rid)[1] for rid in ids if rid not in rows}
    if "runs" in chosen:
        df = store.read("runs", ids)
        if len(df.columns):
            df = df[[c for c in df.columns if not c.startswith(_BOOKKEEPING)]]
        res.files.append(_write(df, out / "runs.csv"))
    for rid in ids:
        if rid not in rows:
            continue
        for t in chosen:
            if t == "runs" or t not in str(rows[rid].get("parts", "")).split(","):
                continue
            df = store.read(t, [rid])
            res.files.append(_write(df.drop(columns=["run_id"], errors="ignore"), out / rid / f"{t}.csv"))
    return res


def _write(df, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return path
