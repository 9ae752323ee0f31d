"""One run: build the units a RunConfig names, connect and validate them, step, collect results.

Nothing here knows an application: units are built from their import path or FMU file,
observers from their import path, and the results are whatever tables the observers produce
(e.g. ``events`` from an application's recorder, ``timeseries`` from the generic recorder).
The run's identity is cosim.identity's.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import pandas as pd

from .config import RunConfig, UnitSpec
from .errors import NeedsFreshProcess
from .fmu_unit import FmuProcessConflict, FmuUnit
from .identity import identity_mismatch
from .master import Master, Observer, RunStatus
from .observers import ParameterSchedule, ProgressEmitter, TimeseriesRecorder, WallClockLimit, resolve
from .system import System, ValidationError
from .unit import StepFailed, Unit, UnitError

@dataclass
class RunOutput:
    row: dict
    tables: dict[str, pd.DataFrame]


# ---------------------------------------------------------------- building

def load_unit(spec: UnitSpec) -> Unit:
    """The unit a spec names, with its parameters set (an FMU file, or a Unit class by import path)."""
    if spec.fmu:
        unit: Unit = FmuUnit(spec.fmu, spec.name)
    else:
        try:
            cls = resolve(spec.type)
        except ValueError as e:
            raise UnitError(spec.name, "load", f"type {e}") from None
        if not (isinstance(cls, type) and issubclass(cls, Unit)):
            raise UnitError(spec.name, "load", f"type {spec.type!r} is not a cosim.unit.Unit subclass")
        unit = cls(spec.name)
    return unit


def build_system(cfg: RunConfig, source: str = "") -> System:
    """Units plus connections, validated against the run's parameters and schedule, parameters set."""
    units: dict[str, Unit] = {}
    try:
        for spec in cfg.units:
            units[spec.name] = load_unit(spec)
        system = System(units, list(cfg.connections), source=source, order=list(cfg.order))
        system.validate({u.name: dict(u.parameters) for u in cfg.units}, cfg.tunable())
        for spec in cfg.units:
            units[spec.name].set_parameters(dict(spec.parameters))
    except BaseException:
        for u in units.values():
            u.terminate()
        raise
    return system


def build_observers(cfg: RunConfig) -> list[Observer]:
    obs: list[Observer] = []
    if cfg.schedule or cfg.ramps:
        obs.append(ParameterSchedule(cfg.schedule, cfg.ramps))
    for o in cfg.observers:
        cls = resolve(o.type)
        obs.append(cls(**dict(o.options)))
    if cfg.record.timeseries:
        obs.append(TimeseriesRecorder(cfg.record.timeseries, cfg.record.every_steps, cfg.steps))
    return obs


def parameter_columns(cfg: RunConfig) -> dict:
    """The resolved parameters (as 'unit.name') and the application's meta, as flat columns."""
    out = {f"{u.name}.{k}": v for u in cfg.units for k, v in u.parameters.items()}
    out.update(cfg.meta)
    return out


def _row(cfg: RunConfig, run_id: str, status: str, reason: str, steps: int, t_wall: float | None,
         t_cpu: float | None = None) -> dict:
    """The run's row: what it was and how it ended; wall_time_s and cpu_time_s (the process's CPU time
    from set-up to the end) are the only columns that differ between two runs of the same inputs."""
    row = {"run_id": run_id, "index": cfg.index, "study": cfg.study, "status": status, "reason": reason,
           "steps": steps, "sim_time_s": steps * cfg.step_size_s,
           "wall_time_s": float("nan") if t_wall is None else time.perf_counter() - t_wall,
           "cpu_time_s": float("nan") if t_cpu is None else time.process_time() - t_cpu}
    row.update(parameter_columns(cfg))
    return row


def failed_output(cfg: RunConfig, run_id: str, reason: str) -> RunOutput:
    """A run that could not produce results (crash, timeout, a dead worker), as a failed RunOutput."""
    return RunOutput(_row(cfg, run_id, RunStatus.FAILED.value, reason, 0, None), {})


def execute(cfg: RunConfig, run_id: str = "", source: str = "",
            extra_observers: Sequence[Observer] = ()) -> RunOutput:
    """Run one configuration to its end (or to failure); never raises for a failed run: a unit that
    cannot be built or initialised is reported as a failed run.

    In this process: a crash of native code inside the run takes the process with it. Studies call it
    through :func:`child_task` in a child process instead."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    try:
        system = build_system(cfg, source)
        observers = build_observers(cfg) + list(extra_observers)
    except FmuProcessConflict:
        raise
    except Exception as e:  # construction errors of one run must not stop the study
        return RunOutput(_row(cfg, run_id, RunStatus.FAILED.value, f"setup: {e}", 0, t_wall, t_cpu), {})
    master = Master(system, cfg.step_size_s, cfg.scheme, observers)
    try:
        master.initialize()
    except Exception as e:
        master.terminate()
        reason = f"{e.reason}: {e}" if isinstance(e, StepFailed) else f"initialize: {e}"
        return RunOutput(_row(cfg, run_id, RunStatus.FAILED.value, reason, 0, t_wall, t_cpu), {})
    result = master.run(cfg.steps)
    tables, columns = {}, {}
    for ob in observers:
        tables.update(ob.tables())
        columns.update(ob.columns())
    master.terminate()
    row = _row(cfg, run_id, result.status.value, result.reason, result.steps, t_wall, t_cpu)
    row.update(columns)
    return RunOutput(row, tables)


# ---------------------------------------------------------------- in a child process

def child_task(cfg: RunConfig, run_id: str, identity: dict, source: str, timeout_s: float | None,
               emit: Callable) -> dict:
    """One run inside a cosim.child process: its Parquet parts, encoded where it ran."""
    import os
    import socket
    emit(("start", run_id, os.getpid(), socket.gethostname()))
    mismatch = identity_mismatch(cfg, identity)
    if mismatch:  # a remote worker with other code would compute another model under this run's id
        return encoded(failed_output(cfg, run_id, f"identity-mismatch: {mismatch} on {socket.gethostname()} "
                                                  f"differs from the client's; install the same version there"),
                       run_id)
    extra: list[Observer] = [ProgressEmitter(emit, run_id, cfg.steps)]
    if timeout_s:
        extra.append(WallClockLimit(timeout_s))
    try:
        out = execute(cfg, run_id, source=source, extra_observers=extra)
    except FmuProcessConflict as e:
        raise NeedsFreshProcess(str(e)) from None
    return encoded(out, run_id)


def encoded(out: RunOutput, run_id: str) -> dict:
    from .results import encode_run
    return {"status": out.row["status"], "reason": out.row["reason"],
            "files": encode_run(run_id, out.row, out.tables)}


def check_setups(cfgs: Sequence[RunConfig], source: str, emit=None) -> list[str]:
    """Build, connect and initialise every distinct set-up; the problems found (each naming the unit,
    the variable or parameter, and the study file), empty when all are valid."""
    seen, problems = set(), []
    for cfg in cfgs:
        key = json.dumps([[u.to_dict() for u in cfg.units], sorted((k, sorted(v)) for k, v in cfg.tunable().items()),
                          cfg.step_size_s, cfg.scheme, list(cfg.record.timeseries),
                          [o.to_dict() for o in cfg.observers]], sort_keys=True, default=str)
        if key in seen:
            continue
        seen.add(key)
        try:
            system = build_system(cfg, source)
        except ValidationError as e:
            problems += e.problems
            continue
        except FmuProcessConflict:
            raise NeedsFreshProcess("pythonfmu module conflict") from None
        except Exception as e:
            problems.append(f"run {cfg.index}: cannot set up the units: {e}")
            continue
        for i, full in enumerate(cfg.record.timeseries):
            u, _, v = full.partition(".")
            if u not in system.units:
                problems.append(f"record.timeseries[{i}] = '{full}': no unit '{u}' (units: "
                                f"{', '.join(system.units)}) (in {source})")
            elif v not in system.units[u].variables:
                problems.append(f"record.timeseries[{i}] = '{full}': unit '{u}' has no variable '{v}' (in {source})")
        for o in cfg.observers:
            try:
                resolve(o.type)(**dict(o.options))
            except (ValueError, TypeError) as e:
                problems.append(f"observer {o.type}: {e} (in {source})")
        m = Master(system, cfg.step_size_s, cfg.scheme)
        try:
            m.initialize()
        except Exception as e:
            problems.append(f"run {cfg.index}: initialisation failed: {e}")
        finally:
            m.terminate()
    return list(dict.fromkeys(problems))
