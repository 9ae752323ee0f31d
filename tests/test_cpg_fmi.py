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
    assert state_of(cpg) == "error"
    cpg.fmu.reset()  # the way out of the error state: a reset instance starts over
    cpg.init()
    cpg.step([False] * 4)


def test_set_fixed_parameter_after_init_is_rejected(cpg):
    cpg.init()
    ready = cpg.fmu.getFMUstate()
    for name, value in (("l1", 0.09), ("knee_dir_hind", 1)):
        with pytest.raises(FMICallException):
            cpg.set(**{name: value})
        assert any(name in m and "fixed" in m for m in cpg.messages())
        assert state_of(cpg) == "error"
        cpg.fmu.setFMUstate(ready)  # back to the state saved before the error
    assert cpg.get("l1") == 0.08
    with pytest.raises(FMICallException):
        cpg.fmu.setReal([cpg.vr["phase_1"]], [1.0])  # outputs are not settable
    assert any("phase_1" in m and "output" in m for m in cpg.messages())
    cpg.fmu.setFMUstate(ready)
    cpg.step([False] * 4)
    cpg.fmu.freeFMUstate(ready)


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
    ready = cpg.fmu.getFMUstate()
    for name, bad in [("T_st", -0.3), ("D", 0.5), ("swing_height", 0.15)]:
        old = cpg.get(name)
        with pytest.raises(FMICallException):
            cpg.set(**{name: bad})
        assert cpg.get(name) == old  # readable in the error state, and unchanged
        assert name in cpg.messages()[-1]
        assert state_of(cpg) == "error"
        with pytest.raises(FMICallException):  # an instance in error does not step ...
            cpg.step([False] * 4)
        cpg.fmu.setFMUstate(ready)  # ... until it is set back to a state saved before the error
    cpg.fmu.freeFMUstate(ready)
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


# ---- the state machine (FMI 2.0, section 4.2.4): one mask per function, every error to the error state

STATES = ("instantiated", "initializationMode", "stepComplete", "terminated", "error")
ALL = set(STATES)
#: where each function may be called, by FMI 2.0's table of the Co-Simulation calling sequence (written out
#: here, not read from the C): after an error only the getters, the FMU-state calls, reset and logging
ALLOWED = {
    "fmi2SetDebugLogging": ALL, "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"}, "fmi2ExitInitializationMode": {"initializationMode"},
    "fmi2Terminate": {"stepComplete"}, "fmi2Reset": ALL,
    **{f"fmi2Get{t}": {"initializationMode", "stepComplete", "terminated", "error"}
       for t in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{t}": {"instantiated", "initializationMode", "stepComplete"}
       for t in ("Real", "Integer", "Boolean", "String")},
    "fmi2GetFMUstate": ALL - {"error"}, "fmi2SetFMUstate": ALL, "fmi2FreeFMUstate": ALL,
    "fmi2SerializeFMUstate": ALL, "fmi2DeSerializeFMUstate": ALL,
    "fmi2DoStep": {"stepComplete"},
    **{f"fmi2Get{t}Status": {"stepComplete", "terminated"} for t in ("", "Real", "Integer", "Boolean", "String")},
    # not provided by this FMU (modelDescription.xml's capability flags): an error wherever called
    "fmi2CancelStep": set(), "fmi2GetDirectionalDerivative": set(), "fmi2SetRealInputDerivatives": set(),
    "fmi2GetRealOutputDerivatives": set(),
}
#: the state an allowed call leaves (others keep the state they were called in)
AFTER = {"fmi2EnterInitializationMode": "initializationMode", "fmi2ExitInitializationMode": "stepComplete",
         "fmi2Terminate": "terminated", "fmi2Reset": "instantiated",
         "fmi2SetFMUstate": "instantiated"}  # the state it sets was saved right after instantiation
#: the status of an allowed call: fmi2Discard for the status a synchronous doStep does not have
DISCARD = {"fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetStringStatus"}


def status(call) -> int:
    """The fmi2Status of a call through fmpy (which raises for anything worse than fmi2Warning)."""
    try:
        call()
    except FMICallException as e:
        return e.status
    return 0


def state_of(c: CPGFmu) -> str:
    """The instance's state, found with FMI calls only: fmi2GetFMUstate is refused in the error state alone;
    of the others, fmi2SetupExperiment is allowed in instantiated alone, fmi2Terminate in stepComplete alone,
    and a setter (of nothing) in initializationMode but not in terminated. The saved state undoes each probe."""
    try:
        saved = c.fmu.getFMUstate()
    except FMICallException:
        return "error"
    try:
        for name, probe in (("instantiated", lambda: c.fmu.setupExperiment(startTime=0.0)),
                            ("stepComplete", c.fmu.terminate),
                            ("initializationMode", lambda: c.fmu.setBoolean([], []))):
            ok = status(probe) == 0
            c.fmu.setFMUstate(saved)
            if ok:
                return name
        return "terminated"
    finally:
        c.fmu.freeFMUstate(saved)


def instance_in(cpg_fmu, state: str) -> CPGFmu:
    """A fresh instance brought to ``state`` by the ordinary calls (the error: a step from the wrong time);
    ``c.saved`` is a state saved right after instantiation."""
    c = CPGFmu(cpg_fmu, H)
    c.saved = c.fmu.getFMUstate()
    if state != "instantiated":
        c.fmu.setupExperiment(startTime=0.0)
        c.fmu.enterInitializationMode()
    if state in ("stepComplete", "terminated", "error"):
        c.fmu.exitInitializationMode()
    if state == "terminated":
        c.fmu.terminate()
    if state == "error":
        assert status(lambda: c.fmu.doStep(5 * H, H)) == 3
    return c


def call_of(c: CPGFmu, function: str):
    """``function`` called with arguments that are valid wherever it is allowed."""
    f, vr = c.fmu, c.vr
    calls = {
        "fmi2SetDebugLogging": lambda: f.setDebugLogging(True, ["logStatusError"]),
        "fmi2SetupExperiment": lambda: f.setupExperiment(startTime=0.0),
        "fmi2EnterInitializationMode": f.enterInitializationMode,
        "fmi2ExitInitializationMode": f.exitInitializationMode,
        "fmi2Terminate": f.terminate, "fmi2Reset": f.reset,
        "fmi2GetReal": lambda: f.getReal([vr["phase_1"]]), "fmi2GetInteger": lambda: f.getInteger([vr["landings_1"]]),
        "fmi2GetBoolean": lambda: f.getBoolean([vr["contact_1"]]), "fmi2GetString": lambda: f.getString([]),
        "fmi2SetReal": lambda: f.setReal([vr["T_st"]], [0.3]), "fmi2SetInteger": lambda: f.setInteger([], []),
        "fmi2SetBoolean": lambda: f.setBoolean([vr["contact_1"]], [False]), "fmi2SetString": lambda: f.setString([], []),
        "fmi2GetFMUstate": lambda: f.freeFMUstate(f.getFMUstate()),
        "fmi2SetFMUstate": lambda: f.setFMUstate(c.saved), "fmi2FreeFMUstate": lambda: f.freeFMUstate(c.saved),
        "fmi2SerializeFMUstate": lambda: f.serializeFMUstate(c.saved),
        "fmi2DeSerializeFMUstate": lambda: c.fmu.freeFMUstate(f.deSerializeFMUstate(c.serialized)),
        "fmi2DoStep": lambda: f.doStep(0.0, H),
        "fmi2GetStatus": lambda: f.getStatus(0), "fmi2GetRealStatus": lambda: f.getRealStatus(2),
        "fmi2GetIntegerStatus": lambda: f.getIntegerStatus(0), "fmi2GetBooleanStatus": lambda: f.getBooleanStatus(3),
        "fmi2GetStringStatus": lambda: f.getStringStatus(0),
        "fmi2CancelStep": f.cancelStep,
        "fmi2GetDirectionalDerivative": lambda: f.getDirectionalDerivative([vr["phase_1"]], [vr["T_st"]], [1.0]),
        "fmi2SetRealInputDerivatives": lambda: f.setRealInputDerivatives([vr["T_st"]], [1], [0.0]),
        "fmi2GetRealOutputDerivatives": lambda: f.getRealOutputDerivatives([vr["phase_1"]], [1]),
    }
    return calls[function]


def test_the_state_probe_follows_the_lifecycle(cpg):
    assert state_of(cpg) == "instantiated"
    cpg.fmu.setupExperiment(startTime=0.0)
    cpg.fmu.enterInitializationMode()
    assert state_of(cpg) == "initializationMode"
    cpg.fmu.exitInitializationMode()
    assert state_of(cpg) == "stepComplete"
    cpg.step([False] * 4)
    assert state_of(cpg) == "stepComplete"
    cpg.step([False] * 4)  # the probe undid its own calls: the run goes on at t = 2 h
    cpg.fmu.terminate()
    assert state_of(cpg) == "terminated"
    cpg.fmu.reset()
    assert state_of(cpg) == "instantiated"


@pytest.mark.parametrize("function", sorted(ALLOWED))
def test_each_function_is_allowed_where_fmi_allows_it_and_an_error_anywhere_else(cpg_fmu, function):
    """In each state: an allowed call succeeds and leaves the state FMI 2.0 says; any other call returns
    fmi2Error, logs why, and leaves the instance in the error state."""
    wrong = []
    serialized = instance_serialized(cpg_fmu)
    for state in STATES:
        c = instance_in(cpg_fmu, state)
        c.serialized = serialized
        try:
            n_log = len(c.log)
            got = status(call_of(c, function))
            if state in ALLOWED[function]:
                want_status, want_state = (2 if function in DISCARD else 0), AFTER.get(function, state)
            else:
                want_status, want_state = 3, "error"
            after = state_of(c)
            logged = [m for st, _, m in c.log[n_log:] if st == 3]
            if (got, after) != (want_status, want_state) or (want_status == 3 and not logged):
                wrong.append(f"{state}: status {got}, then {after} (want {want_status}, {want_state}); log {logged}")
        finally:
            if function != "fmi2FreeFMUstate":
                c.fmu.freeFMUstate(c.saved)
            c.close()
    assert not wrong, f"{function}: " + "; ".join(wrong)


def instance_serialized(cpg_fmu) -> bytes:
    """A serialized state of this FMU, from an instance of its own (for calls made in the error state)."""
    other = CPGFmu(cpg_fmu, H)
    try:
        return other.fmu.serializeFMUstate(other.fmu.getFMUstate())
    finally:
        other.close()


@pytest.mark.parametrize("error", ["exit-init", "tunable", "fixed", "output", "unknown-vr", "null", "time",
                                   "category"])
def test_every_error_ends_in_the_error_state_and_a_saved_state_resumes_the_run(cpg, error):
    """Whatever the error (the model's parameter check, a bad argument, a call from the wrong time), the
    instance is in the error state: it does not step, its values stay readable; fmi2SetFMUstate with a state
    saved before the error resumes the run exactly, and fmi2Reset starts it over."""
    import ctypes
    if error == "exit-init":
        cpg.fmu.setupExperiment(startTime=0.0)
        cpg.fmu.enterInitializationMode()
        cpg.set(T_st=-1.0)
        saved = cpg.fmu.getFMUstate()
        assert status(cpg.fmu.exitInitializationMode) == 3
    else:
        cpg.init()
        for _ in range(300):
            cpg.step([False] * 4)
        saved = cpg.fmu.getFMUstate()
        vr = cpg.vr
        bad = {"tunable": lambda: cpg.set(T_st=-0.3), "fixed": lambda: cpg.set(l1=0.09),
               "output": lambda: cpg.fmu.setReal([vr["phase_1"]], [1.0]),
               "unknown-vr": lambda: cpg.fmu.getReal([10_000]),
               "null": lambda: cpg.fmu.fmi2GetReal(cpg.fmu.component, None, 1, None),
               "time": lambda: cpg.fmu.doStep(0.0, H),
               "category": lambda: cpg.fmu.setDebugLogging(True, ["logEverything"])}[error]
        assert status(bad) == 3
    assert state_of(cpg) == "error"
    assert any(st == 3 for st, _, _ in cpg.log)
    assert cpg.get("T_sw") == 0.1 and math.isfinite(cpg.get("phase_1"))   # readable for diagnosis
    assert status(lambda: cpg.fmu.doStep(cpg.n * H, H)) == 3              # no step in the error state
    assert status(lambda: cpg.set(T_st=0.3)) == 3 and status(cpg.fmu.terminate) == 3
    cpg.fmu.setFMUstate(saved)
    cpg.fmu.freeFMUstate(saved)
    if error == "exit-init":
        assert state_of(cpg) == "initializationMode"
        cpg.set(T_st=0.3)
        cpg.fmu.exitInitializationMode()
    assert state_of(cpg) == "stepComplete"
    resumed = []
    for _ in range(200):
        cpg.step([False] * 4)
        resumed.append(cpg.phase)
    # reset: the same steps as a run that never erred give the same bits
    cpg.fmu.reset()
    assert state_of(cpg) == "instantiated"
    cpg.n = 0
    cpg.init(**({"T_st": 0.3} if error == "exit-init" else {}))
    for _ in range(300 if error != "exit-init" else 0):
        cpg.step([False] * 4)
    again = []
    for _ in range(200):
        cpg.step([False] * 4)
        again.append(cpg.phase)
    assert np.array_equal(np.array(resumed), np.array(again))
