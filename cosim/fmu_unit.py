"""FmuUnit: any FMI 2.0 co-simulation FMU as a :class:`cosim.unit.Unit`.

fmpy is the thin layer that mirrors the C API; this module is the friendly
layer above it. Set-up calls go through fmpy's checked methods (which raise on
any status worse than warning) and are re-raised as :class:`UnitError` naming
the call and the FMU's own log lines. The per-step hot path calls the FMU's
``fmi2DoStep``/``fmi2Get*``/``fmi2Set*`` through ctypes prototypes bound to the
shared library fmpy loaded (its public ``dll``), with argument arrays prebuilt
once, and checks the status inline. Tested with fmpy 0.3.
"""
from __future__ import annotations

import ctypes
import os
import zipfile
import zlib
from pathlib import Path
from typing import Mapping

import numpy as np

from . import ccall, native
from .errors import FmuLoadError, FmuProcessConflict  # noqa: F401  (raised here, re-exported)
from .fmu_cache import extract_once, sha256_file
from .unit import (Causality, Getter, Setter, StepFailed, Unit, UnitError, UnitState, Variability,
                   Variable, VarType)

_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
_WARNING = 1


#: pythonfmu script module name -> sha256 of the FMU that imported it into this process
_PY_MODULES: dict[str, str] = {}


def python_module(path: Path) -> str | None:
    """The script module a pythonfmu FMU imports (resources/slavemodule.txt), or None."""
    with zipfile.ZipFile(path) as z:
        if "resources/slavemodule.txt" not in z.namelist():
            return None
        return z.read("resources/slavemodule.txt").decode("utf-8", "replace").strip() or None


def check_python_module(path: Path, digest: str, unit_name: str = "fmu") -> str | None:
    """pythonfmu FMUs import their script by module name into the running interpreter, so two of them
    built from scripts of the same name would share one module (silently wrong outputs, or fmi2Fatal).
    Refuse the second one; cosim's run processes restart instead (``FmuProcessConflict``)."""
    mod = python_module(path)
    if mod is None:
        return None
    other = _PY_MODULES.get(mod)
    if other is not None and other != digest:
        raise FmuProcessConflict(unit_name, "load", f"{path}: a pythonfmu FMU whose script module is '{mod}' "
                                                    f"was already loaded in this process from another FMU "
                                                    f"(sha256 {other[:12]}); two such FMUs cannot share a "
                                                    f"process: rename one script, or run them in separate "
                                                    f"processes")
    return mod


def read_fmu_description(path: str | os.PathLike, unit_name: str = "fmu"):
    """Read and check modelDescription.xml; raise FmuLoadError naming the file."""
    import fmpy

    p = Path(path)
    if not p.is_file():
        raise FmuLoadError(unit_name, "load", f"FMU file not found: {p}")
    if not zipfile.is_zipfile(p):
        raise FmuLoadError(unit_name, "load", f"{p} is not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(p) as z:
            if "modelDescription.xml" not in z.namelist():
                raise FmuLoadError(unit_name, "load", f"{p} is not an FMU (no modelDescription.xml)")
            bad = z.testzip()
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as e:
        raise FmuLoadError(unit_name, "load", f"{p}: damaged FMU archive ({type(e).__name__}: {e})") from None
    if bad is not None:
        raise FmuLoadError(unit_name, "load", f"{p}: damaged FMU archive (member {bad} fails its CRC check)")
    try:
        md = fmpy.read_model_description(str(p), validate=False)
    except Exception as e:  # fmpy raises plain exceptions for malformed XML
        raise FmuLoadError(unit_name, "load", f"{p}: cannot read modelDescription.xml: {e}") from None
    return md


def variables_from_description(md) -> dict[str, Variable]:
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        if v.type not in ("Real", "Float64", "Boolean", "Integer", "Int32"):
            continue  # strings etc. are not exchanged
        t = {"Real": VarType.REAL, "Float64": VarType.REAL, "Boolean": VarType.BOOLEAN}.get(v.type, VarType.INTEGER)
        start = v.start
        if start is not None:
            if t is VarType.REAL:
                start = float(start)
            elif t is VarType.BOOLEAN:
                start = start in ("true", "1", True)
            else:
                start = int(start)
        out[v.name] = Variable(
            name=v.name, vr=int(v.valueReference), type=t,
            causality=Causality(v.causality or "local"),
            variability=Variability(v.variability or "continuous"),
            unit=v.unit or (v.declaredType.unit if v.declaredType is not None and v.declaredType.unit else "") or "",
            start=start, description=v.description or "")
    return out


_DESCRIPTIONS: dict[str, object] = {}
_VARIABLES: dict[str, dict[str, Variable]] = {}


def _description(path: Path, sha: str, unit_name: str):
    """The FMU's model description, parsed once per process and content (a worker's runs reuse it)."""
    if sha and sha in _DESCRIPTIONS:
        return _DESCRIPTIONS[sha]
    md = read_fmu_description(path, unit_name)
    if sha:
        _DESCRIPTIONS[sha] = md
    return md


def _variables(sha: str, md) -> dict[str, Variable]:
    if sha not in _VARIABLES:
        _VARIABLES[sha] = variables_from_description(md)
    return dict(_VARIABLES[sha])


_STARTS: dict[tuple[str, str], tuple] = {}


def fmu_identity(path: Path, parameters: dict, sha: str | None = None) -> dict:
    """An FMU's identity (cosim.identity): its sha256 and every parameter's value (its start values,
    overridden by ``parameters``); read from the model description, without loading the binary."""
    sha = sha or sha256_file(path)
    key = (str(path), sha)
    if key not in _STARTS:
        md = read_fmu_description(path)
        vs = variables_from_description(md)
        _STARTS[key] = (tuple(sorted((n, v.start) for n, v in vs.items() if v.causality is Causality.PARAMETER)),
                        md.guid, md.modelName)
    starts, guid, model = _STARTS[key]
    values = dict(starts)
    values.update(parameters)
    return {"kind": "fmu", "sha256": sha, "guid": guid, "model_name": model, "parameters": values}


class FmuUnit(Unit):
    """An FMI 2.0 co-simulation FMU, loaded through fmpy."""

    def __init__(self, path: str | os.PathLike, name: str = "controller", logging_on: bool = False):
        super().__init__(name)
        from fmpy import fmi2

        self.path = Path(path)
        self.sha256 = sha256_file(self.path) if self.path.is_file() else ""
        self.model_description = md = _description(self.path, self.sha256, name)
        if md.fmiVersion != "2.0":
            raise FmuLoadError(name, "load", f"{self.path}: FMI version {md.fmiVersion} is not supported "
                                             f"(need FMI 2.0 co-simulation)")
        if md.coSimulation is None:
            raise FmuLoadError(name, "load", f"{self.path} is a model-exchange-only FMU; "
                                             f"a co-simulation FMU is needed")
        self.guid = md.guid
        self._vars = _variables(self.sha256, md)
        self.log: list[str] = []
        self._pending_params: dict[str, float] = {}
        self._worst = 0  # worst status seen: 3 error, 4 fatal

        py_module = check_python_module(self.path, self.sha256, name)
        unzip = extract_once(self.path, self.sha256, name)
        try:
            self._fmu = fmi2.FMU2Slave(guid=md.guid, unzipDirectory=str(unzip),
                                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        except Exception as e:
            raise FmuLoadError(name, "load", f"{self.path}: cannot load the binary: {e}") from None

        def _logger(env, instance, status, category, message):
            lbl = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
            self.log.append(f"[{lbl}] {message.decode('utf-8', 'replace')}")

        self._callbacks = fmi2.fmi2CallbackFunctions()
        self._callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(_logger)
        self._callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        self._callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(self._callbacks))
        except Exception:  # pragma: no cover - the proxy only formats varargs
            pass
        self._call("instantiate", lambda: self._fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on))
        self._instantiated = True
        self._bind_raw(self._fmu.dll)
        if py_module is not None:
            _PY_MODULES[py_module] = self.sha256
        # Let the FMU's warnings and errors reach the log (and so a failed run's reason): enable the
        # categories it declares for non-OK statuses, and nothing else (no per-event debug output).
        cats = [c.name for c in md.logCategories if c.name.startswith("logStatus")
                and not c.name.lower().endswith(("ok", "pending"))]
        if cats and not logging_on:
            self._call("fmi2SetDebugLogging", lambda: self._fmu.setDebugLogging(True, cats))

    @property
    def variables(self) -> Mapping[str, Variable]:
        return self._vars

    def identity(self) -> dict:
        params = {n: self.get(n) for n, v in self._vars.items() if v.causality is Causality.PARAMETER}
        return fmu_identity(self.path, params, self.sha256)

    def _bind_raw(self, dll) -> None:
        """The hot-path functions as C function pointers of the FMU's shared library, called through
        cosim.ccall's compiled entry points with integer addresses (fmpy's own function objects are
        left untouched)."""
        def addr(name):
            return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value
        self._comp = ctypes.cast(self._fmu.component, ctypes.c_void_p).value
        self._do_step_fn = addr("fmi2DoStep")
        self._do_step_call = ccall.fmi_do_step()
        self._raw = {t: (addr(f"fmi2Get{suffix}"), addr(f"fmi2Set{suffix}"))
                     for t, suffix in ((VarType.REAL, "Real"), (VarType.BOOLEAN, "Boolean"),
                                       (VarType.INTEGER, "Integer"))}
        self._getset_call = ccall.fmi_get_set()

    def _call(self, call: str, fn):
        n0 = len(self.log)
        try:
            return fn()
        except Exception as e:
            self._note_status(getattr(e, "status", 3))
            msgs = "; ".join(self.log[n0:]) or str(e)
            raise UnitError(self.name, call, f"{self.path.name}: {msgs}") from None

    def _note_status(self, st: int) -> None:
        """After fmi2Error only fmi2FreeInstance (and reset/getters) may follow; after fmi2Fatal
        nothing may (FMI 2.0, sec. 2.1.3), so terminate must not call into the FMU."""
        if st >= 4:
            self._worst = max(self._worst, 4)
        elif st == 3:
            self._worst = max(self._worst, 3)

    # ---- lifecycle -----------------------------------------------------
    def _set_parameters_impl(self, values: dict[str, float]) -> None:
        if self.state is UnitState.INSTANTIATED:
            self._pending_params.update(values)  # applied in initialisation mode
            return
        for name, value in values.items():
            self._set_one(name, value)

    def _set_one(self, name: str, value) -> None:
        v = self._vars[name]
        if v.type is VarType.REAL:
            self._call(f"fmi2SetReal({name})", lambda: self._fmu.setReal([v.vr], [float(value)]))
        elif v.type is VarType.BOOLEAN:
            self._call(f"fmi2SetBoolean({name})", lambda: self._fmu.setBoolean([v.vr], [bool(value)]))
        else:
            self._call(f"fmi2SetInteger({name})", lambda: self._fmu.setInteger([v.vr], [int(value)]))

    def _initialize_impl(self, step_size: float) -> None:
        self._h = step_size
        self._call("fmi2SetupExperiment", lambda: self._fmu.setupExperiment(startTime=0.0))
        # Start values of fixed parameters are set before initialisation mode (FMI 2.0, 4.2.4);
        # tunable ones may also be set there.
        for name, value in self._pending_params.items():
            self._set_one(name, value)
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def _step_impl(self) -> None:
        st = self._do_step_call(self._do_step_fn, self._comp, self.n, self._h)  # t = n h
        if st > _WARNING:
            self._step_failed(st)

    def _step_failed(self, st: int) -> None:
        self._note_status(st)
        raise StepFailed(self.name, "fmu-error",
                         f"fmi2DoStep at t={self.n * self._h:.4f} s returned {_STATUS[st] if st < 6 else st}"
                         + ("; " + "; ".join(self.log[-3:]) if self.log else ""))

    def _native_step_impl(self) -> native.NativeOp:
        return native.fmi_do_step(self._do_step_fn, self._comp, self._h, self._step_failed)

    def _terminate_impl(self) -> None:
        if getattr(self, "_instantiated", False):
            self._instantiated = False
            if self._worst >= 4:  # after fmi2Fatal no call is allowed, not even fmi2FreeInstance
                return
            if self._worst < 3:
                try:
                    self._fmu.terminate()
                except Exception:
                    pass
            try:
                self._fmu.freeInstance()
            except Exception:
                pass

    def __del__(self):
        try:
            self._terminate_impl()
        except Exception:
            pass

    # ---- hot path ------------------------------------------------------
    def _arrays(self, vs: list[Variable], buf: np.ndarray):
        vr = np.array([v.vr for v in vs], dtype=np.uint32)
        get, set_ = self._raw[vs[0].type] if vs else self._raw[VarType.REAL]
        return len(vs), vr, get, set_

    def _make_getter_impl(self, vs: list[Variable], out: np.ndarray) -> Getter:
        n, vr, get, _ = self._arrays(vs, out)
        call, c, avr, abuf = self._getset_call, self._comp, vr.ctypes.data, out.ctypes.data
        name, unit, note = vs[0].name if vs else "", self.name, self._note_status

        def failed(st: int) -> None:
            note(st)
            raise UnitError(unit, "fmi2Get", f"failed reading {n} variables starting at '{name}'")

        def getter() -> None:
            st = call(get, c, avr, n, abuf)
            if st > _WARNING:
                failed(st)
        getter._keep = (vr, out)  # the addresses stay valid with the closure
        getter.native = lambda: (native.fmi_get_set(get, c, vr, out, failed),)
        return getter

    def _make_setter_impl(self, vs: list[Variable], buf: np.ndarray) -> Setter:
        n, vr, _, set_ = self._arrays(vs, buf)
        call, c, avr, abuf = self._getset_call, self._comp, vr.ctypes.data, buf.ctypes.data
        name, unit, note = vs[0].name if vs else "", self.name, self._note_status

        def failed(st: int) -> None:
            note(st)
            raise UnitError(unit, "fmi2Set", f"failed setting {n} variables starting at '{name}'")

        def setter() -> None:
            st = call(set_, c, avr, n, abuf)
            if st > _WARNING:
                failed(st)
        setter._keep = (vr, buf)
        setter.native = lambda: (native.fmi_get_set(set_, c, vr, buf, failed),)
        return setter
