"""Study files: every error names the file and the field; expansion is deterministic."""
import math
import subprocess
import sys

import pytest

from quadruped.study import StudyError, initial_phases, load_study


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[study]
name = "x"
duration_s = 1.0
[controller.parameters]
T_st = 0.3
[initial]
delta_13 = 2.0
[quick.study]
duration_s = 0.5
"""


def test_valid_study_expands_to_hashed_run(tmp_path):
    from quadruped.runs import batch
    s = load_study(write(tmp_path, BASE))
    runs = batch(s).runs
    assert len(runs) == 1 and len(runs[0].run_id) == 16
    assert runs[0].config.steps == 10000
    assert runs[0].run_id == batch(load_study(write(tmp_path, BASE, "t.toml"))).runs[0].run_id
    q = batch(load_study(write(tmp_path, BASE), quick=True)).runs[0]
    assert q.config.steps == 5000 and q.run_id != runs[0].run_id


def test_initial_phases_give_the_requested_differences():
    ph = initial_phases(2.0)
    wrap = lambda x: x % (2 * math.pi)
    assert math.isclose(wrap(ph["phi0_1"] - ph["phi0_3"]), 2.0)
    assert math.isclose(wrap(ph["phi0_1"] - ph["phi0_2"]), math.pi)
    assert math.isclose(wrap(ph["phi0_3"] - ph["phi0_4"]), math.pi)
    assert all(0 <= v < 2 * math.pi for v in ph.values())


@pytest.mark.parametrize("text,field", [
    ("[study]\nname='x'\n", "study.duration_s"),
    ("[study]\nduration_s = -1\n", "study.duration_s"),
    ("[study]\nduration_s = 1\nkind = 'bogus'\n", "study.kind"),
    ("[study]\nduration_s = 1\ndurration_s = 2\n", "study.durration_s"),
    ("[study]\nduration_s = 1\n[controllr]\n", "[controllr]"),
    ("[study]\nduration_s = 1\n[controller.parameters]\nT_st = 'a'\n", "controller.parameters.T_st"),
    ("[study]\nduration_s = 'long'\n", "study.duration_s"),
    ("[study]\nduration_s = 1\nscheme = 'euler'\n", "study.scheme"),
    ("[study]\nduration_s = 1\n[controller]\nfmu = 'builtin:Nope'\n", "controller.fmu"),
    ("[study]\nduration_s = 1\n[record]\ntimeseries = ['x_1']\n", "record.timeseries[0]"),
    ("[study\nduration_s = 1\n", ""),
])
def test_errors_name_file_and_field(tmp_path, text, field):
    p = write(tmp_path, text)
    with pytest.raises(StudyError) as e:
        load_study(p)
    assert str(p) in str(e.value) and field in str(e.value)


def test_quick_missing_is_an_error(tmp_path):
    with pytest.raises(StudyError, match=r"\[quick\]"):
        load_study(write(tmp_path, "[study]\nduration_s = 1\n"), quick=True)


def test_cli_bad_study_exits_nonzero_without_traceback(tmp_path):
    p = write(tmp_path, "[study]\nduration_s = -1\n")
    r = subprocess.run([sys.executable, "-m", "quadruped.cli", "validate", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "study.duration_s" in r.stderr and str(p) in r.stderr
    r = subprocess.run([sys.executable, "-m", "quadruped.cli", "run", str(tmp_path / "missing.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not found" in r.stderr and "Traceback" not in r.stderr
