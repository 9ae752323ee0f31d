"""The body FMU in a host that is not Python: a plain C importer (tests/c_host/fmi2_cs_host.c, compiled
here with gcc) loads QuadrupedBody.fmu's linux64 binary, the shim of quadruped/pythonfmu_shim.py, which
starts the Python recorded at build time (or QUADRUPED_BODY_PYTHON) inside the C process.

Checked: 1000 standing steps with parameters set and a 1500-step open loop give outputs equal, bit for
bit, to the in-process BodyUnit; a second instance on another thread of the same process gives the same
bits; the process exits cleanly with the FMU still loaded; every failing instantiation (no resources, no
such interpreter, an interpreter without exudyn, another Python version) returns NULL with a message and
the NULL instance is refused, not crashed on; the archive is byte-reproducible; Ecos (a C++ importer,
ecospy's command-line tool) runs it too.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest

from body_exudyn.unit import BodyUnit
from cosim.unit import Causality, VarType
from quadruped.body_fmu import PYTHON_ENV_VAR
from quadruped.cli import main as cosim_main
from quadruped.pythonfmu_shim import interpreter

ROOT = Path(__file__).resolve().parent.parent
HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi2_cs_host.c"
FMI_HEADERS = ROOT / "controllers" / "src"
H = 1e-4
INPUTS = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
#: parameters set through fmi2SetReal before initialisation (not the defaults, so that setting them matters)
PARAMETERS = {"f": 2.6, "kappa_leg": 11.0, "sigma_leg": 0.12, "K_TL_z": 35000.0}
#: what a plain host's process must not inherit from this test process
PYTHON_ENV = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "LD_PRELOAD", PYTHON_ENV_VAR)


@pytest.fixture(scope="module")
def body_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bodyfmu_c")
    assert cosim_main(["fmu", "build", "--name", "QuadrupedBody", "--out", str(out)]) == 0
    return out / "QuadrupedBody.fmu"


@pytest.fixture(scope="module")
def extracted(body_fmu, tmp_path_factory) -> Path:
    """The FMU unpacked once (the first instantiation compiles the numba kernels into its resources)."""
    d = tmp_path_factory.mktemp("bodyfmu_c_x")
    zipfile.ZipFile(body_fmu).extractall(d)
    return d


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_cs_host"
    cmd = [os.environ.get("CC", "gcc"), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", f"-I{FMI_HEADERS}",
           "-o", str(exe), str(HOST_SOURCE), "-ldl", "-lpthread"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return exe


@pytest.fixture(scope="module")
def refs(extracted) -> dict[str, int]:
    from fmpy import read_model_description
    return {v.name: v.valueReference for v in read_model_description(str(extracted)).modelVariables}


def guid(fmu_dir: Path) -> str:
    from fmpy import read_model_description
    return read_model_description(str(fmu_dir)).guid


def plain_env(**extra: str) -> dict[str, str]:
    """The environment of a host that has nothing to do with Python."""
    env = {k: v for k, v in os.environ.items() if k not in PYTHON_ENV}
    env.update(extra)
    return env


def outputs_of(unit: BodyUnit) -> tuple[list[str], list[str], list[str]]:
    v = unit.variables.values()
    reals = [x.name for x in v if x.causality is Causality.OUTPUT and x.type is VarType.REAL]
    bools = [x.name for x in v if x.causality is Causality.OUTPUT and x.type is VarType.BOOLEAN]
    calculated = [x.name for x in v if x.causality is Causality.CALCULATED_PARAMETER]
    return reals, bools, calculated


def run_host(host: Path, fmu_dir: Path, refs: dict[str, int], tmp: Path, targets: np.ndarray,
             parameters: dict[str, float], *flags: str, env: dict[str, str] | None = None,
             resources: str | None = None) -> tuple[subprocess.CompletedProcess, list[np.ndarray]]:
    """The C host on one plan: parameters, the inputs of each step, every output (and the calculated
    parameters) read after each step. Returns the process and one (steps x variables) array per session."""
    reals, bools, calculated = outputs_of(BodyUnit("body"))
    read = reals + calculated
    plan = [f"real {refs[k]} {v!r}" for k, v in parameters.items()]
    plan += [f"inputs {len(INPUTS)} " + " ".join(str(refs[k]) for k in INPUTS),
             f"reals {len(read)} " + " ".join(str(refs[k]) for k in read),
             f"booleans {len(bools)} " + " ".join(str(refs[k]) for k in bools),
             f"steps {len(targets)} {H!r}"]
    (tmp / "plan.txt").write_text("\n".join(plan) + "\n")
    (tmp / "inputs.bin").write_bytes(np.ascontiguousarray(targets, dtype=np.float64).tobytes())
    out = tmp / "outputs.bin"
    for f in (out, Path(f"{out}.2")):
        f.unlink(missing_ok=True)
    res = subprocess.run([str(host), str(fmu_dir / "binaries" / "linux64" / "QuadrupedBody.so"), guid(fmu_dir),
                          resources or (fmu_dir / "resources").as_uri(), str(tmp / "plan.txt"),
                          str(tmp / "inputs.bin"), str(out), *flags],
                         capture_output=True, text=True, env=plain_env() if env is None else env, timeout=900)
    width = len(read) + len(bools)
    rows = [np.frombuffer(f.read_bytes(), dtype=np.float64).reshape(-1, width)
            for f in (out, Path(f"{out}.2")) if f.is_file()]
    return res, rows


def in_process(targets: np.ndarray, parameters: dict[str, float]) -> np.ndarray:
    """The same steps through the in-process unit, read the way the FMU's slave reads them."""
    u = BodyUnit("body")
    reals, bools, calculated = outputs_of(u)
    if parameters:
        u.set_parameters(parameters)
    u.initialize(H)
    setter, buf = u.make_setter(INPUTS)
    get_reals, out_r = u.make_getter(reals)
    get_bools, out_b = u.make_getter(bools)
    calc = np.array([u.get(n) for n in calculated])
    rows = []
    for k in range(len(targets)):
        buf[:] = targets[k]
        setter()
        u.step()
        get_reals()
        get_bools()
        rows.append(np.r_[out_r, calc, out_b.astype(bool).astype(np.float64)])
    return np.array(rows)


def standing_targets(n: int) -> np.ndarray:
    u = BodyUnit("body")
    return np.tile([u.variables[k].start for k in INPUTS], (n, 1))


def assert_bit_identical(got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape
    if got.tobytes() != want.tobytes():
        bad = np.argwhere(~((got == want) | (np.isnan(got) & np.isnan(want))))
        k, j = bad[0]
        pytest.fail(f"{len(bad)} values differ; first at step {k}, column {j}: {got[k, j]!r} != {want[k, j]!r}")


def column(name: str) -> int:
    reals, bools, calculated = outputs_of(BodyUnit("body"))
    return (reals + calculated + bools).index(name)


def test_standing_with_parameters_equals_the_in_process_unit_bit_for_bit(host, extracted, refs, tmp_path):
    n = 1000
    targets = standing_targets(n)
    res, rows = run_host(host, extracted, refs, tmp_path, targets, PARAMETERS, "--logging-on")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"STEPS {n}" in res.stdout and "UNLOADED" in res.stdout
    # the Python it used is the one recorded at build time: this process's interpreter
    assert f"LOG OK logAll [body]: Python: {interpreter()} (Python {sys.version.split()[0]}" in res.stdout
    (got,) = rows
    assert_bit_identical(got, in_process(targets, PARAMETERS))
    x3 = got[:, column("x_3")]
    assert abs(x3[-1] - 0.14) < 0.002 and x3.min() > 0.13  # it stands on its legs
    assert all(got[:, column(f"contact_{i}")].all() for i in range(1, 5))
    default = BodyUnit("body")
    default.initialize(H)
    # f = 2.6 Hz reached the FMU: kappa_w = kappa0 (2 pi f)^2 (Eq. 8) is not the default's
    assert got[0, column("kappa_w")] == pytest.approx(default.get("kappa_w") * (2.6 / 3.0) ** 2, rel=1e-12)


def test_open_loop_twice_on_two_threads_then_exit_loaded_equals_the_unit(host, extracted, refs, tmp_path):
    """Limb 1 swings (a 2 Hz hip sine, the knee lifting the foot); a second instance on a new thread of the
    same process gets the same bits; the host exits without dlclose() and the process ends cleanly; the
    resource location is a file URI with an escaped space."""
    n = 1500
    t = np.arange(n) * H
    targets = standing_targets(n)
    targets[:, 0] += 0.3 * np.sin(2 * math.pi * 2.0 * t)
    targets[:, 1] -= 0.4 * np.clip(np.sin(2 * math.pi * 2.0 * t), 0, None)
    spaced = tmp_path / "an fmu"  # the resource URI then carries %20, which the shim decodes
    spaced.symlink_to(extracted, target_is_directory=True)
    res, rows = run_host(host, extracted, refs, tmp_path, targets, {}, "--second-thread", "--no-dlclose",
                         resources=(spaced / "resources").as_uri())
    assert "%20" in (spaced / "resources").as_uri()
    assert res.returncode == 0, res.stdout + res.stderr
    assert "SECOND-THREAD rc=0" in res.stdout and "UNLOADED" not in res.stdout
    assert res.stderr == ""  # no "free(): corrupted ..." from the exit
    want = in_process(targets, {})
    assert len(rows) == 2
    for got in rows:
        assert_bit_identical(got, want)
    swing = rows[0][:, column("theta_1_1")] - targets[0, 0]
    assert swing.max() > 0.2 and not rows[0][:, column("contact_1")].all()  # the hip swung, the foot lifted


def bare_python(tmp: Path) -> Path:
    """A real Python of the same version without exudyn, numba or numpy: a venv with nothing installed."""
    venv.create(tmp / "bare", with_pip=False)
    return tmp / "bare" / "bin" / "python"


def other_minor_python() -> str | None:
    """A working Python 3 of another minor version on this machine, if any (beside this one's base, as
    pyenv installs them, or on PATH)."""
    mine = f"python3.{sys.version_info.minor}"
    found = [str(p) for p in sorted(Path(sys.base_prefix).parent.glob("3.*/bin/python3.*"))
             if re.fullmatch(r"python3\.\d+", p.name) and p.name != mine]
    found += [w for m in range(6, 15) if f"python3.{m}" != mine and (w := shutil.which(f"python3.{m}"))]
    for exe in found:
        probe = subprocess.run([exe, "-c", "import sys; print(sys.version_info[1])"], capture_output=True,
                               text=True)
        if probe.returncode == 0 and probe.stdout.strip() != str(sys.version_info.minor):
            return exe
    return None


@pytest.mark.parametrize("case", ["no_folder", "not_this_fmus_resources", "no_interpreter", "no_exudyn",
                                  "other_version"])
def test_a_failing_instantiation_returns_null_with_a_message(case, host, extracted, refs, tmp_path):
    env, resources = plain_env(), None
    if case == "no_folder":
        resources, expect = (tmp_path / "missing").as_uri(), "is not a folder"
    elif case == "not_this_fmus_resources":
        (tmp_path / "empty").mkdir()
        resources, expect = (tmp_path / "empty").as_uri(), "slavemodule.txt is missing or empty"
    elif case == "no_interpreter":
        env = plain_env(**{PYTHON_ENV_VAR: str(tmp_path / "nopython")})
        expect = f"(from {PYTHON_ENV_VAR}) is not an executable file"
    elif case == "no_exudyn":
        exe = bare_python(tmp_path)
        env = plain_env(**{PYTHON_ENV_VAR: str(exe)})
        expect = f"fmi2Instantiate failed in Python {exe} (Python {sys.version.split()[0]}"
    else:
        other = other_minor_python()
        if other is None:
            pytest.skip("no Python of another minor version on this machine")
        env = plain_env(**{PYTHON_ENV_VAR: other})
        expect = f"this FMU's binary embeds Python {sys.version_info.major}.{sys.version_info.minor}"
    res, rows = run_host(host, extracted, refs, tmp_path, standing_targets(10), {}, env=env, resources=resources)
    assert res.returncode == 4, res.stdout + res.stderr  # NULL, not a crash (a signal gives a negative code)
    assert "INSTANTIATE NULL" in res.stdout and "NULL-CALLS Error" in res.stdout and "UNLOADED" in res.stdout
    log = [line for line in res.stdout.splitlines() if line.startswith("LOG ")]
    assert any(expect in line for line in log), res.stdout
    assert all(line.startswith(("LOG Error", "LOG Fatal")) for line in log), log
    if case == "no_exudyn":  # pythonfmu's own reason arrives too, although the host switched logging off
        assert "ModuleNotFoundError" in res.stdout
    assert rows == []


def test_the_archive_is_byte_reproducible_and_records_its_interpreter(body_fmu, tmp_path):
    again = tmp_path / "again"
    assert cosim_main(["fmu", "build", "--name", "QuadrupedBody", "--out", str(again)]) == 0
    assert (again / "QuadrupedBody.fmu").read_bytes() == body_fmu.read_bytes()
    z = zipfile.ZipFile(body_fmu)
    recorded = z.read("resources/python_interpreter.txt").decode()
    assert recorded == f"{interpreter()}\n" and os.path.samefile(recorded.strip(), sys.executable)
    names = set(z.namelist())
    assert {"binaries/linux64/QuadrupedBody.so", "binaries/linux64/libpythonfmu-export.so"} <= names


def ecos_binary(tmp: Path) -> Path | None:
    import importlib.util
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        return None
    src = Path(next(iter(spec.submodule_search_locations))) / "binaries" / "ecos"
    if not src.is_file():
        return None
    exe = tmp / "ecos"
    shutil.copyfile(src, exe)  # the wheel ships it without the execute bit
    exe.chmod(0o755)
    return exe


def test_ecos_runs_the_body_fmu(body_fmu, tmp_path):
    """Ecos (ecospy 0.7's C++ command-line tool) as a second non-Python importer: 1000 standing steps, its
    CSV (printed to 6 decimals) equal to the in-process unit's outputs to that precision; and with a Python
    without exudyn it reports the failure instead of crashing."""
    ecos = ecos_binary(tmp_path)
    if ecos is None:
        pytest.skip("ecospy (the ecos command-line tool) is not installed")
    probe = subprocess.run([str(ecos), "--version"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"ecos does not run here: {probe.stderr.strip()}")
    n = 1000
    res = subprocess.run([str(ecos), "simulate", "--path", str(body_fmu), "--stopTime", repr(n * H), "--stepSize",
                          repr(H), "--noParallel"], capture_output=True, text=True, cwd=tmp_path, env=plain_env(),
                         timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    import pandas as pd
    csv = pd.read_csv(tmp_path / "QuadrupedBody.csv", skipinitialspace=True)
    assert len(csv) == n
    assert (csv["iterations"].to_numpy() == np.arange(n)).all()  # row k: after k steps (row 0: initialised)
    want = in_process(standing_targets(n - 1), {})
    for name in ("x_3", "theta_w", "tip_1_z", "grf_1_z"):
        got = csv[f"instance::{name}[REAL]"].to_numpy()[1:]
        scale = max(1.0, np.abs(want[:, column(name)]).max())
        assert np.abs(got - want[:, column(name)]).max() <= 5e-7 * scale, name
    bad = subprocess.run([str(ecos), "simulate", "--path", str(body_fmu), "--stopTime", repr(10 * H), "--stepSize",
                          repr(H), "--noParallel", "--noCsv", "--debugLogging", "-l", "debug"], capture_output=True,
                         text=True, cwd=tmp_path, env=plain_env(**{PYTHON_ENV_VAR: str(bare_python(tmp_path))}),
                         timeout=900)
    assert bad.returncode >= 0, bad.stdout + bad.stderr  # not killed by a signal
    assert "ModuleNotFoundError" in bad.stdout + bad.stderr
    assert "fmi2Instantiate failed in Python" in bad.stdout + bad.stderr
