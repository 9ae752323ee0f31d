"""FMI 2.0 behaviour of PhaseResetCPG.fmu: build, validation, fmpy simulate, state machine, bad parameters."""
import ctypes
import math
import os
import pathlib
import re
import subprocess
import zipfile
import xml.etree.ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from controllers import variables as V
from controllers.build import build_fmu, fmu_is_stale
from fmu_driver import CPGFmu
from controllers.twin import PhaseResetCPGTwin

H = 1e-4


@pytest.fixture
def cpg(cpg_fmu):
    c = CPGFmu(cpg_fmu, H)
    yield c
    c.close()


def test_fmpy_validate_reports_no_problems(cpg_fmu):
    assert validate_fmu(str(cpg_fmu)) == []


def test_model_description_and_header_come_from_one_definition(cpg_fmu):
    with zipfile.ZipFile(cpg_fmu) as zf:
        names = set(zf.namelist())
        md = ET.fromstring(zf.read("modelDescription.xml"))
        header = zf.read("sources/config.h").decode()
    assert "binaries/linux64/PhaseResetCPG.so" in names
    listed = {f.get("name") for f in md.iter("File")}
    assert listed == {"fmi2_framework.c", "model.c"} and {f"sources/{f}" for f in listed} <= names
    vr_xml = {sv.get("name"): int(sv.get("valueReference")) for sv in md.iter("ScalarVariable")}
    vr_h = {m[0]: int(m[1]) for m in re.findall(r"#define VR_(\w+) (\d+)", header)}
    assert vr_xml == vr_h == V.VALUE_REFERENCE
    assert md.get("guid") in header
    for sv in md.iter("ScalarVariable"):
        assert sv.get("description")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in V.UNITS
    required = {f"contact_{i}" for i in range(1, 5)} | {f"phase_{i}" for i in range(1, 5)} | {
        f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)}
    assert required <= set(vr_xml)


def test_sources_rebuild_as_a_source_fmu(cpg_fmu, tmp_path):
    with zipfile.ZipFile(cpg_fmu) as zf:
        zf.extractall(tmp_path)
    src = tmp_path / "sources"
    out = tmp_path / "rebuilt.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden",
                    f"-I{src}", str(src / "fmi2_framework.c"), str(src / "model.c"), "-o", str(out), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(out))
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"
    syms = subprocess.run(["nm", "-D", "--defined-only", str(out)], capture_output=True, text=True).stdout
    exported = set(re.findall(r" T (\w+)", syms))
    assert {"fmi2DoStep", "fmi2Instantiate", "fmi2SetReal"} <= exported
    assert not any(s.startswith("cpg_") for s in exported)  # model internals stay hidden


def test_build_and_staleness_is_detected(tmp_path):
    # (the build's speed is measured in bench/bench_cpg.py, not asserted here)
    fmu = build_fmu(tmp_path, "PhaseResetCPG")
    assert fmu == tmp_path / "PhaseResetCPG.fmu" and fmu.is_file()
    assert not fmu_is_stale(fmu)
    mtime = fmu.stat().st_mtime
    assert build_fmu(tmp_path, skip_if_fresh=True).stat().st_mtime == mtime  # skipped
    os.utime(fmu, (0, 0))
    assert fmu_is_stale(fmu)
    assert fmu_is_stale(tmp_path / "missing.fmu")


def test_fmpy_simulate_runs_it_and_matches_the_twin(cpg_fmu):
    res = fmpy.simulate_fmu(str(cpg_fmu), stop_time=0.5, output_interval=H)
    assert len(res) == 5001
    phases = np.c_[[res[f"phase_{i}"] for i in range(1, 5)]].T
    assert np.all((phases >= 0) & (phases < 2 * np.pi))
    tw = PhaseResetCPGTwin(H)
    for _ in range(5000):
        tw.step([False] * 4)
    assert np.max(np.abs(phases[-1] - tw.phase)) < 1e-12


def test_dostep_before_initialization_is_an_error(cpg):
    with pytest.raises(FMICallException):
        cpg.fmu.doStep(0.0, H)
    assert any("fmi2DoStep" in m and "instantiated" in m for m in cpg.messages())
    cpg.init()  # still usable afterwards
    cpg.step([False] * 4)


def test_set_fixed_parameter_after_init_is_rejected(cpg):
    cpg.init()
    with pytest.raises(FMICallException):
        cpg.set(l1=0.09)
    assert cpg.get("l1") == 0.08
    assert any("l1" in m and "fixed" in m for m in cpg.messages())
    with pytest.raises(FMICallException):
        cpg.set(knee_dir_hind=1)
    with pytest.raises(FMICallException):
        cpg.fmu.setReal([cpg.vr["phase_1"]], [1.0])  # outputs are not settable
    cpg.step([False] * 4)


def test_calls_after_terminate_are_errors(cpg):
    cpg.init()
    cpg.step([False] * 4)
    cpg.fmu.terminate()
    with pytest.raises(FMICallException):
        cpg.fmu.doStep(H, H)
    with pytest.raises(FMICallException):
        cpg.set(T_st=0.4)
    with pytest.raises(FMICallException):
        cpg.fmu.terminate()
    assert cpg.get("phase_1") >= 0  # getters stay allowed
    cpg.fmu.reset()
    cpg.init()  # a reset instance starts over
    assert cpg.get("landings_1") == 0


def test_wrong_communication_point_is_an_error(cpg):
    cpg.init()
    cpg.step([False] * 4)
    with pytest.raises(FMICallException):
        cpg.fmu.doStep(5 * H, H)
    with pytest.raises(FMICallException):
        cpg.fmu.doStep(H, -H)


@pytest.mark.parametrize("name,value", [("T_st", 0.0), ("T_sw", -0.1), ("D", 0.3), ("hip_height", 0.2),
                                        ("swing_height", 0.2), ("phi0_2", 7.0), ("K_1_3", -1.0),
                                        ("knee_dir_fore", 0)])
def test_bad_parameter_at_exit_initialization_names_it(cpg, name, value):
    with pytest.raises(FMICallException):
        cpg.init(**{name: value})
    errors = [m for s, _, m in cpg.log if s >= 3]
    assert errors and name in errors[-1]


def test_bad_tunable_between_steps_is_rejected_and_keeps_the_old_value(cpg):
    cpg.init()
    for _ in range(10):
        cpg.step([False] * 4)
    for name, bad in [("T_st", -0.3), ("D", 0.5), ("swing_height", 0.15)]:
        old = cpg.get(name)
        with pytest.raises(FMICallException):
            cpg.set(**{name: bad})
        assert cpg.get(name) == old
        assert name in cpg.messages()[-1]
    cpg.set(T_st=0.35)  # a good value is accepted, and the run goes on
    assert cpg.get("T_st") == 0.35
    cpg.step([False] * 4)


def test_null_instance_and_bad_instantiate_do_not_crash(cpg_fmu, tmp_path):
    with zipfile.ZipFile(cpg_fmu) as zf:
        zf.extractall(tmp_path)
    lib = ctypes.CDLL(str(tmp_path / "binaries" / "linux64" / "PhaseResetCPG.so"))
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.fmi2ExitInitializationMode.argtypes = [ctypes.c_void_p]
    lib.fmi2Terminate.argtypes = [ctypes.c_void_p]
    lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    assert lib.fmi2DoStep(None, 0.0, H, 1) == 3
    assert lib.fmi2ExitInitializationMode(None) == 3
    assert lib.fmi2Terminate(None) == 3
    lib.fmi2FreeInstance(None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                    ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    assert lib.fmi2Instantiate(b"x", 1, b"{wrong-guid}", b"", None, 0, 0) is None
    assert lib.fmi2Instantiate(b"x", 0, V.instantiation_token().encode(), b"", None, 0, 0) is None  # ME


def test_fmu_state_roundtrip(cpg):
    cpg.init()
    for _ in range(500):
        cpg.step([False] * 4)
    state = cpg.fmu.getFMUstate()
    ser = cpg.fmu.serializeFMUstate(state)
    n0, p0 = cpg.n, cpg.phase.copy()
    for _ in range(500):
        cpg.step([False] * 4)
    p1 = cpg.phase.copy()
    cpg.fmu.setFMUstate(cpg.fmu.deSerializeFMUstate(ser))
    assert np.array_equal(cpg.phase, p0)
    cpg.n = n0
    for _ in range(500):
        cpg.step([False] * 4)
    assert np.array_equal(cpg.phase, p1)
    cpg.fmu.freeFMUstate(state)


def test_landing_events_are_logged_with_debug_logging(cpg):
    cpg.fmu.setDebugLogging(True, ["logEvents"])
    cpg.init(phi0_1=2 * math.pi - 0.02, phi0_2=math.pi - 0.02, phi0_3=1.0, phi0_4=1.0 + math.pi)
    for n in range(800):
        cpg.step([n > 700, False, False, False])
    assert cpg.get("landings_1") == 1
    assert [m for s, cat, m in cpg.log if cat == "logEvents" and "limb 1 landed" in m]


def test_debug_logging_honours_the_categories_asked_for(cpg):
    """Enabling only the status categories (as cosim's FmuUnit does) logs no per-landing events."""
    cpg.fmu.setDebugLogging(True, ["logStatusError", "logStatusWarning"])
    cpg.init(phi0_1=2 * math.pi - 0.02, phi0_2=math.pi - 0.02, phi0_3=1.0, phi0_4=1.0 + math.pi)
    for n in range(800):
        cpg.step([n > 700, False, False, False])
    assert cpg.get("landings_1") == 1
    assert not [m for s, cat, m in cpg.log if cat == "logEvents"]
