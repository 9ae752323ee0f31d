"""A thin name-based driver for the PhaseResetCPG FMU over fmpy's FMU2Slave.

Used by the tests (and handy in a REPL): it captures the FMU's log messages and
keeps the communication time as an integer step count times h.
"""
from __future__ import annotations

import os
import shutil
from typing import Iterable, Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from controllers import variables as V

_PHASES = [f"phase_{i}" for i in range(1, 5)]
_THETAS = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
_TIPS = [f"tip_ref_{i}_{c}" for i in range(1, 5) for c in ("x", "z")]
_CONTACTS = [f"contact_{i}" for i in range(1, 5)]
_MEASURED = [f"theta_{i}_{j}" for i in range(1, 5) for j in (1, 2)]


class CPGFmu:
    """Instantiate the FMU; ``init(**parameters)`` runs setup/enter/exit initialization."""

    def __init__(self, fmu_path: str | os.PathLike, step_size: float = 1e-4, instance_name: str = "cpg"):
        import ctypes
        self.md = read_model_description(str(fmu_path))
        self.unzip_dir = extract(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.h = step_size
        self.n = 0
        self.log: list[tuple[int, str, str]] = []  # (status, category, message)

        def _logger(env, name, status, category, message):
            self.log.append((status, (category or b"").decode(), (message or b"").decode()))

        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(_logger)
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        self._calloc, self._free = libc.calloc, libc.free
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(lambda n, s: self._calloc(n, s))
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: self._free(p))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=self._cb)
        self._phase_vr = [self.vr[n] for n in _PHASES]
        self._theta_vr = [self.vr[n] for n in _THETAS]
        self._tip_vr = [self.vr[n] for n in _TIPS]
        self._contact_vr = [self.vr[n] for n in _CONTACTS]
        self._measured_vr = [self.vr[n] for n in _MEASURED if n in self.vr]

    # ---------- lifecycle ----------
    def init(self, **parameters) -> "CPGFmu":
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**parameters)
        self.fmu.exitInitializationMode()
        return self

    def close(self) -> None:
        try:
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    # ---------- values by name ----------
    def set(self, **values) -> None:
        for name, value in values.items():
            t = V.BY_NAME[name].type
            if t == "Real":
                self.fmu.setReal([self.vr[name]], [float(value)])
            elif t == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setBoolean([self.vr[name]], [bool(value)])

    def get(self, name: str):
        t = V.BY_NAME[name].type
        if t == "Real":
            return self.fmu.getReal([self.vr[name]])[0]
        if t == "Integer":
            return self.fmu.getInteger([self.vr[name]])[0]
        return bool(self.fmu.getBoolean([self.vr[name]])[0])

    def step(self, contacts: Sequence[bool], theta=None) -> None:
        """Gauss-Seidel order: contact(t_{n+1}) (and the measured joint angles theta[4][2], if given) are
        set, then the step t_n -> t_{n+1}."""
        self.fmu.setBoolean(self._contact_vr, [bool(c) for c in contacts])
        if theta is not None:
            self.fmu.setReal(self._measured_vr, [float(x) for x in np.asarray(theta).ravel()])
        self.fmu.doStep(currentCommunicationPoint=self.n * self.h, communicationStepSize=self.h)
        self.n += 1

    @property
    def phase(self) -> np.ndarray:
        return np.array(self.fmu.getReal(self._phase_vr))

    @property
    def theta_ref(self) -> np.ndarray:
        return np.array(self.fmu.getReal(self._theta_vr)).reshape(4, 2)

    @property
    def tip(self) -> np.ndarray:
        return np.array(self.fmu.getReal(self._tip_vr)).reshape(4, 2)

    def messages(self) -> Iterable[str]:
        return [m for _, _, m in self.log]
