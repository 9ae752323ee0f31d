"""Speed-up of a study on the embedded Dask LocalCluster: 1 worker against 2, in the same run.

Runs the quick Fig. 5 study (or the study given) into fresh folders with --workers 1 and
--workers 2 (cluster start-up included, as a user sees it) and reports wall times and the
speed-up. Goal on this 2-core machine: >= 1.8x. Usage: python bench/bench_parallel.py [STUDY] [--full]
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from quadruped.runs import run_study
from quadruped.study import load_study

ROOT = Path(__file__).resolve().parent.parent


def timed(study, workers: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        store = run_study(study, Path(d), progress=False, serial=False, workers=workers)
        dt = time.perf_counter() - t0
        assert (store.read("runs")["status"] == "ok").all()
    return dt


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    path = Path(args[0]) if args else ROOT / "studies" / "fig5_waist_stiffness.toml"
    study = load_study(path, quick="--full" not in sys.argv)
    n = len(study.runs())
    sim = sum(r.duration_s for r in study.runs())
    timed(study, 1)  # warm the numba and FMU caches so both cases start alike
    t1 = timed(study, 1)
    t2 = timed(study, 2)
    print(f"study {path.name} ({'quick' if study.quick else 'full'}): {n} runs, {sim:.0f} s simulated")
    print(f"{'workers':>8} {'wall s':>8}")
    print(f"{1:>8} {t1:>8.1f}")
    print(f"{2:>8} {t2:>8.1f}")
    print(f"speed-up 2 vs 1 workers: {t1 / t2:.2f}x (goal >= 1.8x)")


if __name__ == "__main__":
    main()
