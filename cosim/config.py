"""Typed run configuration: everything one run needs, as frozen dataclasses with to_dict/from_dict.

A :class:`RunConfig` names its units (a Python class by import path, or an FMU file), their
parameters, the connections, the step and scheme, the parameter schedule (events and linear
ramps), what is recorded, and the observers to attach (by import path). It says nothing about
any application: the quadruped study kinds (cosim's users) expand their study files into
RunConfigs, and :mod:`cosim.run` executes one.

Its canonical dict (``to_dict``) is what the run's identity hashes (cosim.identity), apart from
file paths: an FMU counts by its sha256.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Mapping

from .system import Connection


def _freeze(m: Mapping | None) -> dict:
    return dict(sorted((m or {}).items()))


@dataclass(frozen=True)
class UnitSpec:
    """One unit: ``type`` ("module:Class", a cosim.unit.Unit subclass built as ``Class(name)``) or
    ``fmu`` (the path of an FMI 2.0 co-simulation FMU, with its ``fmu_sha256``)."""

    name: str
    type: str = ""
    fmu: str = ""
    fmu_sha256: str = ""
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if bool(self.type) == bool(self.fmu):
            raise ValueError(f"unit '{self.name}': give exactly one of type (an import path) or fmu (a file)")
        object.__setattr__(self, "parameters", _freeze(self.parameters))

    def to_dict(self) -> dict:
        return {"name": self.name, "type": self.type, "fmu": self.fmu, "fmu_sha256": self.fmu_sha256,
                "parameters": dict(self.parameters)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "UnitSpec":
        return cls(d["name"], d.get("type", ""), d.get("fmu", ""), d.get("fmu_sha256", ""),
                   dict(d.get("parameters", {})))


@dataclass(frozen=True)
class ScheduleEvent:
    """At integer step ``step``, set ``values`` on ``unit``; ``record`` are the values observers see
    (e.g. the swept quantity, when it is not the parameter itself)."""

    step: int
    unit: str
    values: Mapping[str, float]
    record: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "values", _freeze(self.values))
        object.__setattr__(self, "record", _freeze(self.record))

    def to_dict(self) -> dict:
        return {"step": self.step, "unit": self.unit, "values": dict(self.values), "record": dict(self.record)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "ScheduleEvent":
        return cls(int(d["step"]), d["unit"], dict(d["values"]), dict(d.get("record", {})))


@dataclass(frozen=True)
class Ramp:
    """A linear ramp of a value from ``start`` to ``end`` between two integer steps, applied every
    ``every_steps``: v(n) = start + (end − start)(n − start_step)/(end_step − start_step), so a
    continuous ramp is reproducible bit for bit. The value goes to ``unit.parameter`` directly, or
    through ``via`` ("module:function", called as ``f(v, **via_args) -> {parameter: value}``) when
    the swept quantity is not itself a parameter. Observers see it as ``record_key``."""

    unit: str
    parameter: str
    start_step: int
    end_step: int
    start: float
    end: float
    every_steps: int
    record_key: str
    via: str = ""
    via_args: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "via_args", _freeze(self.via_args))

    def value(self, n: int) -> float:
        frac = (n - self.start_step) / (self.end_step - self.start_step)
        return self.start + (self.end - self.start) * frac

    def to_dict(self) -> dict:
        d = asdict(self)
        d["via_args"] = dict(self.via_args)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "Ramp":
        return cls(**{f.name: d[f.name] for f in fields(cls) if f.name in d})


@dataclass(frozen=True)
class ObserverSpec:
    """An observer to attach, by import path ("module:Class"), built as ``Class(**options)``."""

    type: str
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "options", _freeze(self.options))

    def to_dict(self) -> dict:
        return {"type": self.type, "options": dict(self.options)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "ObserverSpec":
        return cls(d["type"], dict(d.get("options", {})))


@dataclass(frozen=True)
class Record:
    """Time series to record: 'unit.variable' names, every ``every_steps`` steps."""

    timeseries: tuple[str, ...] = ()
    every_steps: int = 100

    def to_dict(self) -> dict:
        return {"timeseries": list(self.timeseries), "every_steps": self.every_steps}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Record":
        return cls(tuple(d.get("timeseries", ())), int(d.get("every_steps", 100)))


@dataclass(frozen=True)
class RunConfig:
    """One run, completely. ``meta`` holds the application's flat description of the run (scalars;
    they become columns of runs.parquet); ``info`` holds structured application data kept in the
    manifest (e.g. a staircase's levels)."""

    study: str
    index: int
    steps: int
    step_size_s: float
    scheme: str
    units: tuple[UnitSpec, ...]
    connections: tuple[Connection, ...]
    order: tuple[str, ...]
    schedule: tuple[ScheduleEvent, ...] = ()
    ramps: tuple[Ramp, ...] = ()
    record: Record = Record()
    observers: tuple[ObserverSpec, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "meta", _freeze(self.meta))
        object.__setattr__(self, "info", dict(self.info))

    # ---- access -----------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        return self.steps * self.step_size_s

    def unit(self, name: str) -> UnitSpec:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)

    def unit_names(self) -> list[str]:
        return [u.name for u in self.units]

    def tunable(self) -> dict[str, set[str]]:
        """Parameters that change while the run runs (so they must be tunable)."""
        out: dict[str, set[str]] = {}
        for e in self.schedule:
            if e.step > 0:
                out.setdefault(e.unit, set()).update(e.values)
        for r in self.ramps:
            out.setdefault(r.unit, set()).add(r.parameter)
        return out

    def with_units(self, units: tuple[UnitSpec, ...]) -> "RunConfig":
        return replace(self, units=units)

    # ---- dicts ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"study": self.study, "index": self.index, "steps": self.steps, "step_size_s": self.step_size_s,
                "scheme": self.scheme, "units": [u.to_dict() for u in self.units],
                "connections": [c.to_dict() for c in self.connections], "order": list(self.order),
                "schedule": [e.to_dict() for e in self.schedule], "ramps": [r.to_dict() for r in self.ramps],
                "record": self.record.to_dict(), "observers": [o.to_dict() for o in self.observers],
                "meta": dict(self.meta), "info": dict(self.info)}

    def identity_dict(self) -> dict:
        """to_dict without the FMU paths (an FMU counts by content) and without the run's index."""
        d = self.to_dict()
        for u in d["units"]:
            u.pop("fmu")
        d.pop("index")
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "RunConfig":
        return cls(d["study"], int(d["index"]), int(d["steps"]), float(d["step_size_s"]), d["scheme"],
                   tuple(UnitSpec.from_dict(u) for u in d["units"]),
                   tuple(Connection.from_dict(c) for c in d["connections"]), tuple(d["order"]),
                   tuple(ScheduleEvent.from_dict(e) for e in d.get("schedule", ())),
                   tuple(Ramp.from_dict(r) for r in d.get("ramps", ())), Record.from_dict(d.get("record", {})),
                   tuple(ObserverSpec.from_dict(o) for o in d.get("observers", ())), dict(d.get("meta", {})),
                   dict(d.get("info", {})))
