"""A corpus of bad inputs and faults (issue 11), each through the `cosim` command line.

Every case asserts the exit code, that no traceback reached the user, that the culprit (file,
field, variable or unit) is named, and that nothing already computed was lost. Simulations are
0.2 s long; the cases that need a cluster or signals are marked slow.
"""
from __future__ import annotations

import json
import re
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import faulty_fmus
import loopback_dask
from quadruped.cli import main as cosim_main
from cosim.results import FolderLock, ResultStore

SHORT = """
[study]
name = "{name}"
kind = "{kind}"
duration_s = {dur}
{study_extra}
[controller]
fmu = "{fmu}"
[controller.parameters]
ramp_time = 0.1
{ctrl}
[body.parameters]
f = 2.6
{body}
[initial]
delta_13 = 3.1
[record]
every_steps = 100
{tail}
"""


def study(tmp_path: Path, fmu, name="h", kind="single", dur=0.2, ctrl="", body="", tail="", study_extra="",
          file="s.toml") -> Path:
    p = tmp_path / file
    p.write_text(SHORT.format(name=name, kind=kind, dur=dur, fmu=fmu, ctrl=ctrl, body=body, tail=tail,
                              study_extra=study_extra))
    return p


def grid(tmp_path, fmu, heights=(0.015, 0.02), name="g", file="g.toml", dur=0.2):
    return study(tmp_path, fmu, name=name, kind="grid", dur=dur, file=file,
                 tail=f'[grid]\nparameters = {{ "controller.swing_height" = {list(heights)} }}\n')


def cli(capsys, *args) -> tuple[int, str, str]:
    code = cosim_main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def no_traceback(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err, err


def cli_proc(*args, timeout=300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadruped.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def parts_snapshot(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in (out / "parts").rglob("*.parquet")}


# ------------------------------------------------------------------ fixtures

#: when the NaN-producing faulty controllers start producing NaN (s): after the first landings
NAN_AT_S = 0.5

@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    d = tmp_path_factory.mktemp("faulty")
    # every fault only with swing_height >= 0.018: at its default (0.015) the controller is healthy, so
    # validation (which drives the controller alone with its contract's parameters; swing_height is not
    # one of them) passes and the fault happens inside a run
    return {"segfault": faulty_fmus.segfaulting(d, 0.1, swing_height_at_least=0.018),
            # the NaN faults after the first landings, so that the failing run has events to check
            "nan_phases": faulty_fmus.nan_phases(d, NAN_AT_S, swing_height_at_least=0.018),
            "nan_targets": faulty_fmus.nan_targets(d, NAN_AT_S, swing_height_at_least=0.018),
            "hang": faulty_fmus.hanging(d, 0.05, swing_height_at_least=0.018)}


@pytest.fixture(scope="module")
def done(tmp_path_factory, cpg_fmu):
    """A completed two-run study folder (copied by the tests that must not lose it)."""
    d = tmp_path_factory.mktemp("done")
    p = grid(d, cpg_fmu, heights=(0.015, 0.016))
    r = cli_proc("run", p, "--out", d / "out", "--serial", "--no-progress")
    assert r.returncode == 0, r.stderr
    return p, d / "out"


def copy_done(done, tmp_path) -> tuple[Path, Path]:
    import shutil
    p, out = done
    shutil.copytree(out, tmp_path / "out")
    shutil.copy(p, tmp_path / "g.toml")
    return tmp_path / "g.toml", tmp_path / "out"


# ------------------------------------------------------------------ 1. identity and provenance

def test_fmu_rebuilt_from_changed_c_is_a_changed_identity(done, tmp_path, capsys):
    import shutil
    _, out = copy_done(done, tmp_path)
    fmu = tmp_path / "ctrl.fmu"
    shutil.copy(next(iter(json.loads((out / "manifest.json").read_text())["fmus"].values()))["path"], fmu)
    p = grid(tmp_path, fmu, heights=(0.015, 0.016))
    shutil.rmtree(out)
    assert cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")[0] == 0
    before = parts_snapshot(out)
    faulty_fmus._variant(tmp_path, "ctrl", "    /* a changed comment: the FMU's sources/ differ */\n")
    code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")
    assert code == 2 and "units.controller.sha256" in err and "--force" in err and "--out NEW" in err, err
    no_traceback(err)
    assert parts_snapshot(out) == before
    code, st, err = cli(capsys, "status", out)
    assert code == 0 and "STALE" in st and "units.controller.sha256" in st, st  # stale, but whole
    code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress", "--force")
    assert code == 0, err
    sup = list((out / "superseded").glob("*/parts/*/run.json"))
    assert len(sup) == 2  # the old runs are set aside, not deleted
    assert "STALE" not in cli(capsys, "status", out)[1]


def test_changed_body_default_changes_the_run_id(cpg_fmu, monkeypatch, tmp_path):
    """A default that changes in the body's code changes the identity (defaults included)."""
    from body_exudyn.params import BodyParams
    from cosim import identity
    from quadruped.runs import batch
    from quadruped.study import load_study
    a = batch(load_study(study(tmp_path, cpg_fmu))).runs[0]
    defaults = list(BodyParams.__init__.__defaults__)
    fields = [f for f in BodyParams.__dataclass_fields__ if f != "joint"]
    defaults[fields.index("kappa_leg")] = 30.0
    monkeypatch.setattr(BodyParams.__init__, "__defaults__", tuple(defaults))
    identity._python_unit_identity.cache_clear()
    b = batch(load_study(study(tmp_path, cpg_fmu))).runs[0]
    identity._python_unit_identity.cache_clear()
    assert a.run_id != b.run_id
    assert b.identity["units"]["body"]["parameters"]["kappa_leg"] == 30.0
    assert a.identity["units"]["body"]["parameters"]["kappa_leg"] == 10.0


def test_body_source_hash_follows_the_source(tmp_path):
    import shutil
    from body_exudyn import BodyUnit
    from cosim.identity import source_hash
    here = Path(BodyUnit.__module__.replace(".", "/")).parent
    pkg = Path(__import__("body_exudyn").__file__).parent
    assert BodyUnit().identity()["source"] == source_hash((str(pkg),))
    copy = tmp_path / "body_copy"
    shutil.copytree(pkg, copy, ignore=shutil.ignore_patterns("__pycache__"))
    h0 = source_hash((str(copy),))
    with open(copy / "params.py", "a") as f:
        f.write("\n# edited\n")
    source_hash.cache_clear()
    assert source_hash((str(copy),)) != h0 and str(here)


def test_builds_are_byte_reproducible(tmp_path):
    from controllers.build import BUILTINS, build_builtin
    from cosim.fmu_unit import sha256_file
    for name in BUILTINS:
        a = build_builtin(name, tmp_path / "a")
        time.sleep(1.05)  # a zip timestamp or build date would now differ
        b = build_builtin(name, tmp_path / "b")
        assert sha256_file(a) == sha256_file(b), name


def test_another_study_into_the_same_folder_is_refused(done, tmp_path, capsys, cpg_fmu):
    _, out = copy_done(done, tmp_path)
    before = parts_snapshot(out)
    other = study(tmp_path, cpg_fmu, name="other", file="other.toml")
    code, _, err = cli(capsys, "run", other, "--out", out, "--serial", "--no-progress")
    assert code == 2 and "'g'" in err and "'other'" in err and "one study" in err, err
    no_traceback(err)
    assert parts_snapshot(out) == before
    assert json.loads((out / "manifest.json").read_text())["study"] == "g"


@pytest.mark.parametrize("damage", ["delete", "garbage"])
def test_a_deleted_or_damaged_part_is_noticed_and_rerun(done, tmp_path, capsys, damage):
    p, out = copy_done(done, tmp_path)
    rid = json.loads((out / "manifest.json").read_text())["runs"][1]["run_id"]
    ev = out / "parts" / rid / "events.parquet"
    if damage == "delete":
        ev.unlink()
    else:
        ev.write_bytes(b"not parquet")
    code, _, err = cli(capsys, "report", out)
    assert code == 3 and rid in err and "incomplete" in err, err  # written, but without that run
    assert rid in (out / "report.html").read_text()
    code, st, err = cli(capsys, "status", out)
    assert code == 3 and "1 incomplete" in st, st
    code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")
    assert code == 0 and f"rerunning {rid}" in err and "events.parquet" in err, err
    assert cli(capsys, "report", out)[0] == 0 and cli(capsys, "status", out)[0] == 0  # whole again
    assert ResultStore(out).run_row(rid) is not None
    ref = pd.read_parquet(done[1] / "events.parquet")
    pd.testing.assert_frame_equal(pd.read_parquet(out / "events.parquet"), ref)


def test_a_truncated_run_json_makes_status_and_report_say_partial(done, tmp_path, capsys):
    """`cosim status` and `cosim report` exit 3 (written, but some runs are incomplete) on a folder
    with a truncated run.json, as `cosim run` does for a study with failed runs."""
    _, out = copy_done(done, tmp_path)
    rid = json.loads((out / "manifest.json").read_text())["runs"][0]["run_id"]
    rj = out / "parts" / rid / "run.json"
    rj.write_bytes(rj.read_bytes()[: len(rj.read_bytes()) // 2])
    code, st, _ = cli(capsys, "status", out)
    assert code == 3 and "incomplete" in st, st
    code, _, err = cli(capsys, "report", out)
    assert code == 3 and rid in err, err
    no_traceback(err)


def test_a_second_writer_is_refused_naming_the_first(done, tmp_path, capsys):
    p, out = copy_done(done, tmp_path)
    with FolderLock(out, "test holder"):
        code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")
        assert code == 2 and "in use" in err and f"pid {os.getpid()}" in err, err
        assert "in use" in cli(capsys, "status", out)[1]
    no_traceback(err)


def test_timeouts_are_retried_by_a_rerun_and_failures_kept(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu, dur=3.0)
    out = tmp_path / "o"
    code, stdout, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress", "--timeout", "0.3")
    assert code == 3 and "timeout" in stdout, (stdout, err)
    code, stdout, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")
    assert code == 0 and "retrying the failed run (timeout" in err, err
    assert pd.read_parquet(out / "runs.parquet")["status"].tolist() == ["ok"]


def test_permanent_failures_are_kept_unless_retry_failed(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu, dur=1.5, body="kappa_leg = 0.5")  # weak legs: it falls
    out = tmp_path / "o"
    assert cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")[0] == 3
    rid = json.loads((out / "manifest.json").read_text())["runs"][0]["run_id"]
    t0 = (out / "parts" / rid / "run.json").stat().st_mtime_ns
    code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress")
    assert code == 3 and "already complete" in err
    assert (out / "parts" / rid / "run.json").stat().st_mtime_ns == t0
    code, _, err = cli(capsys, "run", p, "--out", out, "--serial", "--no-progress", "--retry-failed")
    assert code == 3 and "retrying the failed run (fall" in err, err
    assert (out / "parts" / rid / "run.json").stat().st_mtime_ns != t0


# ------------------------------------------------------------------ 2. faults stay inside their run

def test_a_controller_that_crashes_alone_is_refused_at_validation(tmp_path, capsys):
    """Validation drives the controller alone (the contract's behavioural stage) in a child process:
    a crash there is a clear refusal, not a dead orchestrator."""
    (tmp_path / "fmu").mkdir()
    crashing = faulty_fmus.segfaulting(tmp_path / "fmu", 0.1)  # whatever its parameters
    p = study(tmp_path, crashing)
    code, stdout, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress")
    assert code == 2 and "behaviour" in err and "crash: signal 11 (SIGSEGV)" in err, (stdout, err)
    assert str(p) in err
    no_traceback(err)
    assert not (tmp_path / "o" / "parts").exists()  # nothing ran


def test_segfault_in_a_single_run_fails_that_run(tmp_path, capsys, faulty):
    p = grid(tmp_path, faulty["segfault"], heights=(0.015, 0.02))
    code, stdout, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress")
    assert code == 3 and "crash: signal 11 (SIGSEGV)" in stdout, (stdout, err)
    no_traceback(err)
    runs = pd.read_parquet(tmp_path / "o" / "runs.parquet").set_index("sweep.controller.swing_height")
    assert runs.loc[0.02, "reason"] == "crash: signal 11 (SIGSEGV)" and runs.loc[0.015, "status"] == "ok"
    # a rerun retries a crash (transient) and crashes again, still cleanly
    assert cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress")[0] == 3


@pytest.mark.parametrize("mode", ["--serial", "--workers=2", "--dask"])
def test_segfault_in_a_study_fails_only_its_run(tmp_path, capsys, faulty, mode):
    p = grid(tmp_path, faulty["segfault"], heights=(0.015, 0.02, 0.016))
    code, stdout, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress", mode)
    assert code == 3, (stdout, err)
    no_traceback(err)
    assert err.count("Dask dashboard: http") == (1 if mode == "--dask" else 0)  # once, not per worker
    assert "exudyn" not in err.lower()  # no import notes from any process
    runs = pd.read_parquet(tmp_path / "o" / "runs.parquet").set_index("sweep.controller.swing_height")
    assert runs.loc[0.02, "reason"] == "crash: signal 11 (SIGSEGV)"
    assert (runs.loc[[0.015, 0.016], "status"] == "ok").all()


def test_a_hanging_fmu_is_killed_at_the_timeout(tmp_path, capsys, faulty, monkeypatch):
    monkeypatch.setattr("cosim.batch.executor.KILL_GRACE_S", 1.0)
    p = grid(tmp_path, faulty["hang"], heights=(0.015, 0.02))
    t0 = time.time()
    code, stdout, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress", "--timeout", "1")
    assert code == 3 and "timeout: killed after" in stdout, (stdout, err)
    assert time.time() - t0 < 30


@pytest.mark.parametrize("which, var", [("nan_phases", "phase_1"), ("nan_targets", "theta_ref_2_1")])
def test_non_finite_outputs_fail_the_run_naming_unit_variable_and_time(tmp_path, capsys, faulty, which, var):
    p = grid(tmp_path, faulty[which], heights=(0.015, 0.02), dur=0.8)
    code, stdout, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-progress")
    assert code == 3, (stdout, err)
    runs = pd.read_parquet(tmp_path / "o" / "runs.parquet").set_index("sweep.controller.swing_height")
    reason = runs.loc[0.02, "reason"]
    assert reason.startswith("nan:") and "'controller'" in reason and f"'{var}'" in reason and "t = " in reason, \
        reason
    t_fail = float(re.search(r"t = ([0-9.]+)", reason).group(1))
    assert NAN_AT_S <= t_fail < NAN_AT_S + 0.01  # the first step with a NaN output ends the run
    ev = pd.read_parquet(tmp_path / "o" / "events.parquet")
    failed = ev[ev["run_id"] == runs.loc[0.02, "run_id"]]
    # the failing run keeps the landings recorded before the NaN, each finite, none from the NaN on
    assert len(failed) >= 2 and (failed["t"] < t_fail).all()
    assert np.isfinite(failed[["delta_13", "phase_1", "phase_3", "t"]].to_numpy(dtype=float)).all()
    assert (ev["run_id"] == runs.loc[0.015, "run_id"]).sum() >= len(failed)  # the healthy run lands on


def test_pythonfmu_bad_parameter_reason_is_the_fmus_message(tmp_path, capsys):
    from controllers.build import build_builtin
    fmu = build_builtin("PyOpenLoopGait", tmp_path)
    p = study(tmp_path, fmu, ctrl="T_st = -0.3").read_text().replace("ramp_time = 0.1", "")
    (tmp_path / "p.toml").write_text(p)
    # validation drives the controller with the study's parameters: the FMU's own message refuses it
    code, stdout, err = cli(capsys, "run", tmp_path / "p.toml", "--out", tmp_path / "o", "--no-progress")
    assert code == 2 and "T_st = -0.3 must be > 0" in err, err
    no_traceback(err)
    # a later run of a grid: the behaviour stage drives only the values every run shares, and this FMU
    # rejects T_st at its first step, not at set-up; the run fails with the FMU's message
    g = study(tmp_path, fmu, kind="grid", tail='[grid]\nparameters = { "controller.T_st" = [0.3, -0.3] }\n',
              file="g.toml").read_text().replace("ramp_time = 0.1", "")
    (tmp_path / "g.toml").write_text(g)
    code, stdout, err = cli(capsys, "run", tmp_path / "g.toml", "--out", tmp_path / "og", "--no-progress")
    assert code == 3, err
    runs = pd.read_parquet(tmp_path / "og" / "runs.parquet").set_index("sweep.controller.T_st")
    assert "T_st = -0.3 must be > 0" in runs.loc[-0.3, "reason"], runs["reason"]


def _py_variant(tmp_path: Path, tag: str, t_st: float) -> Path:
    """PyOpenLoopGait built from a copy of its script (same file name, other default T_st)."""
    from controllers.build import PY_CONTROLLER_SCRIPT, build_python_fmu
    d = tmp_path / tag
    d.mkdir()
    script = d / PY_CONTROLLER_SCRIPT.name
    script.write_text(PY_CONTROLLER_SCRIPT.read_text().replace("self.T_sw, self.T_st, self.D = 0.1, 0.3, 0.056",
                                                               f"self.T_sw, self.T_st, self.D = 0.1, {t_st}, 0.056"))
    return build_python_fmu(d, f"Py{tag}", script=script)


def test_two_pythonfmu_fmus_of_one_script_name_never_share_a_process(tmp_path, capsys):
    from cosim.fmu_unit import FmuProcessConflict, FmuUnit
    a, b = _py_variant(tmp_path, "A", 0.3), _py_variant(tmp_path, "B", 0.5)
    ua = FmuUnit(a)
    with pytest.raises(FmuProcessConflict, match="py_open_loop_gait"):
        FmuUnit(b)
    ua.terminate()
    # studies, one after the other in one cosim process: each runs with its own FMU's behaviour
    omegas = []
    for tag, fmu in (("A", a), ("B", b)):
        text = SHORT.format(name=tag, kind="single", dur=0.5, fmu=fmu, ctrl="", body="", tail="", study_extra="")
        text = text.replace("ramp_time = 0.1", "")
        p = tmp_path / f"{tag}.toml"
        p.write_text(text.replace("every_steps = 100", 'every_steps = 100\ntimeseries = ["controller.phase_1"]'))
        code, out, err = cli(capsys, "run", p, "--out", tmp_path / f"o{tag}", "--no-progress")
        assert code == 0, (out, err)
        ts = pd.read_parquet(tmp_path / f"o{tag}" / "timeseries.parquet")
        ph = ts["controller.phase_1"].to_numpy()
        omegas.append((ph[2] - ph[1]) / (ts["t"].iloc[2] - ts["t"].iloc[1]))
    assert omegas[0] == pytest.approx(2 * 3.141592653589793 / 0.4, rel=1e-6)
    assert omegas[1] == pytest.approx(2 * 3.141592653589793 / 0.6, rel=1e-6)


@pytest.fixture
def dask_cluster(request):
    """A `dask scheduler` and N `dask worker` processes (each with its nanny) on loopback."""
    with loopback_dask.loopback_cluster(request.param) as addr:
        yield addr


def _kill_a_worker_holding_a_run(tmp_path, cpg_fmu, options, which="worker_pid"):
    """SIGKILL, 0.3 s into a run, the process ``which`` names in .running/ (``worker_pid``: the process
    the executor watches, ``pid``: the run's own process)."""
    p = grid(tmp_path, cpg_fmu, heights=(0.015, 0.016, 0.017), dur=2.0)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "quadruped.cli", "run", str(p), "--out", str(out), *options,
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    t0 = time.time()
    while killed is None and time.time() - t0 < 120 and proc.poll() is None:
        for m in (out / ".running").glob("*.json") if (out / ".running").is_dir() else []:
            try:
                info = json.loads(m.read_text())
            except ValueError:
                continue
            if info.get(which):
                time.sleep(0.3)
                os.kill(info[which], signal.SIGKILL)
                killed = info
                break
        time.sleep(0.05)
    stdout, err = proc.communicate(timeout=300)
    assert killed is not None, "no running run was found to kill"
    assert proc.returncode == 0, err
    no_traceback(err)
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 3 and (runs["status"] == "ok").all(), runs[["status", "reason"]]
    r = cli_proc("run", p, "--out", tmp_path / "serial", "--serial", "--no-progress")
    assert r.returncode == 0
    for name in ("events.parquet", "timeseries.parquet"):
        assert (out / name).read_bytes() == (tmp_path / "serial" / name).read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_a_killed_run_process_loses_nothing(tmp_path, cpg_fmu, workers):
    """SIGKILL the run process that holds a run (named by .running/): the run is retried in a restarted
    process; every run is recorded, as in a serial run."""
    _kill_a_worker_holding_a_run(tmp_path, cpg_fmu, [f"--workers={workers}"])


@pytest.mark.slow
def test_a_killed_run_process_under_a_dask_worker_loses_nothing(tmp_path, cpg_fmu):
    """SIGKILL the run's own process under a Dask worker (cosim.child, not the worker): the same retry
    rule as the local pool's (cosim.batch.retry_after) runs it again, and the study exits 0."""
    _kill_a_worker_holding_a_run(tmp_path, cpg_fmu, ["--dask", "--workers=1"], which="pid")


@pytest.mark.slow
@pytest.mark.parametrize("dask_cluster", [1, 2], indirect=True)
def test_a_killed_dask_worker_loses_nothing(tmp_path, cpg_fmu, dask_cluster):
    """SIGKILL the Dask worker that holds a run: its nanny restarts it, the task is retried and gets the
    FMU again (it travels with every task); every run is recorded, as in a serial run."""
    _kill_a_worker_holding_a_run(tmp_path, cpg_fmu, [f"--scheduler={dask_cluster}"])


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
@pytest.mark.parametrize("mode", ["--workers=2", "--dask"])
def test_interrupting_a_parallel_study_leaves_a_clean_terminal(tmp_path, cpg_fmu, how, mode):
    p = grid(tmp_path, cpg_fmu, heights=(0.015, 0.016, 0.017, 0.018), dur=3.0)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "quadruped.cli", "run", str(p), "--out", str(out), mode,
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    t0 = time.time()
    while time.time() - t0 < 120 and not (out / ".running").is_dir():
        time.sleep(0.1)
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGINT) if how == "SIGINT" else os.kill(proc.pid, signal.SIGKILL)
    if how == "SIGKILL":
        time.sleep(8.0)  # the orphaned workers notice and leave, without a word on the terminal
    stdout, _ = proc.communicate(timeout=120)
    assert "Traceback" not in stdout and "CommClosedError" not in stdout and "KeyboardInterrupt" not in stdout, stdout
    if how == "SIGINT":
        assert proc.returncode == 130 and "rerun the same command to resume" in stdout, stdout
    r = cli_proc("run", p, "--out", out, "--serial", "--no-progress")
    assert r.returncode == 0, r.stderr


# ------------------------------------------------------------------ 3. inputs checked before the first step

BAD_STUDIES = [
    # (what, replacement applied to the short study, field named)
    ("step inf", ("duration_s = 0.2", "duration_s = 0.2\nstep_size_s = inf"), "study.step_size_s"),
    ("duration inf", ("duration_s = 0.2", "duration_s = inf"), "study.duration_s"),
    ("duration huge", ("duration_s = 0.2", "duration_s = 1e12"), "--allow-long"),
    ("duration not whole steps", ("duration_s = 0.2", "duration_s = 0.20005"), "study.duration_s"),
    ("duration negative", ("duration_s = 0.2", "duration_s = -1.0"), "study.duration_s"),
    ("delta nan", ("delta_13 = 3.1", "delta_13 = nan"), "initial.delta_13"),
    ("body nan", ("f = 2.6", "f = nan"), "body.parameters.f"),
    ("every_steps 0", ("every_steps = 100", "every_steps = 0"), "record.every_steps"),
    ("min_off not whole", ("every_steps = 100", "every_steps = 100\nmin_off_s = 0.00015"), "record.min_off_s"),
    ("unknown variable recorded", ("every_steps = 100", 'every_steps = 100\ntimeseries = ["body.x_9"]'),
     "record.timeseries[0]"),
    ("quick typo", ("[initial]", "[quick.study]\ndurration_s = 0.1\n[initial]"), "quick.study.durration_s"),
    ("quick wrong type", ("[initial]", "[quick.study]\nduration_s = 'short'\n[initial]"), "quick.study.duration_s"),
    ("quick not whole", ("[initial]", "[quick.study]\nduration_s = 0.10001\n[initial]"),
     "[quick] variant: study.duration_s"),
    ("unknown quick table", ("[initial]", "[quick.bogus]\nx = 1\n[initial]"), "[quick.bogus]"),
    ("scheme", ("duration_s = 0.2", "duration_s = 0.2\nscheme = 'euler'"), "study.scheme"),
    ("body parameter range", ("f = 2.6", "f = -1.0"), "'f'"),
    ("controller parameter range", ("ramp_time = 0.1", "ramp_time = 0.1\nT_st = -0.3"), "T_st"),
    ("unknown controller parameter", ("ramp_time = 0.1", "ramp_time = 0.1\nK_99 = 1.0"), "'K_99'"),
    ("missing fmu", ('fmu = "', 'fmu = "/nonexistent/'), "/nonexistent/"),
]

RAMP = """
[ramp]
parameter = "{param}"
up = [{a}, {b}]
mode = "staircase"
step = {step}
dwell_s = {dwell}
settle_s = 0.1
"""

BAD_RAMPS = [
    ("beta reaches 1", dict(param="controller.beta", a=0.75, b=1.0, step=0.05, dwell=0.1), "ramp.up"),
    ("beta past 1", dict(param="controller.beta", a=0.75, b=1.2, step=0.05, dwell=0.1), "ramp.up"),
    ("negative step", dict(param="body.f", a=2.0, b=2.4, step=-0.1, dwell=0.1), "ramp.step"),
    ("step larger than range", dict(param="body.f", a=2.0, b=2.3, step=0.6, dwell=0.1), "ramp.step"),
    ("dwell below one step", dict(param="body.f", a=2.0, b=2.2, step=0.1, dwell=0.00001), "ramp.dwell_s"),
    ("dwell not whole steps", dict(param="body.f", a=2.0, b=2.2, step=0.1, dwell=0.10005), "ramp.dwell_s"),
    ("unknown parameter path", dict(param="legs.f", a=2.0, b=2.2, step=0.1, dwell=0.1), "ramp.parameter"),
]


@pytest.mark.parametrize("what, edit, field", BAD_STUDIES, ids=[c[0] for c in BAD_STUDIES])
def test_bad_study_is_refused_before_the_first_step(tmp_path, capsys, cpg_fmu, what, edit, field):
    p = study(tmp_path, cpg_fmu)
    text = p.read_text()
    assert edit[0] in text
    p.write_text(text.replace(edit[0], edit[1], 1))
    for cmd in ("validate", "run"):
        code, out, err = cli(capsys, cmd, p, "--out", tmp_path / "o") if cmd == "run" else cli(capsys, cmd, p)
        assert code == 2, (what, cmd, out, err)
        assert field in err and (str(p) in err or "/nonexistent/" in err), (what, cmd, err)
        no_traceback(err)
    assert not (tmp_path / "o" / "parts").exists()  # nothing started


@pytest.mark.parametrize("what, kw, field", BAD_RAMPS, ids=[c[0] for c in BAD_RAMPS])
def test_bad_ramp_is_refused(tmp_path, capsys, cpg_fmu, what, kw, field):
    p = study(tmp_path, cpg_fmu, kind="ramp", tail=RAMP.format(**kw))
    code, _, err = cli(capsys, "validate", p)
    assert code == 2 and field in err and str(p) in err, (what, err)
    no_traceback(err)


def test_suspicious_values_are_warned_about(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu, study_extra="step_size_s = 0.0002").read_text().replace("delta_13 = 3.1",
                                                                                        "delta_13 = 7.0")
    (tmp_path / "w.toml").write_text(p)
    code, _, err = cli(capsys, "validate", tmp_path / "w.toml")
    assert code == 0, err
    assert "study.step_size_s" in err and "above 0.0001 s" in err and "stable" in err
    assert "initial.delta_13 = 7.0" in err and "0.716815" in err


def test_allow_long_lifts_the_duration_limit_but_not_the_memory_guard(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu)
    p.write_text(p.read_text().replace("duration_s = 0.2", "duration_s = 3000.0"))
    assert cli(capsys, "validate", p)[0] == 2
    code, out, err = cli(capsys, "validate", p, "--allow-long")
    assert code == 0, err
    p.write_text(p.read_text().replace("every_steps = 100", "every_steps = 1"))
    code, _, err = cli(capsys, "validate", p, "--allow-long")
    assert code == 2 and "record.every_steps" in err and "GiB" in err


@pytest.mark.parametrize("opt, value", [("--timeout", "0"), ("--timeout", "nan"), ("--timeout", "-1"),
                                        ("--workers", "0"), ("--scheduler", "not a url"),
                                        ("--scheduler", "localhost")])
def test_bad_options_are_refused(tmp_path, capsys, cpg_fmu, opt, value):
    p = study(tmp_path, cpg_fmu)
    code, _, err = cli(capsys, "run", p, "--out", tmp_path / "o", f"{opt}={value}")
    assert code == 2 and opt in err, err
    no_traceback(err)
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_is_refused_quickly_and_writes_nothing(tmp_path, capsys, cpg_fmu):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = study(tmp_path, cpg_fmu)
    t0 = time.time()
    code, _, err = cli(capsys, "run", p, "--out", tmp_path / "o", f"--scheduler=tcp://127.0.0.1:{port}")
    assert code == 2 and f"tcp://127.0.0.1:{port}" in err and "10 s" in err, err
    assert time.time() - t0 < 25
    assert not (tmp_path / "o" / "manifest.json").exists()


def test_corrupted_fmu_is_named_and_leaves_no_extraction(tmp_path, capsys, cpg_fmu):
    bad = tmp_path / "bad.fmu"
    data = bytearray(Path(cpg_fmu).read_bytes())
    data[len(data) // 3: len(data) // 3 + 200] = b"\x00" * 200  # inside a member: CRC errors
    bad.write_bytes(bytes(data))
    root = Path(tempfile.gettempdir()) / f"cosim-fmu-{os.getuid()}"
    before = set(root.glob(".x-*")) if root.is_dir() else set()
    p = study(tmp_path, bad)
    for args in (("validate", p), ("inspect", bad), ("run", p, "--out", tmp_path / "o")):
        code, out, err = cli(capsys, *args)
        assert code in (2, 4) and "bad.fmu" in (err + out), (args, out, err)
        no_traceback(err)
    after = set(root.glob(".x-*")) if root.is_dir() else set()
    assert after <= before


def test_study_file_that_is_not_utf8(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu)
    p.write_bytes(p.read_bytes().replace(b'name = "h"', b'name = "h\xe9"'))
    code, _, err = cli(capsys, "validate", p)
    assert code == 2 and str(p) in err and "UTF-8" in err
    no_traceback(err)


def test_garbage_manifest_is_named(done, tmp_path, capsys):
    p, out = copy_done(done, tmp_path)
    before = parts_snapshot(out)
    (out / "manifest.json").write_text("{ not json")
    for args in (("run", p, "--out", out, "--serial"), ("status", out), ("report", out)):
        code, _, err = cli(capsys, *args)
        assert code == 2 and "manifest.json" in err, (args, err)
        no_traceback(err)
    assert parts_snapshot(out) == before


def test_out_that_is_a_file_or_read_only(tmp_path, capsys, cpg_fmu):
    p = study(tmp_path, cpg_fmu)
    f = tmp_path / "afile"
    f.write_text("x")
    code, _, err = cli(capsys, "run", p, "--out", f)
    assert code == 2 and "afile" in err and "not a folder" in err
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        r = subprocess.run(["mount", "--bind", str(ro), str(ro)], capture_output=True)
        r2 = subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], capture_output=True)
        if r.returncode or r2.returncode:
            subprocess.run(["umount", str(ro)], capture_output=True)
            pytest.skip("running as root without permission for a read-only bind mount")
    else:
        ro.chmod(0o555)
    try:
        code, _, err = cli(capsys, "run", p, "--out", ro)
        assert code == 2 and str(ro) in err and "not writable" in err, err
        no_traceback(err)
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(ro)], capture_output=True)
        else:
            ro.chmod(0o755)


def test_status_and_report_of_a_folder_that_is_not_a_study(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for cmd in ("status", "report"):
        code, _, err = cli(capsys, cmd, tmp_path / "empty")
        assert code == 2 and "empty" in err and "manifest.json" in err, err


def test_exit_code_table_is_in_the_readme():
    """The README's table lists exactly the codes the command line defines, each with its meaning."""
    import re

    from quadruped import cli as cli_module
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    table = readme[readme.index("Exit codes of `cosim`"):]
    rows = dict(re.findall(r"^\| (\d+) \| (.+?) \|$", table[:table.index("\n\n", table.index("| code |"))], re.M))
    defined = {getattr(cli_module, n) for n in dir(cli_module) if n.startswith("EXIT_")}
    assert {int(c) for c in rows} == defined, (sorted(rows), sorted(defined))
    words = {0: "success", 1: "internal error", 2: "bad input", 3: "partial", 4: "contract", 130: "interrupted"}
    for code, word in words.items():
        assert word in rows[str(code)], (code, rows[str(code)])
