"""A run's recorded motion in a results folder, for ``cosim animate``: which run (the only one, or the
one asked for), its body's parameters (the stick figure is that body's geometry), and the time window,
each refused with a message that says what to do (no such run, no motion recorded, a window outside
the run). The drawing is quadruped.animation's.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.errors import CosimError
from cosim.results import ResultStore, read_manifest
from cosim.suggest import close_matches

#: how a study records the motion (quadruped.study.kinds.draft.records_motion; docs and messages)
HOW_TO_RECORD = ("set [record] motion = true in the study (on by default for runs of at most 150 s) and run it "
                 "again, e.g. `cosim run STUDY --set record.motion=true`")


class MotionError(CosimError):
    """A run's motion cannot be animated as asked; the message names the folder, the run or the option."""


@dataclass
class RunMotion:
    run_id: str
    index: int
    status: str
    motion: pd.DataFrame          # t, the body's coordinates, contact_1..4
    body_parameters: dict
    title: str


def _runs_list(runs: list[dict], status: dict[str, str]) -> str:
    return "; ".join(f"{r['index']} {r['run_id']} ({status.get(r['run_id'], '?')})" for r in runs[:12]) + (
        f"; … ({len(runs) - 12} more)" if len(runs) > 12 else "")


def pick_run(results_dir: str | Path, run: str | None = None) -> RunMotion:
    """The run ``run`` (its id, a unique prefix of it, or its index) of the folder, or its only run."""
    d = Path(results_dir)
    man = read_manifest(d)   # a clear error when DIR is not a results folder
    runs = man["runs"]
    store = ResultStore(d)
    checks = {r["run_id"]: store.check(r["run_id"]) for r in runs}
    status = {rid: (row["status"] if row else ("not run" if why == "not run" else "incomplete"))
              for rid, (row, why) in checks.items()}
    if not runs:
        raise MotionError(f"{d}: the study has no runs")
    if run is None:
        if len(runs) > 1:
            raise MotionError(f"{d}: {len(runs)} runs; choose one with --run ID: {_runs_list(runs, status)}")
        chosen = runs[0]
    else:
        exact = [r for r in runs if r["run_id"] == run]
        prefix = [r for r in runs if r["run_id"].startswith(run)]
        index = [r for r in runs if str(r["index"]) == run]
        found = exact or index or (prefix if len(prefix) == 1 else [])
        if not found:
            near = close_matches(run, [r["run_id"] for r in runs])
            hint = f" (did you mean {' or '.join(near)}?)" if near else ""
            what = "matches several runs" if len(prefix) > 1 else "is not a run of this study"
            raise MotionError(f"--run {run}: {what}{hint}; the runs of {d} (index, id, status): "
                              f"{_runs_list(prefix if len(prefix) > 1 else runs, status)}")
        chosen = found[0]
    rid = chosen["run_id"]
    row, why = checks[rid]
    if row is None:
        raise MotionError(f"{d}: run {rid} is {'not run yet' if why == 'not run' else f'incomplete ({why})'}; "
                          f"`cosim run` its study again to complete it")
    if "motion" not in str(row.get("parts", "")).split(","):
        raise MotionError(f"{d}: run {rid} recorded no motion (its tables: {row.get('parts') or 'none'}); to animate "
                          f"a run, {HOW_TO_RECORD}")
    motion = store.read("motion", [rid])
    body = next((u.get("parameters", {}) for u in chosen.get("config", {}).get("units", [])
                 if u.get("name") == "body"), {})
    title = f"{man.get('study', '')} run {chosen['index']} ({rid})" + (
        f", {row['status']}: {str(row.get('reason', ''))[:60]}" if row["status"] != "ok" else "")
    return RunMotion(rid, int(chosen["index"]), str(row["status"]), motion.drop(columns=["run_id"], errors="ignore"),
                     dict(body), title)


def check_window(rm: RunMotion, t_from: float | None, t_to: float | None) -> None:
    """--from and --to within the recorded motion, --from before --to."""
    t = rm.motion["t"]
    if not len(t):
        raise MotionError(f"run {rm.run_id}: its motion table is empty; {HOW_TO_RECORD}")
    lo, hi = float(t.iloc[0]), float(t.iloc[-1])
    span = f"the run's motion spans {lo:g} to {hi:g} s"
    if t_from is not None and t_to is not None and not t_from < t_to:
        raise MotionError(f"--from {t_from:g} --to {t_to:g}: --from must be before --to")
    if t_from is not None and not lo - 1e-9 <= t_from < hi:
        raise MotionError(f"--from {t_from:g}: {span}")
    if t_to is not None and not lo < t_to <= hi + 1e-9:
        raise MotionError(f"--to {t_to:g}: {span}")
