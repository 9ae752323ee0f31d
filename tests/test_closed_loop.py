"""End to end: a short closed-loop study through the CLI code path, determinism, failure isolation."""
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadruped.runs import run_study
from quadruped.study import load_study

ROOT = Path(__file__).resolve().parent.parent

SHORT = """
[study]
name = "short"
duration_s = 2.0
[controller]
fmu = "{fmu}"
[controller.parameters]
T_st = 0.3
ramp_time = 0.5
[body.parameters]
f = 2.6
[initial]
delta_13 = 3.1
[record]
every_steps = 20
"""


@pytest.fixture(scope="module")
def short_study(tmp_path_factory, cpg_fmu):
    d = tmp_path_factory.mktemp("study")
    p = d / "short.toml"
    p.write_text(SHORT.format(fmu=cpg_fmu))
    return p


@pytest.fixture(scope="module")
def short_result(short_study, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    run_study(load_study(short_study), out, progress=False)
    return out


def test_short_closed_loop_walks_and_records(short_result):
    runs = pd.read_parquet(short_result / "runs.parquet")
    assert runs.loc[0, "status"] == "ok", runs.loc[0, "reason"]
    assert runs.loc[0, "steps"] == 20000 and runs.loc[0, "sim_time_s"] == pytest.approx(2.0)
    ev = pd.read_parquet(short_result / "events.parquet")
    # every limb lands about once per stride (T = 0.4 s) after the first swing
    counts = ev.groupby("limb").size()
    assert set(counts.index) == {1, 2, 3, 4} and counts.min() >= 3
    # the left-right coupling of Eq. 9 (K12 = K34 = 10) holds Δ12 and Δ34 near π against the resets
    for col in ("delta_12", "delta_34"):
        assert (np.abs((ev[col] - math.pi + math.pi) % (2 * math.pi) - math.pi) < 0.3).all(), col
    # and the trot start stays in the walk/trot band over these 2 s (no drift to pace)
    assert ev["delta_13"].between(2.3, 3.6).all()
    # the phase-resetting CPG sets the landed limb's phase to φ_AEP = 2π(1 − β) = π/2 (Eq. 7)
    landed = ev.apply(lambda r: r[f"phase_{int(r['limb'])}"], axis=1)
    assert np.allclose(landed, math.pi / 2, atol=1e-9)
    ts = pd.read_parquet(short_result / "timeseries.parquet")
    assert len(ts) == 20000 // 20 + 1 and ts["t"].iloc[-1] == pytest.approx(2.0)
    assert ts["body.x_3"].min() > 0.08  # it stayed up


def test_manifest_records_study_and_fmu(short_result, cpg_fmu):
    import json
    from cosim.fmu_unit import sha256_file
    man = json.loads((short_result / "manifest.json").read_text())
    assert man["fmus"][sha256_file(cpg_fmu)]["unit"] == "controller"
    assert "duration_s = 2.0" in man["study_text"]
    units = {u["name"]: u for u in man["runs"][0]["config"]["units"]}
    assert units["controller"]["parameters"]["T_st"] == 0.3
    assert man["runs"][0]["identity"]["units"]["controller"]["sha256"] == sha256_file(cpg_fmu)
    assert man["runs"][0]["identity"]["units"]["body"]["parameters"]["kappa_leg"] == 10.0  # a default


def test_same_study_twice_gives_identical_parquet(short_study, short_result, tmp_path):
    run_study(load_study(short_study), tmp_path, progress=False)
    for name in ("events.parquet", "timeseries.parquet"):
        assert (tmp_path / name).read_bytes() == (short_result / name).read_bytes(), name
    a = pd.read_parquet(tmp_path / "runs.parquet").drop(columns=["wall_time_s", "cpu_time_s"])
    b = pd.read_parquet(short_result / "runs.parquet").drop(columns=["wall_time_s", "cpu_time_s"])
    pd.testing.assert_frame_equal(a, b)


def test_rerun_resumes_without_recomputing(short_study, short_result, capsys):
    import io
    s = io.StringIO()
    parts = sorted(f for f in (short_result / "parts").rglob("*") if f.is_file())
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in parts}
    run_study(load_study(short_study), short_result, progress=True, stream=s)
    assert "1 of 1 runs already complete" in s.getvalue()
    # the run's part: its record, events, time series and motion (recorded by default for short runs)
    assert {p.name for p in parts} == {"run.json", "events.parquet", "timeseries.parquet", "motion.parquet"}
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in parts} == before


def test_bad_body_parameter_fails_the_run_with_a_reason(tmp_path, cpg_fmu):
    p = tmp_path / "bad.toml"
    p.write_text(SHORT.format(fmu=cpg_fmu).replace("f = 2.6", "f = -1.0"))
    store = run_study(load_study(p), tmp_path / "o", progress=False)
    runs = store.read("runs")
    assert runs.loc[0, "status"] == "failed" and "'f'" in runs.loc[0, "reason"]
