"""Multi-fidelity identification (issue 21): a search on the compiled twin (``search_body = "numba"``),
its best trials re-scored on the Exudyn body, the best chosen by that score."""
from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from quadruped.cli import main as cosim_main

CAL = """
[study]
name = "cal-twin"
kind = "calibrate"
[controller.parameters]
ramp_time = 0.5
[record]
timeseries = []
[calibrate]
sampler = "random"
trials = 3
batch = 3
seed = 2
search_body = "numba"
rescore_best = 2
parameters = {{ "body.f" = [2.2, 3.0] }}
targets = {{ trot = {{ metric = "attractor", duration_s = 3.0, after_s = 1.0, n_strides = 4, delta_13 = 3.1, value = 3.1, tol = 0.15 }} }}
"""


def _unit_types(folder):
    man = json.loads((folder / "manifest.json").read_text())
    return {u["type"] for r in man["runs"] for u in r["config"]["units"] if u["name"] == "body"}


def test_a_search_on_the_twin_is_rescored_on_exudyn(tmp_path):
    study = tmp_path / "cal.toml"
    study.write_text(CAL.format())
    out = tmp_path / "out"
    assert cosim_main(["run", str(study), "--out", str(out), "--workers", "2"]) == 0
    # the trials ran on the twin, the re-scoring on the Exudyn body
    assert _unit_types(out / "evaluations" / "batch-000") == {"body_numba:BodyUnit"}
    assert _unit_types(out / "evaluations" / "rescore-exudyn") == {"body_exudyn:BodyUnit"}
    t = pd.read_parquet(out / "calibration.parquet")
    done = t[t["state"] == "COMPLETE"]
    rescored = done[done["exudyn.score"].notna()]
    assert len(done) == 3 and len(rescored) == 2
    # the two best of the twin's scores were re-scored, and the twin and Exudyn agree closely
    assert set(rescored["trial"]) == set(done.nsmallest(2, "score")["trial"])
    for _, r in rescored.iterrows():
        assert abs(r["metric.trot"] - r["exudyn.metric.trot"]) < 0.05, r
    best_by_exudyn = int(rescored.loc[rescored["exudyn.score"].idxmin(), "trial"])
    head = (out / "best.toml").read_text().splitlines()[0]
    assert f"best trial ({best_by_exudyn})" in head and "on the Exudyn body" in head and "on the twin" in head
    # the card shows both bodies' measurements
    assert cosim_main(["report", str(out)]) == 0
    targets = pd.read_csv(out / "tables" / "targets.csv")
    assert {"measured (twin)", "measured (Exudyn)", "verdict (twin)", "verdict (Exudyn)"} <= set(targets.columns)
    html = (out / "report.html").read_text()
    assert "on the Exudyn body" in html and "re-scored" in html


def test_search_body_is_checked(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(CAL.format().replace('search_body = "numba"', 'search_body = "mujoco"'))
    assert cosim_main(["validate", str(study)]) == 2
    err = capsys.readouterr().err
    assert "calibrate.search_body" in err and "exudyn, numba" in err
    study.write_text(CAL.format().replace('search_body = "numba"\n', ''))
    assert cosim_main(["validate", str(study)]) == 2
    assert "rescore_best" in capsys.readouterr().err
