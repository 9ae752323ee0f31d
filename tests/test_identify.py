"""The identify study kinds on problems with known answers (mock units through the real machinery):
Morris μ* and σ against the elementary effects of the analytic function, a calibration that
recovers a known parameter, a killed calibration that continues the same sequence of trials, and
the errors of bad [sensitivity]/[calibrate] tables."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadruped.cli import main as cosim_main
from quadruped.identify import sensitivity_plan
from quadruped.study import StudyError, load_study

SENS = """
[study]
name = "quad-sens"
kind = "sensitivity"
system = "empty"
step_size_s = 0.001

[units.q]
type = "mock:Quadratic"
parameters = {a = 1.0, b = 0.0, c = 0.0, x = 2.0}

[sensitivity]
trajectories = 8
levels = 4
seed = 3
parameters = {"q.a" = [0.0, 1.0], "q.x" = [1.0, 2.0], "q.c" = [-2.0, 2.0]}
metrics = {y = {metric = "final", variable = "q.y", duration_s = 0.01}}
"""

CAL = """
[study]
name = "quad-cal"
kind = "calibrate"
system = "empty"
step_size_s = 0.001

[units.q]
type = "mock:Quadratic"
parameters = {a = 1.0, b = 0.0, c = 0.0, x = 2.0}

[calibrate]
sampler = "tpe"
trials = TRIALS
batch = 4
seed = 5
parameters = {"q.x" = [0.0, 3.0]}
targets = {y = {metric = "final", variable = "q.y", duration_s = 0.01, value = 2.25, tol = 0.05}}
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_morris_matches_the_analytic_elementary_effects(tmp_path):
    """y = a x² + c: μ*_c = 4 with σ = 0 (linear, range 4); μ* and σ of a and x are those of the
    elementary effects of the analytic function on the same SALib trajectories."""
    study_file = _write(tmp_path, "sens.toml", SENS)
    assert cosim_main(["run", str(study_file), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    got = pd.read_parquet(tmp_path / "out" / "sensitivity.parquet").set_index("parameter")
    plan = sensitivity_plan(load_study(study_file))
    names, k = plan.space.names, len(plan.space.names)
    span = np.array([b[1] - b[0] for b in plan.space.bounds])

    def f(row):
        a, x, c = row
        return a * x * x + c
    effects = {n: [] for n in names}
    for traj in plan.X.reshape(-1, k + 1, k):
        for p, q in zip(traj[:-1], traj[1:]):
            i = int(np.flatnonzero(p != q)[0])
            du = (q[i] - p[i]) / span[i]  # the step in the unit cube, as SALib counts it
            effects[names[i]].append((f(q) - f(p)) / du)
    for n in names:
        ee = np.array(effects[n])
        assert got.loc[n, "mu_star"] == pytest.approx(np.abs(ee).mean(), rel=1e-9), n
        assert got.loc[n, "sigma"] == pytest.approx(ee.std(ddof=1), rel=1e-9, abs=1e-12), n
    assert got.loc["q.c", "mu_star"] == pytest.approx(4.0, rel=1e-12)
    assert got.loc["q.c", "sigma"] == pytest.approx(0.0, abs=1e-12)
    assert got.loc["q.a", "sigma"] > 0.1 and got.loc["q.x", "sigma"] > 0.1  # non-linear: effects vary
    samples = pd.read_parquet(tmp_path / "out" / "samples.parquet")
    assert len(samples) == len(plan.X) and samples["y"].notna().all()
    # the simulated metric is the function itself at every sample
    want = [f(row) for row in plan.X]
    assert np.allclose(samples["y"], want, rtol=0, atol=1e-12)


def test_calibration_recovers_a_known_parameter(tmp_path):
    study_file = _write(tmp_path, "cal.toml", CAL.replace("TRIALS", "40"))
    assert cosim_main(["run", str(study_file), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    table = pd.read_parquet(tmp_path / "out" / "calibration.parquet")
    assert len(table) == 40 and (table["state"] == "COMPLETE").all()
    best = table.loc[table["score"].idxmin()]
    assert abs(best["param.q.x"] - 1.5) < 0.03  # y = x², target 2.25
    assert best["metric.y"] == pytest.approx(best["param.q.x"] ** 2, rel=1e-12)
    snippet = tomllib.loads((tmp_path / "out" / "best.toml").read_text())
    assert snippet == {"q": {"parameters": {"x": best["param.q.x"]}}}  # ready to paste into a study


def _cosim(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "quadruped.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True, **kw)


def test_calibration_killed_and_rerun_continues_the_same_trials(tmp_path):
    """Killed (SIGKILL, mid-batch) and rerun on 2 workers, it has the trials of an uninterrupted serial
    calibration, bit for bit, and recomputes none of the completed batches' runs."""
    study_file = _write(tmp_path, "cal.toml", CAL.replace("TRIALS", "16"))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert cosim_main(["run", str(study_file), "--out", str(whole), "--no-progress", "--serial"]) == 0
    proc = _cosim(["run", str(study_file), "--out", str(killed), "--no-progress", "--workers", "2"])
    deadline = time.monotonic() + 120
    while not (killed / "evaluations" / "batch-002" / "manifest.json").exists():  # mid-calibration
        assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read().decode()
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = killed / "calibration.parquet"
    assert not partial.exists()  # written only when the calibration is complete
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage
    st = optuna.load_study(study_name="quad-cal", storage=JournalStorage(JournalFileBackend(
        str(killed / "optuna.journal"))))
    told = [t for t in st.get_trials() if t.state == optuna.trial.TrialState.COMPLETE]
    assert 8 <= len(told) < 16  # killed between batches 2 and 4
    mtimes = {p: p.stat().st_mtime_ns for p in (killed / "evaluations").glob("batch-00[01]/parts/*/run.json")}
    assert cosim_main(["run", str(study_file), "--out", str(killed), "--no-progress"]) == 0
    a = pd.read_parquet(whole / "calibration.parquet")
    b = pd.read_parquet(killed / "calibration.parquet")
    cols = ["trial", "param.q.x", "metric.y", "score", "batch"]
    pd.testing.assert_frame_equal(a[cols], b[cols])  # the same trials, bit for bit, serial or 2 workers
    assert mtimes and all(p.stat().st_mtime_ns == m for p, m in mtimes.items())  # nothing recomputed


def test_calibration_refuses_a_changed_identity(tmp_path, capsys):
    study_file = _write(tmp_path, "cal.toml", CAL.replace("TRIALS", "4"))
    out = tmp_path / "out"
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress"]) == 0
    study_file.write_text(CAL.replace("TRIALS", "4").replace("a = 1.0, b = 0.0", "a = 1.0, b = 0.5"))
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "another identity" in err and "the model changed" in err
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress", "--force"]) == 0
    table = pd.read_parquet(out / "calibration.parquet")
    assert np.allclose(table["metric.y"], table["param.q.x"] ** 2 + 0.5 * table["param.q.x"])
    assert list((out / "superseded").glob("*/optuna.journal"))


def test_a_calibration_continues_to_more_trials_on_its_journal(tmp_path):
    """The number of trials says when to stop, not what a trial is: 4 trials continued to 8 on the same
    folder are the 8 trials of a calibration asked for 8 at once, and the 4 first are not recomputed."""
    four, eight = (_write(tmp_path, f"cal{n}.toml", CAL.replace("TRIALS", str(n))) for n in (4, 8))
    out, whole = tmp_path / "out", tmp_path / "whole"
    assert cosim_main(["run", str(four), "--out", str(out), "--no-progress", "--serial"]) == 0
    assert len(pd.read_parquet(out / "calibration.parquet")) == 4
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "evaluations").glob("batch-*/parts/*/run.json")}
    assert cosim_main(["run", str(eight), "--out", str(out), "--no-progress", "--serial"]) == 0
    assert cosim_main(["run", str(eight), "--out", str(whole), "--no-progress", "--serial"]) == 0
    cols = ["trial", "param.q.x", "metric.y", "score", "batch"]
    a, b = pd.read_parquet(out / "calibration.parquet"), pd.read_parquet(whole / "calibration.parquet")
    assert len(a) == 8
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert mtimes and all(p.stat().st_mtime_ns == m for p, m in mtimes.items())


@pytest.mark.parametrize("edit, field", [
    (("parameters = {\"q.x\" = [0.0, 3.0]}", "parameters = {\"q.x\" = [3.0, 0.0]}"), "calibrate.parameters.q.x"),
    (("parameters = {\"q.x\" = [0.0, 3.0]}", "parameters = {\"z.x\" = [0.0, 3.0]}"), "calibrate.parameters.z.x"),
    (("sampler = \"tpe\"", "sampler = \"grid\""), "calibrate.sampler"),
    (("metric = \"final\"", "metric = \"finale\""), "calibrate.targets.y.metric"),
    ((", tol = 0.05", ""), "calibrate.targets.y.tol"),
    (("duration_s = 0.01, value", "duration_s = 0.01, colour = 1, value"), "calibrate.targets.y.colour"),
    (("trials = 4", "trials = 0"), "calibrate"),
])
def test_bad_calibrate_tables_name_the_field(tmp_path, capsys, edit, field):
    text = CAL.replace("TRIALS", "4").replace(*edit)
    assert text != CAL.replace("TRIALS", "4")
    p = _write(tmp_path, "bad.toml", text)
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and field in err and "Traceback" not in err


@pytest.mark.parametrize("edit, field", [
    (("levels = 4", "levels = 3"), "sensitivity.levels"),
    (("trajectories = 8", "trajectories = 1"), "sensitivity.trajectories"),
    (("\"q.c\" = [-2.0, 2.0]", "\"q.c\" = [-2.0]"), "sensitivity.parameters.q.c"),
    (("metrics = {y = {metric = \"final\", variable = \"q.y\", duration_s = 0.01}}", "metrics = {}"),
     "sensitivity.metrics"),
    (("seed = 3", "seed = \"x\""), "sensitivity.seed"),
])
def test_bad_sensitivity_tables_name_the_field(tmp_path, capsys, edit, field):
    text = SENS.replace(*edit)
    assert text != SENS
    p = _write(tmp_path, "bad.toml", text)
    with pytest.raises(StudyError) as e:
        load_study(p)
    assert e.value.field.startswith(field) and str(p) in str(e.value)


def test_a_categorical_composite_needs_its_choices(tmp_path):
    text = SENS.replace('"q.c" = [-2.0, 2.0]', '"q.c" = [-2.0, 2.0], "system.knees" = ["mirrored", "sideways"]')
    with pytest.raises(StudyError) as e:
        load_study(_write(tmp_path, "bad.toml", text))
    assert e.value.field == "sensitivity.parameters.system.knees" and "sideways" in e.value.message


def test_the_screening_sets_every_sampled_parameter_in_every_run():
    """studies/identify/screening.toml: each evaluation's runs carry its sample, composites expanded
    into all the unit parameters they move (knees in body and controller, the stance depth in the
    controller and the body's posture), β through T_st (Eq. 3), the metric's own f."""
    from quadruped import identify as I
    from quadruped import parameters as P
    root = Path(__file__).resolve().parent.parent
    study = load_study(root / "studies" / "identify" / "screening.toml")
    plan = I.sensitivity_plan(study)
    assert len(plan.space.names) >= 12 and plan.method == "morris"
    ev = I.evaluations(study)
    assert len(ev.keys) == len(plan.X) == plan.trajectories * (len(plan.space.names) + 1)
    seen_knees = set()
    for key, params in zip(ev.keys, ev.params):
        for metric, pos in ev.index[key].items():
            spec = next(s for s in plan.specs if s.name == metric)
            for i in pos:
                units = {u.name: u.parameters for u in ev.configs[i].units}
                body, ctrl = units["body"], units["controller"]
                fore, hind = P.KNEES[params["system.knees"]]
                assert (body["knee_dir_fore"], body["knee_dir_hind"]) == (fore, hind)
                assert (ctrl["knee_dir_fore"], ctrl["knee_dir_hind"]) == (fore, hind)
                seen_knees.add(params["system.knees"])
                h = params["system.hip_height"]
                assert ctrl["hip_height"] == body["hip_height0"] == body["stance_depth0"] == h
                assert body["kappa_hip"] == params["body.kappa_hip"]
                assert ctrl["K_1_2"] == ctrl["K_4_3"] == params["controller.K_lr"]
                assert body["D_TL_x"] == body["D_TL_z"] == params["body.D_TL"]
                mode, k0 = P.KAPPA0_CONVENTIONS[params["body.kappa0_convention"]]
                assert body["kappa0_mode"] == mode and (body["kappa0_set"] == k0 or np.isnan(k0))
                if "controller.beta" in spec.parameters:
                    beta = spec.parameters["controller.beta"]
                    assert ctrl["T_st"] == pytest.approx(beta * ctrl["T_sw"] / (1 - beta), rel=1e-12)
                if "body.f" in spec.parameters and spec.kind != "transition":
                    assert body["f"] == spec.parameters["body.f"]
    assert len(seen_knees) >= 2


def test_sensitivity_with_targets_ranks_their_distances_and_reports(tmp_path):
    """A metric with a target also gets its distance |e| = |y - value| / tol ranked; the report
    (HTML and Markdown) renders it and ranks the parameters overall by their summed μ* over |e|."""
    text = SENS.replace('duration_s = 0.01}}', 'duration_s = 0.01, value = 2.0, tol = 0.5}}')
    study_file = _write(tmp_path, "sens.toml", text)
    out = tmp_path / "out"
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress"]) == 0
    table = pd.read_parquet(out / "sensitivity.parquet")
    assert set(table["metric"]) == {"y", "y |e|"}
    samples = pd.read_parquet(out / "samples.parquet")
    assert "y |e|" not in samples  # the distance is derived, the sample keeps the measured value
    assert cosim_main(["report", str(out)]) == 0 and cosim_main(["report", str(out), "--format", "md"]) == 0
    overall = pd.read_csv(out / "tables" / "overall.csv")
    e = table[table["metric"] == "y |e|"].set_index("parameter")["mu_star"]
    assert list(overall["parameter"]) == list(e.sort_values(ascending=False).index)
    assert np.allclose(overall["sum of mu_star"], e.sort_values(ascending=False).values)
    md = (out / "report.md").read_text()
    assert "Overall" in md and md.index(overall["parameter"][0]) < md.index(overall["parameter"][2])


def test_calibration_starts_with_the_given_settings(tmp_path):
    """[calibrate] start: the settings are the first trials, in order, whatever the batch size (five
    starts over two batches of four), and the sampler takes over after them."""
    starts = [0.3, 2.9, 0.7, 2.2, 1.1]
    text = CAL.replace("TRIALS", "8").replace("seed = 5", "seed = 5\nstart = [" + ", ".join(
        f'{{"q.x" = {x}}}' for x in starts) + "]")
    study_file = _write(tmp_path, "cal.toml", text)
    assert cosim_main(["run", str(study_file), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    table = pd.read_parquet(tmp_path / "out" / "calibration.parquet").sort_values("trial")
    assert table["param.q.x"].tolist()[:5] == starts
    assert table["batch"].tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    assert np.allclose(table["metric.y"], table["param.q.x"] ** 2, rtol=1e-12)
    assert len(set(table["param.q.x"].tolist()[5:]) - set(starts)) == 3   # then the sampler's own


@pytest.mark.parametrize("start, field, words", [
    ('[{"q.y" = 1.0}]', "calibrate.start[0]", "did you mean 'q.x'"),
    ('[{"q.x" = 4.0}]', "calibrate.start[0].q.x", "in [0, 3]"),
    ('[{}]', "calibrate.start[0]", "sets no value for q.x"),
    ('{"q.x" = 1.0}', "calibrate.start", "must be list"),
    ('[1.0]', "calibrate.start", "array of tables"),
])
def test_bad_calibration_starts_name_the_field(tmp_path, capsys, start, field, words):
    p = _write(tmp_path, "bad.toml", CAL.replace("TRIALS", "4").replace("seed = 5", f"seed = 5\nstart = {start}"))
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert field in err and words in err and "Traceback" not in err


def test_a_calibration_continues_on_another_machine_from_its_ledger(tmp_path, capsys):
    """A results folder does not outlive its machine; its trials.json does (it is small enough to
    commit). A new folder seeded from the ledger of 4 trials and continued to 8 has the 8 trials of a
    calibration asked for 8 at once, bit for bit, and evaluates only the new batch. A ledger from another
    model is refused, naming the field."""
    four = _write(tmp_path, "cal4.toml", CAL.replace("TRIALS", "4"))
    eight = _write(tmp_path, "cal8.toml", CAL.replace("TRIALS", "8"))
    first, whole, moved = tmp_path / "first", tmp_path / "whole", tmp_path / "moved"
    assert cosim_main(["run", str(four), "--out", str(first), "--no-progress", "--serial"]) == 0
    (tmp_path / "ledger.json").write_bytes((first / "trials.json").read_bytes())
    import shutil
    shutil.rmtree(first)  # the machine is gone
    resumed = _write(tmp_path, "resumed.toml",
                     CAL.replace("TRIALS", "8").replace("seed = 5", 'seed = 5\nresume_from = "ledger.json"'))
    assert cosim_main(["run", str(resumed), "--out", str(moved), "--no-progress", "--serial"]) == 0
    assert "4 trials from the ledger" in capsys.readouterr().err
    assert cosim_main(["run", str(eight), "--out", str(whole), "--no-progress", "--serial"]) == 0
    cols = ["trial", "param.q.x", "metric.y", "score", "batch"]
    a, b = pd.read_parquet(whole / "calibration.parquet"), pd.read_parquet(moved / "calibration.parquet")
    assert len(b) == 8 and b["batch"].tolist() == [0] * 4 + [1] * 4
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert sorted(p.name for p in (moved / "evaluations").iterdir()) == ["batch-001"]  # batch 0 not recomputed
    import json
    assert len(json.loads((moved / "trials.json").read_text())["trials"]) == 8
    stale = _write(tmp_path, "stale.toml", resumed.read_text().replace("a = 1.0, b = 0.0", "a = 1.0, b = 0.5"))
    assert cosim_main(["run", str(stale), "--out", str(tmp_path / "stale"), "--no-progress", "--serial"]) == 2
    err = capsys.readouterr().err
    assert "calibrate.resume_from" in err and "another identity" in err and "the model changed" in err
    assert "Traceback" not in err
    missing = _write(tmp_path, "missing.toml", resumed.read_text().replace("ledger.json", "nowhere.json"))
    assert cosim_main(["validate", str(missing)]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "calibrate.resume_from" in err and "nowhere.json" in err


def test_an_attractor_that_reads_nothing_is_refused(tmp_path, capsys):
    """An attractor reads the landings after after_s (10 s by default): one that lasts less would
    measure nothing in every trial, so validation refuses it and names the option."""
    text = CAL.replace("TRIALS", "4").replace(
        'targets = {y = {metric = "final", variable = "q.y", duration_s = 0.01, value = 2.25, tol = 0.05}}',
        'targets = {trot = {metric = "attractor", delta_13 = 3.1, duration_s = 2.0, value = 3.1, tol = 0.15}}')
    p = _write(tmp_path, "short.toml", text)
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "calibrate.targets.trot.after_s" in err and "lasts duration_s = 2 s" in err
    assert "Traceback" not in err


def test_a_change_to_the_scoring_code_makes_a_calibrations_trials_stale(tmp_path, capsys, monkeypatch):
    """A told trial keeps the score the metrics code gave it: the folder's identity carries that code's
    source, so a calibration continued after the scoring changed is refused, as is its ledger."""
    from quadruped.identify import calibrate as C
    study_file = _write(tmp_path, "cal.toml", CAL.replace("TRIALS", "4"))
    out = tmp_path / "out"
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress", "--serial"]) == 0
    (tmp_path / "ledger.json").write_bytes((out / "trials.json").read_bytes())
    monkeypatch.setattr(C, "scoring_source", lambda: "another scoring")
    assert cosim_main(["run", str(study_file), "--out", str(out), "--no-progress", "--serial"]) == 2
    assert "the scoring changed" in capsys.readouterr().err
    resumed = _write(tmp_path, "resumed.toml", CAL.replace("TRIALS", "8").replace(
        "seed = 5", 'seed = 5\nresume_from = "ledger.json"'))
    assert cosim_main(["run", str(resumed), "--out", str(tmp_path / "new"), "--no-progress", "--serial"]) == 2
    err = capsys.readouterr().err
    assert "calibrate.resume_from" in err and "the scoring changed" in err and "Traceback" not in err
