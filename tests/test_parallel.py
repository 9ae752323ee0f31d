"""Studies at scale: a real multi-process Dask cluster on loopback, kill-and-resume, failure isolation."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import loopback_dask

from quadruped.runs import run_study
from quadruped.study import load_study

ROOT = Path(__file__).resolve().parent.parent

GRID = """
[study]
name = "grid"
kind = "grid"
duration_s = {dur}
[controller]
fmu = "{fmu}"
[controller.parameters]
ramp_time = 0.5
[grid]
parameters = {{ "body.f" = {fs} }}
initial_delta_13 = [3.1]
[record]
every_steps = 100
"""


def grid_study(tmp_path, fmu, fs="[2.0, 2.6, 3.2]", dur=1.5, name="grid.toml"):
    p = tmp_path / name
    p.write_text(GRID.format(fmu=fmu, fs=fs, dur=dur))
    return p


def identical(a: Path, b: Path):
    for name in ("events.parquet", "timeseries.parquet"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ra = pd.read_parquet(a / "runs.parquet").drop(columns=["wall_time_s", "cpu_time_s"])
    rb = pd.read_parquet(b / "runs.parquet").drop(columns=["wall_time_s", "cpu_time_s"])
    pd.testing.assert_frame_equal(ra, rb)


@pytest.fixture
def loopback_cluster():
    """`dask scheduler` and two `dask worker` processes, started as separate commands."""
    with loopback_dask.loopback_cluster(2, env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}) as addr:
        yield addr


def test_cluster_results_are_bit_identical_to_serial(loopback_cluster, cpg_fmu, tmp_path):
    study = load_study(grid_study(tmp_path, cpg_fmu))
    run_study(study, tmp_path / "serial", progress=False, serial=True)
    store = run_study(study, tmp_path / "cluster", progress=False, serial=False, scheduler=loopback_cluster)
    assert (store.read("runs")["status"] == "ok").all()
    identical(tmp_path / "serial", tmp_path / "cluster")


@pytest.mark.parametrize("dask", [False, True], ids=["run-processes", "embedded-dask"])
def test_two_local_workers_match_serial(cpg_fmu, tmp_path, dask):
    study = load_study(grid_study(tmp_path, cpg_fmu, fs="[2.0, 3.2]", dur=1.0))
    run_study(study, tmp_path / "serial", progress=False, serial=True)
    run_study(study, tmp_path / "local", progress=False, serial=False, workers=2, dask=dask)
    identical(tmp_path / "serial", tmp_path / "local")


def test_killed_client_resumes_without_losing_or_recomputing(cpg_fmu, tmp_path):
    p = grid_study(tmp_path, cpg_fmu, fs="[2.0, 2.3, 2.6, 2.9]", dur=1.5)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "quadruped.cli", "run", str(p), "--out", str(out), "--serial", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    parts = out / "parts"
    t0 = time.time()
    while time.time() - t0 < 120:  # kill as soon as the first run is complete
        if parts.is_dir() and any((d / "run.json").is_file() for d in parts.iterdir()):
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = {d.name: (d / "run.json").stat().st_mtime_ns for d in parts.iterdir() if (d / "run.json").is_file()}
    assert 1 <= len(done) < 4
    r = subprocess.run(cmd[:-1], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"{len(done)} of 4 runs already complete" in r.stderr
    for rid, mtime in done.items():  # completed parts were neither recomputed nor lost
        assert (parts / rid / "run.json").stat().st_mtime_ns == mtime
    run_study(load_study(p), tmp_path / "fresh", progress=False, serial=True)
    identical(out, tmp_path / "fresh")
    st = subprocess.run([sys.executable, "-m", "quadruped.cli", "status", str(out)], capture_output=True, text=True)
    assert "4 done, 0 failed, 0 pending" in st.stdout


def test_a_failing_run_is_recorded_and_the_others_continue(cpg_fmu, tmp_path):
    # f = -1 is rejected by the body (setup failure); f = 2.6 with absurdly weak legs falls.
    p = tmp_path / "fail.toml"
    p.write_text(GRID.format(fmu=cpg_fmu, fs="[-1.0, 2.6]", dur=1.5)
                 + "\n[body.parameters]\nkappa_leg = 100.0\n")
    store = run_study(load_study(p), tmp_path / "o", progress=False, serial=False, workers=2)
    runs = store.read("runs").set_index("sweep.body.f")
    assert runs.loc[-1.0, "status"] == "failed" and "'f'" in runs.loc[-1.0, "reason"]
    assert runs.loc[2.6, "status"] == "ok"
    fall = tmp_path / "fall.toml"
    fall.write_text(GRID.format(fmu=cpg_fmu, fs="[2.6]", dur=2.5) + "\n[body.parameters]\nkappa_leg = 0.5\n")
    runs = run_study(load_study(fall), tmp_path / "f", progress=False, serial=True).read("runs")
    assert runs.loc[0, "status"] == "failed" and "fall" in runs.loc[0, "reason"]


def test_timeout_fails_the_run_not_the_study(cpg_fmu, tmp_path):
    p = grid_study(tmp_path, cpg_fmu, fs="[2.6]", dur=30.0)
    runs = run_study(load_study(p), tmp_path / "o", progress=False, serial=True, timeout_s=1.0).read("runs")
    assert runs.loc[0, "status"] == "failed" and "timeout" in runs.loc[0, "reason"]
    assert 0 < runs.loc[0, "sim_time_s"] < 30.0

# A killed Dask worker (the one holding a run, with 1 and 2 workers): tests/test_hostile.py.
