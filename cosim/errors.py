"""Every error the core raises, under one root, :class:`CosimError`.

A caller that reports bad input catches ``CosimError`` alone (the `cosim` command line does); a
caller that handles one kind catches its class. The tree::

    CosimError
    ├── UnitError              a unit's call failed; names the unit and the call (cosim.unit)
    │   ├── UnitStateError     a call out of the contract's order
    │   ├── StepFailed         a step could not complete; ``reason`` says why
    │   └── FmuLoadError       not a usable FMI 2.0 co-simulation FMU (cosim.fmu_unit)
    │       └── FmuProcessConflict   cannot share the process with an FMU loaded before
    ├── ValidationError        a system's problems, all of them (cosim.system)
    ├── ResultsError           an output folder that cannot be used (cosim.results)
    ├── ExecutionError         a batch cannot start here (cosim.batch)
    ├── RunProcessError        the process that ran a task failed (cosim.child)
    │   ├── ChildCrashed       ... died (a signal, an exit code)
    │   ├── ChildTimeout       ... overran its wall-clock limit and was killed
    │   └── ChildError         ... ran the task, which raised
    └── NeedsFreshProcess      a task that must run in a new process

(:class:`cosim.master.StopRun`, a stopper's way to end a run, is not an error but lives under the
root too, so that whatever leaves the core is a CosimError.)

The classes live here, not beside the code that raises them, so that modules which only raise or
catch one (the FMU cache raises FmuLoadError; the batch catches the child's) need not import
each other. Each module that owns a kind of error re-exports it (``cosim.unit.UnitError``).
"""
from __future__ import annotations

import signal


class CosimError(Exception):
    """The root of the core's errors."""


# ---------------------------------------------------------------- units

class UnitError(CosimError):
    """An error that names the unit and the call (and the variable, when there is one)."""

    def __init__(self, unit: str, call: str, message: str):
        self.unit, self.call, self.message = unit, call, message
        super().__init__(f"unit '{unit}': {call}: {message}")


class UnitStateError(UnitError):
    """A call made out of the contract's order."""


class StepFailed(UnitError):
    """A step could not be completed; ``reason`` says why (e.g. 'nan', 'fall', 'fmu-error')."""

    def __init__(self, unit: str, reason: str, message: str):
        self.reason = reason
        super().__init__(unit, "step", f"{reason}: {message}")


class FmuLoadError(UnitError):
    """The file is missing, not an FMU, or not an FMI 2.0 co-simulation FMU."""


class FmuProcessConflict(FmuLoadError):
    """This FMU cannot share the process with an FMU loaded before (see
    ``cosim.fmu_unit.check_python_module``)."""


# ---------------------------------------------------------------- systems, results, batches

class ValidationError(CosimError):
    """All problems found, each naming the unit, the variable and the study file."""

    def __init__(self, problems: list[str], source: str = ""):
        self.problems = problems
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + f"{len(problems)} problem(s):\n  - " + "\n  - ".join(problems))


class ResultsError(CosimError):
    """A problem with an output folder (not a cosim folder, damaged, locked, read-only); names the path."""


class ExecutionError(CosimError):
    """A study cannot start here (a bad option, an unreachable scheduler, a folder of another identity)."""


# ---------------------------------------------------------------- run processes

class RunProcessError(CosimError):
    """The child process that runs a task failed (cosim.child)."""


class ChildCrashed(RunProcessError):
    """The child died while running a task."""

    def __init__(self, returncode: int | None):
        self.returncode = returncode
        if returncode is not None and returncode < 0:
            try:
                name = signal.Signals(-returncode).name
            except ValueError:
                name = "unknown"
            self.reason = f"crash: signal {-returncode} ({name})"
        else:
            self.reason = f"crash: the run's process exited with code {returncode}"
        super().__init__(self.reason)


class ChildTimeout(RunProcessError):
    """The task ran longer than its wall-clock limit; the child was killed."""


class ChildError(RunProcessError):
    """The task raised; the message carries the exception and the end of its traceback."""


class NeedsFreshProcess(CosimError):
    """Raised by a task that cannot run in this (already used) process; the parent retries it once
    in a new one."""
