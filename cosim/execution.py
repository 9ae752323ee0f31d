"""Run a whole study: skip runs already complete, write each run's part as it finishes, merge."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from .fmu_unit import read_fmu_description, sha256_file
from .results import ResultStore, git_commit, package_versions
from .runner import ensure_fmu, execute
from .study import Study


def manifest(study: Study, fmu_path: Path, runs) -> dict:
    md = read_fmu_description(fmu_path)
    return {
        "study_file": str(study.path),
        "study_text": study.text,
        "quick": study.quick,
        "runs": [{"run_id": r.run_id, "index": r.index, "config": r.config} for r in runs],
        "fmu": {"path": str(fmu_path), "guid": md.guid, "sha256": sha256_file(fmu_path),
                "model_name": md.modelName},
        "versions": package_versions(),
        "git_commit": git_commit(),
    }


def run_study(study: Study, out_dir: Path, progress: bool = True, stream=None) -> ResultStore:
    """Serial execution (in-process). Completed runs found in ``out_dir`` are not recomputed."""
    stream = stream or sys.stderr
    fmu = ensure_fmu(study)
    runs = study.runs()
    store = ResultStore(out_dir)
    store.write_manifest(manifest(study, fmu, runs))
    done = store.done_ids()
    todo = [r for r in runs if r.run_id not in done]
    if done:
        stream.write(f"{len(runs) - len(todo)} of {len(runs)} runs already complete in {out_dir}; resuming\n")
    t0 = time.perf_counter()
    for k, spec in enumerate(todo):
        out = execute(spec, fmu, source=str(study.path), progress=progress)
        store.write_run(spec.run_id, out.run_row, out.events, out.timeseries)
        if progress:
            stream.write(f"run {k + 1}/{len(todo)} {spec.run_id}: {out.run_row['status']} "
                         f"({out.run_row['reason']}), {time.perf_counter() - t0:.0f} s\n")
    store.merge([r.run_id for r in runs])
    return store
