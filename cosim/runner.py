"""Execute runs: build the units a run names, connect, validate, step, and collect results."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .fmu_unit import FmuUnit
from .master import Master, RunStatus
from .observers import FallDetector, LandingRecorder, ParameterSchedule, Progress, TimeseriesRecorder
from .study import BUILTIN_PREFIX, RunSpec, Study
from .system import System, quadruped_connections
from .unit import Unit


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


def execute(spec: RunSpec, fmu_path: Path, source: str = "", progress: bool = False,
            extra_observers: list | None = None) -> RunOutput:
    """Run one specification to the end (or to failure) and return its results; never raises for a
    failed run: a unit that cannot be built or initialised is also reported as a failed run."""
    cfg = spec.config
    t_wall = time.perf_counter()
    row = {"run_id": spec.run_id, "index": spec.index, "study": spec.study}
    try:
        system = build_system(cfg, fmu_path, source)
    except Exception as e:  # construction errors of one run must not stop the study
        row.update(status=RunStatus.FAILED.value, reason=f"setup: {e}", steps=0, sim_time_s=0.0,
                   wall_time_s=time.perf_counter() - t_wall, distance_m=float("nan"), mean_speed_m_s=float("nan"))
        row.update(_param_columns(cfg))
        return RunOutput(row, pd.DataFrame(), None)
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
        row.update(status=RunStatus.FAILED.value, reason=f"initialize: {e}", steps=0, sim_time_s=0.0,
                   wall_time_s=time.perf_counter() - t_wall, distance_m=float("nan"), mean_speed_m_s=float("nan"))
        row.update(_param_columns(cfg))
        return RunOutput(row, pd.DataFrame(), None)
    landings.phi_aep = _phi_aep_reader(ctrl)
    x0 = body.get("x_1")
    result = master.run(cfg["steps"])
    try:
        x1 = body.get("x_1")
    except Exception:
        x1 = float("nan")
    master.terminate()
    sim_t = result.sim_time_s
    row.update(status=result.status.value, reason=result.reason, steps=result.steps, sim_time_s=sim_t,
               wall_time_s=time.perf_counter() - t_wall, distance_m=x1 - x0,
               mean_speed_m_s=(x1 - x0) / sim_t if sim_t > 0 else float("nan"))
    row.update(_param_columns(cfg))
    events = pd.DataFrame(landings.rows)
    return RunOutput(row, events, ts.frame(cfg["step_size_s"]) if ts else None)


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
