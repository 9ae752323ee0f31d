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


# ---- the registry of study kinds

def test_every_kind_is_known_in_its_order_whatever_was_imported_first(tmp_path):
    """The loader names the kinds it knows: the five of quadruped.study.kinds and the two identification
    kinds, in quadruped.study.registry.MODULES' order, even when the identification kinds were imported
    first (here, in a fresh process)."""
    code = ("import quadruped.identify.kinds\n"
            "from quadruped.study import StudyError, load_study\n"
            "import sys\n"
            "try:\n"
            "    load_study(sys.argv[1])\n"
            "except StudyError as e:\n"
            "    print(e)\n")
    p = write(tmp_path, "[study]\nduration_s = 1\nkind = 'bogus'\n")
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert ("unknown kind 'bogus'; expected one of single, grid, ramp, return_map, nested, sensitivity, "
            "calibrate") in r.stdout


def test_importing_the_application_loads_no_kind():
    """The kinds are imported when a study is loaded, not with the application (the identification kinds
    bring SALib, optuna and the batch machinery): `cosim --help` stays quick."""
    code = ("import sys, quadruped.cli, quadruped.study\n"
            "from quadruped.study.registry import MODULES\n"
            "loaded = [m for m in sys.modules if m in MODULES or m.startswith('quadruped.identify')]\n"
            "assert not loaded, loaded\n"
            "quadruped.study.kinds()\n"
            "assert 'quadruped.identify.kinds' in sys.modules and 'quadruped.study.kinds.nested' in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


def test_a_kind_registered_from_elsewhere_is_expanded_by_the_loader(tmp_path, monkeypatch):
    """A kind is one module that registers itself: the loader dispatches to it by name, with its table's
    schema checked, and lists it after the project's own kinds."""
    from quadruped.study import registry
    from quadruped.study.kinds import draft as D

    class Twice(D.DraftKind):
        name = "twice"
        table = "twice"
        schema = {"f": list}
        needs_duration = True

        def drafts(self, study, base):
            out = []
            for f in study.data["twice"]["f"]:
                d = base.copy()
                D.set_fixed(study, d, "body", "f", f)
                out.append(d)
            return out

    monkeypatch.setattr(registry, "KINDS", dict(registry.kinds()))
    registry.register(Twice())
    assert list(registry.kinds())[-1] == "twice"
    study = load_study(write(tmp_path, "[study]\nkind = 'twice'\nduration_s = 0.5\n[twice]\nf = [2.0, 3.0]\n"))
    assert [r.unit("body").parameters["f"] for r in study.runs()] == [2.0, 3.0]
    with pytest.raises(StudyError, match=r"twice\.g: unknown field"):
        load_study(write(tmp_path, "[study]\nkind = 'twice'\nduration_s = 0.5\n[twice]\ng = 1\n", "t.toml"))
