"""The drafting of runs that every study kind of quadruped.study.kinds shares.

A :class:`Draft` is a run under construction (the units' parameters, the steps, the schedule, the
swept values, the study's description of the run); :func:`base` is a study's common draft (its
parameters, initial phases, an evaluation's fixed parameter set); a kind copies and changes drafts,
and :func:`config` freezes each into a :class:`cosim.config.RunConfig`. The helpers check a sweep's
fields (``'unit.name'`` or a composite, numbers, the virtual β of Eq. 3) and name the field they
reject.
"""
from __future__ import annotations

import copy
import math
from abc import abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.config import ObserverSpec, Ramp, Record, RunConfig, ScheduleEvent, UnitSpec

from ... import parameters as P
from ...paper import initial_phases, stance_duration
from ..errors import StudyError
from ..registry import Kind
from ..schema import NUM

DEFAULT_TIMESERIES = ["body.x_1", "body.x_3", "body.euler_1", "body.euler_2", "body.theta_w",
                      "body.contact_1", "body.contact_2", "body.contact_3", "body.contact_4",
                      "controller.phase_1", "controller.phase_2", "controller.phase_3", "controller.phase_4"]
#: The swept quantities that are not parameters of a unit: name -> (unit parameter set, meaning)
VIRTUAL = {"controller.beta": ("T_st", "duty factor β = T_st/(T_sw + T_st) (Eq. 3), set through T_st")}


@dataclass
class Draft:
    """A run under construction (mutable); becomes a frozen RunConfig at the end of expansion."""

    params: dict[str, dict[str, Any]]
    steps: int
    schedule: list[ScheduleEvent] = field(default_factory=list)
    ramps: list[Ramp] = field(default_factory=list)
    sweep: dict[str, float] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def copy(self) -> "Draft":
        return copy.deepcopy(self)

    def set(self, unit: str, values: dict) -> None:
        self.params[unit] = dict(sorted({**self.params[unit], **values}.items()))


def fmu_start(path: Path | None, name: str) -> float | None:
    if path is None:
        return None
    from cosim.fmu_unit import read_fmu_description, variables_from_description
    v = variables_from_description(read_fmu_description(path)).get(name)
    return None if v is None or v.start is None else float(v.start)


def swing_duration(study, d: Draft) -> float:
    """T_sw for β: the study's, else the controller FMU's start value (one rule, Eq. 3)."""
    if "T_sw" in d.params.get("controller", {}):
        return float(d.params["controller"]["T_sw"])
    t = fmu_start(study.system.units["controller"].fmu_path, "T_sw")
    if t is None:
        raise StudyError(study.path, "controller.parameters.T_sw", "a β sweep needs the controller's T_sw")
    return t


def split_name(study, fld: str, name: str, composite: bool = False) -> tuple[str, str]:
    """'unit.name' of a parameter (or, where ``composite``, of a composite parameter, quadruped.parameters)."""
    units = study.system.units
    if composite and isinstance(name, str) and P.is_composite(name):
        return tuple(name.split("."))  # type: ignore[return-value]
    if not isinstance(name, str) or name.count(".") != 1 or name.split(".")[0] not in units:
        from cosim.suggest import did_you_mean, shortlist
        extra = f", or a composite ({shortlist(str(name), P.COMPOSITES, 4)})" if composite else ""
        hint = did_you_mean(str(name), list(P.COMPOSITES) if composite else []) or (
            did_you_mean(name.split(".")[0], units) if isinstance(name, str) else "")
        raise StudyError(study.path, fld, f"must be 'UNIT.NAME' with UNIT one of {', '.join(units)}{extra}, "
                                          f"got {name!r}{hint}")
    if P.is_composite(name):
        raise StudyError(study.path, fld, f"{name} is a composite parameter: it cannot be swept here (only in "
                                          f"grid, nested, sensitivity and calibrate studies)")
    return tuple(name.split("."))  # type: ignore[return-value]


def sweep_values(path: Path, fld: str, full: str, xs) -> list:
    """A sweep's values: numbers, or for a categorical composite the names of its choices."""
    if P.is_composite(full) and P.COMPOSITES[full].choices:
        if not isinstance(xs, list) or not xs or any(x not in P.COMPOSITES[full].choices for x in xs):
            raise StudyError(path, fld, f"must be a non-empty list of {', '.join(P.COMPOSITES[full].choices)}, "
                                        f"got {xs!r}")
        return list(xs)
    return number_list(path, fld, xs)


def number_list(path: Path, fld: str, xs, n: int | None = None, allow_empty: bool = False) -> list[float]:
    if not isinstance(xs, list) or (not xs and not allow_empty) or any(isinstance(x, bool) or not isinstance(x, NUM)
                                                                     for x in xs):
        raise StudyError(path, fld, f"must be a non-empty list of numbers, got {xs!r}")
    if n is not None and len(xs) != n:
        raise StudyError(path, fld, f"must have exactly {n} numbers [from, to], got {xs!r}")
    return [float(x) for x in xs]


def assigned(study, d: Draft, unit: str, name: str, value: float) -> dict:
    """Parameter values to set for one swept value (the virtual β maps to T_st, Eq. 3)."""
    if f"{unit}.{name}" == "controller.beta":
        return {"T_st": stance_duration(value, swing_duration(study, d))}
    return {name: value}


def check_swept_values(p: Path, fld: str, unit: str, name: str, values: list[float]) -> None:
    """Values a sweep gives a virtual parameter must be meaningful (the units check their own)."""
    if f"{unit}.{name}" == "controller.beta":
        for v in values:
            if not 0 < v < 1:
                raise StudyError(p, fld, f"duty factor β = {v!r} must lie strictly between 0 and 1 "
                                         f"(T_st = β T_sw/(1 − β), Eq. 3)")


def with_initial(study, d: Draft, delta_13: float | None) -> Draft:
    d = d.copy()
    if delta_13 is not None:
        d.set("controller", initial_phases(delta_13, study.data.get("initial", {}).get("phi_1", math.pi)))
        d.meta["initial_delta_13"] = float(delta_13)
    return d


def set_fixed(study, d: Draft, unit: str, name: str, value) -> None:
    full = f"{unit}.{name}"
    if P.is_composite(full):
        for u, values in P.expand(full, value).items():
            if u not in d.params:
                raise StudyError(study.path, full, f"sets parameters of unit '{u}', which this study does not have")
            d.set(u, values)
        d.sweep[full] = value if isinstance(value, str) else float(value)
        return
    d.set(unit, assigned(study, d, unit, name, value))
    d.sweep[full] = float(value)


def deltas_of(study, table: str, key: str) -> list[float | None]:
    v = study.data.get(table, {}).get(key)
    if v is None:
        return [study.data.get("initial", {}).get("delta_13")]
    return number_list(study.path, f"{table}.{key}", v)


def base_draft(study) -> Draft:
    s = study.data["study"]
    h = float(s.get("step_size_s", 1e-4))
    d = Draft({n: dict(sorted(u.parameters.items())) for n, u in study.system.units.items()},
              int(round(float(s.get("duration_s", 0.0)) / h)))
    ini = study.data.get("initial", {})
    if ini and "controller" not in d.params:
        raise StudyError(study.path, "[initial]", "sets the controller's initial phases, but the study has no "
                                                  "unit named 'controller'")
    if "delta_13" in ini:
        ph = initial_phases(ini["delta_13"], ini.get("phi_1", math.pi))
        d.set("controller", {k: v for k, v in ph.items() if k not in d.params["controller"]})
    # an evaluation's parameter set (quadruped.identify): plain parameters first, the virtual β (which
    # needs T_sw) last
    for full in sorted(study.fixed, key=lambda k: (k in VIRTUAL, k)):
        unit, name = split_name(study, f"parameter {full}", full, composite=True)
        v = study.fixed[full]
        if full in VIRTUAL:
            check_swept_values(study.path, f"parameter {full}", unit, name, [v])
        try:
            set_fixed(study, d, unit, name, v)
        except ValueError as e:
            raise StudyError(study.path, f"parameter {full}", str(e)) from None
    d.meta.update(kind=study.kind, initial_delta_13=float(ini["delta_13"]) if "delta_13" in ini else None,
                  direction="", sweep_parameter="", clamp_target_delta_13=None, release_t=None,
                  nested_parameter="", nested_value=None)
    return d


#: The motion for the animation (quadruped.animation) is recorded by default for runs up to this long
#: (s): every single run, ramp and return map of studies/ (the full Fig. 5 ramps last 119 s); an
#: identification's evaluations never record it.
MOTION_DEFAULT_MAX_S = 150.0
MOTION_RECORDER = "quadruped.recorders:MotionRecorder"


def records_motion(study, d: Draft) -> bool:
    """[record] motion, or the default: on for runs of at most MOTION_DEFAULT_MAX_S."""
    rec = study.data.get("record", {})
    if "motion" in rec:
        return bool(rec["motion"])
    h = float(study.data["study"].get("step_size_s", 1e-4))
    return d.steps * h <= MOTION_DEFAULT_MAX_S + 1e-9


def observer_specs(study, d: Draft) -> tuple[ObserverSpec, ...]:
    rec = study.data.get("record", {})
    out = []
    for o in study.system.observers:
        opts = dict(o.get("options", {}))
        if o["type"].endswith(":LandingRecorder"):
            feeds = {c.dst: c.src for c in study.system.connections}
            contacts = [feeds.get(f"controller.contact_{i}", f"body.contact_{i}") for i in range(1, 5)]
            opts.update(min_off_s=float(rec.get("min_off_s", 0.02)), constant=dict(d.sweep))
            if contacts != [f"body.contact_{i}" for i in range(1, 5)]:
                opts["contacts"] = contacts
            if study.data["study"].get("until_settled"):  # the duration is the cap (metrics' attractors)
                a = study.analysis()
                opts["stop_when_settled"] = {"n_strides": a["n_strides"], "tol_rad": a["tol_rad"],
                                             "after_s": a["skip_s"],
                                             "min_s": float(study.data["study"].get("settle_min_s", 0.0))}
                if a["delta_13_reading"] != "after_reset":  # the default leaves the rule (and identity) as it was
                    opts["stop_when_settled"]["reading"] = a["delta_13_reading"]
        out.append(ObserverSpec(o["type"], opts))
    if "body" in study.system.units and records_motion(study, d):
        out.append(ObserverSpec(MOTION_RECORDER, {"every_steps": int(rec.get("motion_every_steps", 20))}))
    return tuple(out)


def check_measured_angles(study, d: Draft) -> None:
    """A controller told to take its landing position from the measured tip (landing_position = 1)
    needs the body's joint angles on its inputs theta_i_j (system.toml connects them optionally)."""
    if int(d.params.get("controller", {}).get("landing_position", 0) or 0) != 1:
        return
    fed = {c.dst for c in study.system.connections}
    missing = [f"controller.theta_{i}_{j}" for i in (1, 2, 3, 4) for j in (1, 2)
               if f"controller.theta_{i}_{j}" not in fed]
    if missing:
        raise StudyError(study.path, "controller.landing_position", f"1 (the measured tip) needs the body's joint angles "
                                                                    f"on {', '.join(missing[:2])}, …: nothing feeds them "
                                                                    f"(does the controller have these inputs?)")


def run_config(study, index: int, d: Draft) -> RunConfig:
    s = study.data["study"]
    rec = study.data.get("record", {})
    sysd = study.system
    check_measured_angles(study, d)
    units = tuple(UnitSpec(n, type=u.type, fmu=str(u.fmu_path) if u.fmu_path else "", parameters=d.params[n])
                  for n, u in sysd.units.items())
    meta = dict(d.meta)
    meta.update({f"sweep.{k}": v for k, v in d.sweep.items()})
    return RunConfig(study=study.name, index=index, steps=d.steps, step_size_s=float(s.get("step_size_s", 1e-4)),
                     scheme=s.get("scheme", "gauss-seidel"), units=units, connections=tuple(sysd.connections),
                     order=tuple(sysd.order), schedule=tuple(d.schedule), ramps=tuple(d.ramps),
                     record=Record(tuple(rec.get("timeseries", DEFAULT_TIMESERIES)), int(rec.get("every_steps", 100))),
                     observers=observer_specs(study, d), meta=meta, info=d.info)


class DraftKind(Kind):
    """A kind whose runs are drafts from the study's base draft (every kind of quadruped.study.kinds)."""

    def configs(self, study) -> list[RunConfig]:
        return [run_config(study, k, d) for k, d in enumerate(self.drafts(study, base_draft(study)))]

    @abstractmethod
    def drafts(self, study, base: Draft) -> list[Draft]:
        """The study's runs as drafts, in the order of the file's lists."""


class NestableKind(DraftKind):
    """A kind whose table can also be the inner study of a nested one (a ramp, a return map)."""

    def drafts(self, study, base: Draft) -> list[Draft]:
        if self.table not in study.data:
            raise StudyError(study.path, f"[{self.table}]", f"a {self.name} study needs a [{self.table}] table")
        return self.table_drafts(study, base, study.data[self.table], self.table)

    @abstractmethod
    def table_drafts(self, study, base: Draft, table: dict, where: str) -> list[Draft]:
        """The runs of ``table`` (the study's [ramp] or [return_map]) from ``base``; ``where`` names the
        table in errors."""
