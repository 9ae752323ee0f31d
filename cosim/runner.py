"""Execute runs: build the units a run names, connect, validate, step, and collect results.

Also the run's identity (cosim.identity): its resolved configuration plus, for each unit,
everything that determines its behaviour, hashed into the run id.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import pandas as pd

from . import identity as ident
from .fmu_unit import FmuProcessConflict, FmuUnit, read_fmu_description, sha256_file
from .master import Master, Observer, RunStatus
from .observers import FallDetector, LandingRecorder, ParameterSchedule, Progress, TimeseriesRecorder
from .study import BUILTIN_PREFIX, RunSpec, Study
from .system import System, quadruped_connections
from .unit import StepFailed, Unit


@dataclass
class RunOutput:
    run_row: dict
    events: pd.DataFrame
    timeseries: pd.DataFrame | None


def ensure_fmu(study: Study) -> Path:
    """The study's controller FMU; a built-in one is (re)built when missing or older than its sources."""
    path = study.fmu_path()
    if study.controller_fmu.startswith(BUILTIN_PREFIX):
        from cpg_component.build import build_builtin, is_stale
        if is_stale(path.stem, path):
            build_builtin(path.stem, path.parent)
    return path


#: Modules of this package whose code decides a run's numbers (not the analysis or the report):
#: their source is part of every run's identity.
RESULT_MODULES = ("unit.py", "fmu_unit.py", "system.py", "master.py", "observers.py", "runner.py", "study.py")


def orchestrator_identity() -> dict:
    here = Path(__file__).resolve().parent
    return {"version": ident.package_version("quadruped-cosim"),
            "source": ident.source_hash(tuple(str(here / m) for m in RESULT_MODULES))}


@lru_cache(maxsize=4096)
def _body_identity(params: tuple) -> str:
    from body_exudyn import BodyUnit
    from .unit import UnitError
    try:
        return ident.canonical_json(BodyUnit("body", **dict(params)).identity())
    except UnitError:  # the run will fail at set-up, naming the parameter; it still needs an identity
        idn = BodyUnit("body").identity()
        idn["parameters"].update(dict(params))
        return ident.canonical_json({**idn, "rejected": True})


@lru_cache(maxsize=64)
def _fmu_parameter_starts(path: str, sha: str) -> tuple:
    from .fmu_unit import variables_from_description
    md = read_fmu_description(path)
    vs = variables_from_description(md)
    return tuple(sorted((n, v.start) for n, v in vs.items() if v.causality.value == "parameter")), md.guid, \
        md.modelName


def fmu_identity(path: Path, parameters: dict, sha: str | None = None) -> dict:
    """An FMU's identity: its sha256 and every parameter's value (start values, overridden by the study)."""
    sha = sha or sha256_file(path)
    starts, guid, model = _fmu_parameter_starts(str(path), sha)
    values = dict(starts)
    values.update(parameters)
    return {"kind": "fmu", "sha256": sha, "guid": guid, "model_name": model, "parameters": values}


def run_identity(config: dict, fmu_path: Path, fmu_sha: str) -> dict:
    """Everything that determines a run's result (see cosim.identity)."""
    import json
    units = {"body": json.loads(_body_identity(tuple(sorted(config["body"].items())))),
             "controller": fmu_identity(fmu_path, config["controller"], fmu_sha)}
    cfg = {k: v for k, v in config.items() if k != "controller_fmu"}  # the FMU counts by content, not by name
    return {**ident.run_identity(cfg, units), "orchestrator": orchestrator_identity()}


def assign_identities(specs: list[RunSpec], fmu_path: Path) -> list[RunSpec]:
    """Give every run its full identity and the run id hashed from it."""
    sha = sha256_file(fmu_path)
    for spec in specs:
        spec.identity = run_identity(spec.config, fmu_path, sha)
        spec.run_id = ident.run_id(spec.identity)
    return specs


def make_units(fmu_path: Path) -> dict[str, Unit]:
    from body_exudyn import BodyUnit
    return {"body": BodyUnit("body"), "controller": FmuUnit(fmu_path, "controller")}


def tunable_names(config: dict) -> dict[str, set[str]]:
    """Parameters a run changes while it runs: they must be tunable."""
    out: dict[str, set[str]] = {}
    for e in config.get("schedule", []):
        out.setdefault(e[1], set()).update(e[2])
    for r in config.get("ramps", []):
        out.setdefault(r["unit"], set()).add("T_st" if (r["unit"], r["name"]) == ("controller", "beta")
                                             else r["name"])
    return out


def build_system(config: dict, fmu_path: Path, source: str = "") -> System:
    """Units plus the paper's default connections, validated against the run's parameters."""
    units = make_units(fmu_path)
    system = System(units, quadruped_connections(), source=source, order=["body", "controller"])
    system.validate({"body": config["body"], "controller": config["controller"]}, tunable_names(config))
    units["body"].set_parameters(config["body"])
    units["controller"].set_parameters(config["controller"])
    return system


def _phi_aep_reader(ctrl: Unit):
    """φ_AEP = 2π(1 − β), β = T_st/(T_sw + T_st) (Eq. 3), read from the controller's current parameters."""
    if "T_sw" not in ctrl.variables or "T_st" not in ctrl.variables:
        return None
    g, buf = ctrl.make_getter(["T_sw", "T_st"])

    def read() -> float:
        g()
        return 2 * math.pi * (1 - buf[1] / (buf[0] + buf[1]))
    return read


def _failed_row(spec: RunSpec, reason: str, t_wall: float | None = None) -> dict:
    row = {"run_id": spec.run_id, "index": spec.index, "study": spec.study, "status": RunStatus.FAILED.value,
           "reason": reason, "steps": 0, "sim_time_s": 0.0,
           "wall_time_s": float("nan") if t_wall is None else time.perf_counter() - t_wall,
           "distance_m": float("nan"), "mean_speed_m_s": float("nan")}
    row.update(_param_columns(spec.config))
    return row


def failed_output(spec: RunSpec, reason: str) -> RunOutput:
    """A run that could not produce results (crash, timeout, a dead worker), as a failed RunOutput."""
    return RunOutput(_failed_row(spec, reason), pd.DataFrame(), None)


def _step_reason(e: Exception) -> str:
    return f"{e.reason}: {e}" if isinstance(e, StepFailed) else ""


def execute(spec: RunSpec, fmu_path: Path, source: str = "", progress: bool = False,
            extra_observers: list | None = None) -> RunOutput:
    """Run one specification to the end (or to failure) and return its results; never raises for a
    failed run: a unit that cannot be built or initialised is also reported as a failed run.

    (In this process: a crash of native code inside the run takes the process with it. cosim's
    studies call it through :func:`child_task` in a child process instead.)"""
    cfg = spec.config
    t_wall = time.perf_counter()
    try:
        system = build_system(cfg, fmu_path, source)
    except FmuProcessConflict:
        raise
    except Exception as e:  # construction errors of one run must not stop the study
        return RunOutput(_failed_row(spec, f"setup: {e}", t_wall), pd.DataFrame(), None)
    body, ctrl = system.units["body"], system.units["controller"]
    schedule = ParameterSchedule(cfg.get("schedule", []), cfg.get("ramps", []),
                                 beta_t_sw=cfg["controller"].get("T_sw", 0.1))
    rec = cfg["record"]
    fixed_sweep = dict(cfg.get("sweep", {}))
    landings = LandingRecorder(min_off_s=rec["min_off_s"], swept=lambda: {**fixed_sweep, **schedule.current},
                               phi_aep=None)
    observers = [schedule, landings, FallDetector()]
    ts = None
    if rec["timeseries"]:
        ts = TimeseriesRecorder(rec["timeseries"], rec["every_steps"], cfg["steps"])
        observers.append(ts)
    if progress and cfg["steps"] * cfg["step_size_s"] > 5:
        observers.append(Progress(cfg["steps"], label=spec.run_id[:8]))
    observers += list(extra_observers or [])
    master = Master(system, cfg["step_size_s"], cfg["scheme"], observers)
    try:
        master.initialize()
    except Exception as e:
        master.terminate()
        return RunOutput(_failed_row(spec, _step_reason(e) or f"initialize: {e}", t_wall), pd.DataFrame(), None)
    landings.phi_aep = _phi_aep_reader(ctrl)
    x0 = body.get("x_1")
    result = master.run(cfg["steps"])
    try:
        x1 = body.get("x_1")
    except Exception:
        x1 = float("nan")
    master.terminate()
    sim_t = result.sim_time_s
    row = {"run_id": spec.run_id, "index": spec.index, "study": spec.study,
           "status": result.status.value, "reason": result.reason, "steps": result.steps, "sim_time_s": sim_t,
           "wall_time_s": time.perf_counter() - t_wall, "distance_m": x1 - x0,
           "mean_speed_m_s": (x1 - x0) / sim_t if sim_t > 0 else float("nan")}
    row.update(_param_columns(cfg))
    events = pd.DataFrame(landings.rows)
    return RunOutput(row, events, ts.frame(cfg["step_size_s"]) if ts else None)


class _Emit(Observer):
    """Sends the run's progress to the parent process, once per simulated second."""

    period = 10000

    def __init__(self, emit, run_id: str, steps: int):
        self.emit, self.run_id, self.steps = emit, run_id, steps

    def on_period(self, master) -> None:
        self.emit(("progress", self.run_id, master.n, self.steps))


def child_task(spec: RunSpec, fmu_path: str, source: str, timeout_s: float | None, emit) -> dict:
    """One run inside a cosim.child process: its Parquet parts encoded where it ran."""
    import os
    import socket
    from .child import NeedsFreshProcess
    from .observers import WallClockLimit
    from .results import encode_run
    emit(("start", spec.run_id, os.getpid(), socket.gethostname()))
    mismatch = _identity_mismatch(spec)
    if mismatch:  # a remote worker with other code would compute another model under this run's id
        return failed_task_result(spec, f"identity-mismatch: {mismatch} on {socket.gethostname()} differs from "
                                        f"the client's; install the same version of this package there")
    extra = [_Emit(emit, spec.run_id, spec.config["steps"])]
    if timeout_s:
        extra.append(WallClockLimit(timeout_s))
    try:
        out = execute(spec, Path(fmu_path), source=source, extra_observers=extra)
    except FmuProcessConflict as e:
        raise NeedsFreshProcess(str(e)) from None
    return {"status": out.run_row["status"], "reason": out.run_row["reason"],
            "files": encode_run(spec.run_id, out.run_row, out.events, out.timeseries)}


def check_setups(specs: list[RunSpec], fmu_path: str, source: str, emit=None) -> list[str]:
    """Build, connect and initialise every distinct set-up of ``specs``; the problems found (each
    naming the unit, the variable or parameter, and the study file), empty when all are valid."""
    import json
    from .system import ValidationError
    seen, problems = set(), []
    for spec in specs:
        c = spec.config
        key = json.dumps([c["body"], c["controller"], sorted((k, sorted(v)) for k, v in tunable_names(c).items()),
                          c["step_size_s"], c["scheme"]], sort_keys=True, default=str)
        if key in seen:
            continue
        seen.add(key)
        try:
            system = build_system(c, Path(fmu_path), source)
        except ValidationError as e:
            problems += [p for p in e.problems if p not in problems]
            continue
        except FmuProcessConflict:
            from .child import NeedsFreshProcess
            raise NeedsFreshProcess("pythonfmu module conflict") from None
        except Exception as e:
            problems.append(f"run {spec.index}: cannot set up the units: {e}")
            continue
        for i, full in enumerate(c["record"]["timeseries"]):
            u, _, v = full.partition(".")
            if u not in system.units:
                problems.append(f"record.timeseries[{i}] = '{full}': no unit '{u}' (units: "
                                f"{', '.join(system.units)}) (in {source})")
            elif v not in system.units[u].variables:
                problems.append(f"record.timeseries[{i}] = '{full}': unit '{u}' has no variable '{v}' (in {source})")
        m = Master(system, c["step_size_s"], c["scheme"])
        try:
            m.initialize()
        except Exception as e:
            problems.append(f"run {spec.index}: initialisation failed: {e}")
        finally:
            m.terminate()
    return list(dict.fromkeys(problems))


def _identity_mismatch(spec: RunSpec) -> str:
    """The part of the run's identity that this process's code would not reproduce ('' if none)."""
    import json
    if not spec.identity:
        return ""
    if spec.identity.get("orchestrator") != orchestrator_identity():
        return "the orchestrator's code"
    want = spec.identity.get("units", {}).get("body", {})
    have = json.loads(_body_identity(tuple(sorted(spec.config["body"].items()))))
    for key in ("source", "version", "exudyn", "numba"):
        if want.get(key) != have.get(key):
            return f"the body model's {key}"
    return ""


def failed_task_result(spec: RunSpec, reason: str) -> dict:
    from .results import encode_run
    out = failed_output(spec, reason)
    return {"status": "failed", "reason": reason,
            "files": encode_run(spec.run_id, out.run_row, out.events, out.timeseries)}


def _param_columns(cfg: dict) -> dict:
    """The resolved parameters and the run's place in its study, as flat columns of runs.parquet."""
    out = {f"body.{k}": v for k, v in cfg["body"].items()}
    out.update({f"controller.{k}": v for k, v in cfg["controller"].items()})
    out["initial_delta_13"] = cfg.get("initial_delta_13")
    out["direction"] = cfg.get("direction", "")
    out["sweep_parameter"] = cfg.get("sweep_parameter", "")
    clamp = cfg.get("clamp") or {}
    out["clamp_target_delta_13"] = clamp.get("target_delta_13")
    out["release_t"] = clamp["release_step"] * cfg["step_size_s"] if clamp else None
    nested = cfg.get("nested") or {}
    out["nested_parameter"] = nested.get("parameter", "")
    out["nested_value"] = nested.get("value")
    for k, v in cfg.get("sweep", {}).items():
        out[f"sweep.{k}"] = v
    return out
