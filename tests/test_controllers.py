"""Issue 8: the controller contract check, the built-in alternative controllers, and the CLI.

Closed-loop runs with the body are in test_controllers_closed_loop.py.
"""
import math
import re
import subprocess
import sys
import zipfile

import fmpy
import numpy as np
import pytest

from fmu_edit import rewrite_md
from fmpy.validation import validate_fmu

from quadruped.cli import main as cosim_main
from quadruped.contract import FAIL, OK, QUADRUPED_CONTROLLER, WARN, check_fmu, check_unit
from cosim.fmu_unit import FmuUnit
from controllers.build import BUILTINS, build_builtin, is_stale

TWO_PI = 2 * math.pi
H = 1e-4


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """All built-ins, freshly built into one tmp folder."""
    d = tmp_path_factory.mktemp("builtins")
    return {name: build_builtin(name, d) for name in BUILTINS}


def edit_var(name, fn):
    """An XML edit applied to the one <ScalarVariable name=NAME> element only."""
    pat = re.compile(rf'<ScalarVariable name="{name}".*?</ScalarVariable>', re.S)

    def edit(xml):
        m = pat.search(xml)
        assert m, name
        return xml[:m.start()] + fn(m.group(0)) + xml[m.end():]
    return edit


# ---------------- conformance ----------------

@pytest.mark.parametrize("name", list(BUILTINS))
def test_every_builtin_conforms(fmus, name):
    rep = check_fmu(fmus[name])
    assert rep.ok, rep.table()
    for spec in QUADRUPED_CONTROLLER.variables:
        if spec.level == "required":
            assert rep.row(spec.name).status == OK, rep.row(spec.name)
    assert "=> conforms" in rep.table()


@pytest.mark.parametrize("name", ["KuramotoCPG", "PyOpenLoopGait"])
def test_new_builtins_pass_fmpy_validate(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


def test_missing_variable_is_a_fail_row(fmus, tmp_path):
    bad = rewrite_md(fmus["KuramotoCPG"], tmp_path / "m.fmu",
                     lambda x: x.replace('name="theta_ref_2_1"', 'name="theta_2_1"'))
    rep = check_fmu(bad)
    assert not rep.ok
    assert [r.item for r in rep.problems] == ["theta_ref_2_1"]
    assert rep.row("theta_ref_2_1").found == "missing"
    assert "does NOT conform: 1 problem" in rep.table()


def test_wrong_causality_type_and_unit_are_fail_rows(fmus, tmp_path):
    def edits(xml):
        xml = edit_var("contact_2", lambda e: e.replace('causality="input"', 'causality="local"'))(xml)
        xml = edit_var("phase_3", lambda e: re.sub(r"<Real[^>]*/>", "<Integer/>", e))(xml)
        xml = edit_var("theta_ref_1_1", lambda e: e.replace('unit="rad"', 'unit="deg"'))(xml)
        return xml.replace('<Unit name="rad">', '<Unit name="deg"><BaseUnit rad="1" factor="0.0174533"/></Unit>'
                                                '<Unit name="rad">')
    rep = check_fmu(rewrite_md(fmus["PhaseResetCPG"], tmp_path / "c.fmu", edits))
    assert {r.item for r in rep.problems} == {"contact_2", "phase_3", "theta_ref_1_1"}
    assert "wrong causality local" in rep.row("contact_2").found
    assert "wrong type Integer" in rep.row("phase_3").found
    assert "wrong unit 'deg'" in rep.row("theta_ref_1_1").found


def test_model_exchange_only_fails_and_fmi3_is_not_supported(fmus, tmp_path):
    def to_me(xml):
        xml = re.sub(r"<CoSimulation([^>]*?)(/?)>", r"<ModelExchange\1\2>", xml)
        return xml.replace("</CoSimulation>", "</ModelExchange>")
    rep = check_fmu(rewrite_md(fmus["PhaseResetCPG"], tmp_path / "me.fmu", to_me))
    assert rep.row("co-simulation").status == FAIL and "model exchange only" in rep.row("co-simulation").found
    assert not rep.ok
    rep3 = check_fmu(rewrite_md(fmus["PhaseResetCPG"], tmp_path / "v3.fmu",
                                lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="3.0"')))
    assert rep3.row("FMI version").status == FAIL and "not supported" in rep3.row("FMI version").found


@pytest.mark.parametrize("step, status", [("0.0001", OK), ("0.00005", OK), ("0.0003", FAIL), (None, WARN)])
def test_fixed_step_fmu_must_divide_the_master_step(fmus, tmp_path, step, status):
    def fixed(xml):
        xml = xml.replace('canHandleVariableCommunicationStepSize="true"',
                          'canHandleVariableCommunicationStepSize="false"')
        if step is None:
            return re.sub(r"<DefaultExperiment[^>]*/>", "", xml)
        return re.sub(r'stepSize="[^"]*"', f'stepSize="{step}"', xml)
    rep = check_fmu(rewrite_md(fmus["KuramotoCPG"], tmp_path / "f.fmu", fixed))
    assert rep.row("step size").status == status, rep.row("step size")
    assert rep.ok == (status != FAIL)


def test_missing_recommended_parameter_is_only_a_warning(fmus, tmp_path):
    rep = check_fmu(rewrite_md(fmus["PyOpenLoopGait"], tmp_path / "r.fmu",
                               lambda x: x.replace('name="phi0_1"', 'name="start_phase_1"')))
    assert rep.ok and rep.row("phi0_1").status == WARN


def test_not_an_fmu_is_a_report_not_a_traceback(tmp_path):
    p = tmp_path / "x.fmu"
    p.write_text("hello")
    rep = check_fmu(p)
    assert not rep.ok and "not a zip" in rep.row("FMU file").found
    assert not check_fmu(tmp_path / "missing.fmu").ok


def test_check_unit_on_a_loaded_fmu(fmus):
    u = FmuUnit(fmus["KuramotoCPG"], "controller")
    try:
        assert check_unit(u).ok
    finally:
        u.terminate()


# ---------------- CLI ----------------

def test_cli_inspect_contract_exit_codes(fmus, tmp_path, capsys):
    assert cosim_main(["inspect", str(fmus["KuramotoCPG"]), "--contract", "quadruped-controller"]) == 0
    assert "=> conforms" in capsys.readouterr().out
    bad = rewrite_md(fmus["KuramotoCPG"], tmp_path / "b.fmu", lambda x: x.replace('name="T_st"', 'name="Tst"'))
    assert cosim_main(["inspect", str(bad), "--contract", "quadruped-controller"]) == 4
    out = capsys.readouterr().out
    assert re.search(r"T_st\s+Real parameter \[s\]\s+missing\s+FAIL", out), out
    # the installed entry point gives the same exit code
    r = subprocess.run([sys.executable, "-m", "quadruped.cli", "inspect", str(bad), "--contract",
                        "quadruped-controller"], capture_output=True, text=True)
    assert r.returncode == 4 and "does NOT conform" in r.stdout


def test_cli_fmu_build_names_and_all(tmp_path, capsys):
    assert cosim_main(["fmu", "build", "--name", "KuramotoCPG", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "KuramotoCPG.fmu").is_file()
    assert cosim_main(["fmu", "build", "--name", "NoSuchCPG", "--out", str(tmp_path)]) == 2
    assert "built-ins: PhaseResetCPG, KuramotoCPG, PyOpenLoopGait, QuadrupedBody" in capsys.readouterr().err
    assert cosim_main(["fmu", "build", "--all", "--out", str(tmp_path / "all")]) == 0
    assert sorted(p.name for p in (tmp_path / "all").glob("*.fmu")) == sorted(f"{n}.fmu" for n in
                                                                             list(BUILTINS) + ["QuadrupedBody"])
    assert not any(is_stale(n, tmp_path / "all" / f"{n}.fmu") for n in BUILTINS)
    assert is_stale("PyOpenLoopGait", tmp_path / "nothing.fmu")


# ---------------- KuramotoCPG alone (no body) ----------------

def _unit(path, **params):
    u = FmuUnit(path, "controller")
    u.set_parameters(params)
    u.initialize(H)
    return u


def _delta13_after(u, seconds):
    g, ph = u.make_getter([f"phase_{i}" for i in range(1, 5)])
    for _ in range(int(round(seconds / H))):
        u.step()
    g()
    return (ph[0] - ph[2]) % TWO_PI, (ph[0] - ph[1]) % TWO_PI, (ph[2] - ph[3]) % TWO_PI


PHI0_D13_22 = {"phi0_1": math.pi, "phi0_2": 0.0, "phi0_3": math.pi - 2.2, "phi0_4": TWO_PI - 2.2}


@pytest.mark.parametrize("gait, d13", [(1, math.pi / 2), (2, math.pi), (3, 0.0)])
def test_kuramoto_pulls_delta13_to_the_gait_preset(fmus, gait, d13):
    u = _unit(fmus["KuramotoCPG"], gait=gait, **PHI0_D13_22)
    try:
        d, d12, d34 = _delta13_after(u, 1.5)
    finally:
        u.terminate()
    assert abs((d - d13 + math.pi) % TWO_PI - math.pi) < 1e-3
    assert abs(d12 - math.pi) < 1e-3 and abs(d34 - math.pi) < 1e-3


def test_kuramoto_without_coupling_keeps_the_initial_delta13(fmus):
    u = _unit(fmus["KuramotoCPG"], K_all=0.0, **PHI0_D13_22)
    try:
        d, _, _ = _delta13_after(u, 1.0)
    finally:
        u.terminate()
    assert abs(d - 2.2) < 1e-9  # Sec. II D: with neither Eq. 6 nor Eq. 7 the initial state stays


def test_kuramoto_custom_delta_when_gait_is_0(fmus):
    # Delta*_13 = 1.0 rad, consistent with Delta*_12 = Delta*_34 = pi (psi = 0, -pi, -1, -1-pi)
    psi = (0.0, -math.pi, -1.0, -1.0 - math.pi)
    deltas = {f"Delta_{i}_{j}": psi[i - 1] - psi[j - 1] for i in range(1, 5) for j in range(1, 5)}
    u = _unit(fmus["KuramotoCPG"], gait=0, **deltas, **PHI0_D13_22)
    try:
        d, _, _ = _delta13_after(u, 1.5)
    finally:
        u.terminate()
    assert abs(d - 1.0) < 1e-3


def test_kuramoto_rejects_a_bad_gait_naming_it(fmus):
    u = FmuUnit(fmus["KuramotoCPG"], "controller")
    u.set_parameters({"gait": 7})
    with pytest.raises(Exception, match="gait = 7"):
        u.initialize(H)
    u.terminate()


@pytest.mark.parametrize("name", ["PhaseResetCPG", "KuramotoCPG"])
def test_touchdown_switches_to_stance_but_only_phase_reset_cpg_resets(fmus, name):
    """Limb 1 starts in swing at phase 0.1 rad; contact at 0.1 s (phase ~0.73 rad, past the arm point
    0.5*phi_AEP) lands it. PhaseResetCPG jumps to phi_AEP = pi/2; KuramotoCPG's phase runs on."""
    u = _unit(fmus[name], phi0_1=0.1, phi0_2=0.1 + math.pi, phi0_3=0.1 + math.pi / 2,
              phi0_4=0.1 + 1.5 * math.pi, K_all=0.0) if name == "KuramotoCPG" else \
        _unit(fmus[name], phi0_1=0.1, phi0_2=0.1 + math.pi, phi0_3=0.1 + math.pi / 2, phi0_4=0.1 + 1.5 * math.pi,
              K_1_2=0.0, K_2_1=0.0, K_3_4=0.0, K_4_3=0.0)
    try:
        gp, ph = u.make_getter(["phase_1"])
        gl, land = u.make_getter(["landings_1"])
        gs, st = u.make_getter(["stance_1"])
        sc, c = u.make_setter(["contact_1"])
        for _ in range(1000):
            u.step()
        gp()
        before = float(ph[0])
        c[0] = 1
        sc()
        u.step()
        gp(), gl(), gs()
    finally:
        u.terminate()
    omega = TWO_PI / 0.4
    assert land[0] == 1 and st[0] == 1
    if name == "PhaseResetCPG":
        assert ph[0] == pytest.approx(math.pi / 2, abs=1e-12)
    else:
        assert ph[0] == pytest.approx(before + omega * H, abs=1e-9)


# ---------------- PyOpenLoopGait (pythonfmu) ----------------

def test_python_controller_steps_in_fmpy_in_process(fmus):
    res = fmpy.simulate_fmu(str(fmus["PyOpenLoopGait"]), stop_time=0.02, step_size=H, output_interval=H,
                            output=["phase_1", "phase_3", "theta_ref_1_1"])
    assert len(res) == 201
    omega = TWO_PI / 0.4
    assert np.allclose(np.diff(res["phase_1"]), omega * H, atol=1e-9)
    assert np.all(np.isfinite(res["theta_ref_1_1"]))


def test_python_controller_through_fmu_unit(fmus):
    u = _unit(fmus["PyOpenLoopGait"], T_st=0.2, phi0_1=1.0)
    try:
        g, ph = u.make_getter(["phase_1"])
        gt, th = u.make_getter(["theta_ref_1_1", "theta_ref_1_2"])
        for _ in range(5000):
            u.step()
        g(), gt()
    finally:
        u.terminate()
    assert ph[0] == pytest.approx((1.0 + TWO_PI / 0.3 * 0.5) % TWO_PI, abs=1e-8)
    assert np.all(np.abs(th) < math.pi)


def test_python_controller_bad_parameter_fails_the_first_step(fmus):
    u = FmuUnit(fmus["PyOpenLoopGait"], "controller", logging_on=True)
    u.set_parameters({"T_st": -1.0})
    u.initialize(H)
    with pytest.raises(Exception, match="T_st = -1.0 must be > 0"):
        u.step()
    u.terminate()


def test_kuramoto_source_fmu_rebuilds_with_strict_flags_and_no_reset(fmus, tmp_path):
    """The FMU's sources/ carry the structural flags (config.h), so a rebuild is the same controller."""
    import ctypes
    with zipfile.ZipFile(fmus["KuramotoCPG"]) as zf:
        zf.extractall(tmp_path)
        names = zf.namelist()
    assert not any(n.startswith("binaries/") and "PhaseResetCPG" in n for n in names)
    cfg = (tmp_path / "sources" / "config.h").read_text()
    assert "m->par.reset_enabled = 0; m->par.all_pairs = 1;" in cfg  # FW_STRUCTURE: no reset, all pairs
    src = tmp_path / "sources"
    out = tmp_path / "rebuilt.so"
    subprocess.run(["gcc", "-std=c99", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden",
                    f"-I{src}", str(src / "fmi2_framework.c"), str(src / "model.c"), "-o", str(out), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(out))
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"


def test_contract_doc_lists_every_contract_variable():
    from pathlib import Path
    doc = (Path(__file__).resolve().parent.parent / "docs" / "controller-contract.md").read_text()
    for spec in QUADRUPED_CONTROLLER.variables:
        stem = re.sub(r"_\d(_\d)?$", "", spec.name)  # phase_3 -> phase, theta_ref_4_2 -> theta_ref
        row = next((line for line in doc.splitlines() if line.startswith(f"| `{stem}")), None)
        assert row is not None, spec.name
        assert f"| {spec.type} | {spec.causality} |" in row and f"| {spec.level} |" in row, (spec.name, row)
