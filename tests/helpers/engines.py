"""Other co-simulation engines running our files: libcosim (libcosimpy), Ecos (ecospy) and fmpy's
``simulate_fmu``, each in a process of its own, so that an engine that crashes (libcosimpy on an SSP
without a step size dies of SIGSEGV) fails the test that asked for it, not the test session.

Every driver returns the same thing: the values of the requested ``unit.variable`` names after each
of the ``steps`` steps (row k holds t = (k+1) h), as float64 (Integer and Boolean values are exact).
For a lone FMU (``kind = "fmu"``), ``contacts[n]`` (n = 0 .. steps-1, one column per input
``contact_1..4``) is the input during step n; ``contacts[0]`` is also set before initialisation, as
fmpy's ``simulate_fmu`` does with an input signal.

    python engines.py ENGINE KIND PATH OUT.npz --names JSON --steps N --h S [--contacts F.npy]
                      [--parameter-set NAME]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

#: engine -> the Python package that provides it
PACKAGES = {"libcosim": "libcosimpy", "ecos": "ecospy", "fmpy": "fmpy"}
CONTACTS = tuple(f"contact_{i}" for i in range(1, 5))


class EngineFailed(RuntimeError):
    """The engine's process failed or crashed; the message holds its exit status and stderr's end."""


def unavailable(engine: str) -> str | None:
    """Why the engine cannot run here (its package does not import), or None."""
    try:
        __import__(PACKAGES[engine])
    except Exception as e:  # ImportError, or OSError when its shared library's dependencies are missing
        return f"{PACKAGES[engine]} cannot be imported: {type(e).__name__}: {e}"
    return None


def version(engine: str) -> str:
    return metadata.version(PACKAGES[engine])


def run(engine: str, kind: str, path: Path, names: list[str], steps: int, h: float, work: Path,
        contacts: np.ndarray | None = None, parameter_set: str | None = None, timeout_s: float = 600) -> np.ndarray:
    """Run ``engine`` on an FMU or SSP file in a child process; the (steps, len(names)) values."""
    work, path = Path(work).resolve(), Path(path).resolve()
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{engine}-{kind}.npz"
    cmd = [sys.executable, __file__, engine, kind, str(path), str(out), "--names", json.dumps(names),
           "--steps", str(steps), "--h", repr(h)]
    if contacts is not None:
        np.save(work / "contacts.npy", np.asarray(contacts, dtype=bool))
        cmd += ["--contacts", str(work / "contacts.npy")]
    if parameter_set is not None:
        cmd += ["--parameter-set", parameter_set]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, cwd=work)
    if p.returncode != 0:
        how = f"killed by signal {-p.returncode}" if p.returncode < 0 else f"exit status {p.returncode}"
        raise EngineFailed(f"{engine} on {path}: {how}; stderr ends:\n{p.stderr[-3000:]}")
    values = np.load(out)["values"]
    if values.shape != (steps, len(names)):
        raise EngineFailed(f"{engine} on {path}: {values.shape} values, expected {(steps, len(names))}")
    return values


# ---------------------------------------------------------------- in the child process

def _fmu_types(fmu: Path) -> dict[str, str]:
    from fmpy import read_model_description
    return {v.name: v.type for v in read_model_description(str(fmu)).modelVariables}


def _ssp_types(ssp: Path, tmp: Path) -> dict[str, dict[str, str]]:
    """unit -> variable -> type, from each component's FMU in the SSP archive."""
    from fmpy.ssp.ssd import read_ssd
    out = {}
    with zipfile.ZipFile(ssp) as z:
        for c in read_ssd(str(ssp), validate=False).system.elements:
            f = tmp / f"{c.name}.fmu"
            f.write_bytes(z.read(c.source))
            out[c.name] = _fmu_types(f)
    return out


def _split(names):
    return [tuple(n.split(".", 1)) for n in names]


def _cfunc(lib, name: str, restype, argtypes):
    """A fresh ctypes prototype of the engine's C function (the packages' own wrappers re-create
    arrays, and re-set the shared prototype's argtypes, on every call: 10^6 calls here)."""
    f = lib._FuncPtr((name, lib))
    f.restype, f.argtypes = restype, argtypes
    return f


def _libcosim(kind: str, path: Path, names, steps: int, h: float, contacts, types) -> np.ndarray:
    import ctypes as C
    from libcosimpy._internal import libcosimc
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.WARNING)
    if kind == "ssp":  # everything from the file, the step size from its OSP annotation
        ex = CosimExecution.from_ssp_file(str(path))
    else:
        ex = CosimExecution.from_step_size(int(round(h * 1e9)))  # libcosim's time: integer nanoseconds
        ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="controller"))
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {u: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for u, i in index.items()}
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    ctype = {"Real": C.c_double, "Integer": C.c_int, "Boolean": C.c_bool}
    cname = {"Real": "real", "Integer": "integer", "Boolean": "boolean"}
    groups: dict = {}  # one observer call per (unit, type) and step
    for col, (u, v) in enumerate(_split(names)):
        groups.setdefault((index[u], types[u][v]), []).append((refs[u][v], col))
    readers = []
    for (i, t), cols in groups.items():
        n = len(cols)
        f = _cfunc(libcosimc(), f"cosim_observer_slave_get_{cname[t]}", C.c_int,
                   [C.c_void_p, C.c_int, C.c_void_p, C.c_size_t, C.c_void_p])
        vrs, buf = (C.c_uint32 * n)(*[r for r, _ in cols]), (ctype[t] * n)()
        readers.append((f, i, vrs, n, buf, [c for _, c in cols]))
    obs = C.cast(observer.ptr(), C.c_void_p)
    manipulator = None
    if contacts is not None:
        i = index["controller"]
        vrs_in = [refs["controller"][c] for c in CONTACTS]
        for vr, value in zip(vrs_in, contacts[0]):
            if not ex.boolean_initial_value(i, vr, bool(value)):  # as fmpy sets its input before initialising
                raise RuntimeError("libcosim: cannot set the contacts' initial values")
        manipulator = CosimManipulator.create_override()
        ex.add_manipulator(manipulator)
    out = np.empty((steps, len(names)))
    for n in range(steps):
        if manipulator is not None and n > 0 and (contacts[n] != contacts[n - 1]).any():
            if not manipulator.slave_boolean_values(index["controller"], vrs_in, [bool(c) for c in contacts[n]]):
                raise RuntimeError(f"libcosim: cannot override the contacts at step {n}")
        if not ex.step(1):
            raise RuntimeError(f"libcosim: step {n} failed")
        for f, i, vrs, k, buf, cols in readers:
            if f(obs, i, vrs, k, buf) != 0:
                raise RuntimeError(f"libcosim: reading slave {i}'s values failed")
            out[n, cols] = buf[:]
    return out


def _ecos(kind: str, path: Path, names, steps: int, h: float, contacts, types, parameter_set) -> np.ndarray:
    import ctypes as C
    from ecospy.EcosSimulation import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure
    from ecospy.lib import dll
    if kind == "ssp":
        sim = EcosSimulation(step_size=h, ssp_path=str(path))
    else:
        structure = EcosSimulationStructure()
        structure.add_model("controller", str(path))
        sim = EcosSimulation(step_size=h, structure=structure)
    ctype = {"Real": C.c_double, "Integer": C.c_int, "Boolean": C.c_bool}
    cname = {"Real": "real", "Integer": "integer", "Boolean": "bool"}
    getters = []
    for u, v in _split(names):
        t = types[u][v]
        f = _cfunc(dll, f"ecos_simulation_get_{cname[t]}", C.c_bool, [C.c_void_p, C.c_char_p, C.c_void_p])
        buf = ctype[t]()
        getters.append((f, f"{u}::{v}".encode(), buf, C.byref(buf)))
    if contacts is not None:
        for c, value in zip(CONTACTS, contacts[0]):
            sim.set_bool(f"controller::{c}", bool(value))  # applied during init, as fmpy does
    if not sim.init(parameter_set=parameter_set):
        raise RuntimeError("Ecos: init failed")
    handle = sim.sim
    out = np.empty((steps, len(names)))
    row = np.empty(len(names))
    for n in range(steps):
        if contacts is not None and n > 0:
            for c, value in zip(CONTACTS, contacts[n]):
                sim.set_bool(f"controller::{c}", bool(value))
        sim.step(1)  # step(n), not step_until: Ecos adds h to a float time, which ends a hair short of T
        for k, (f, ident, buf, ref) in enumerate(getters):
            if not f(handle, ident, ref):
                raise RuntimeError(f"Ecos: cannot read {ident.decode()}")
            row[k] = buf.value
        out[n] = row
    sim.terminate()
    return out


def _fmpy(path: Path, names, steps: int, h: float, contacts) -> np.ndarray:
    from fmpy import simulate_fmu
    signal = np.zeros(steps, dtype=[("time", np.float64)] + [(c, np.bool_) for c in CONTACTS])
    signal["time"] = np.arange(steps) * h
    for k, c in enumerate(CONTACTS):
        signal[c] = contacts[:, k]
    variables = [v for _, v in _split(names)]
    res = simulate_fmu(str(path), start_time=0.0, stop_time=steps * h, step_size=h, output_interval=h,
                       input=signal, output=variables, fmi_type="CoSimulation")
    if len(res) != steps + 1:
        raise RuntimeError(f"fmpy returned {len(res)} samples, expected {steps + 1}")
    return np.column_stack([np.asarray(res[v], dtype=np.float64) for v in variables])[1:]


def main(argv=None) -> int:
    a = argparse.ArgumentParser()
    a.add_argument("engine", choices=sorted(PACKAGES))
    a.add_argument("kind", choices=["fmu", "ssp"])
    a.add_argument("path")
    a.add_argument("out")
    a.add_argument("--names", required=True)
    a.add_argument("--steps", type=int, required=True)
    a.add_argument("--h", type=float, required=True)
    a.add_argument("--contacts")
    a.add_argument("--parameter-set")
    a = a.parse_args(argv)
    path, names = Path(a.path), json.loads(a.names)
    contacts = np.load(a.contacts) if a.contacts else None
    with tempfile.TemporaryDirectory(prefix="engines-") as tmp:
        types = _ssp_types(path, Path(tmp)) if a.kind == "ssp" else {"controller": _fmu_types(path)}
        if a.engine == "libcosim":
            values = _libcosim(a.kind, path, names, a.steps, a.h, contacts, types)
        elif a.engine == "ecos":
            values = _ecos(a.kind, path, names, a.steps, a.h, contacts, types, a.parameter_set)
        else:
            if a.kind != "fmu":
                raise SystemExit("fmpy: only lone FMUs here (tests/test_ssp.py runs the SSP in a plain fmpy loop)")
            values = _fmpy(path, names, a.steps, a.h, contacts)
    np.savez(a.out, values=values)
    return 0


if __name__ == "__main__":
    sys.exit(main())
