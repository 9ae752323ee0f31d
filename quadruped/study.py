"""Study files (TOML): parse, validate, and expand into typed run configurations (cosim.config).

Three steps, each with its own errors naming the file and the field:

1. **parse** (:func:`parse_study`): TOML, the schema of every table and key ([quick.*] included),
   finite numbers;
2. **validate** (:func:`load_study`): the system (units named in the study or the default
   quadruped system of ``system.toml``; FMUs found or built), the values (whole numbers of steps,
   sweep ranges, durations), for the full study and its quick variant alike;
3. **expand**: one :class:`cosim.config.RunConfig` per run, in the order of the file's lists.

A study names its units in ``[units.NAME]`` (``type = "module:Class"`` or ``fmu = "..."``), or in
the short form ``[NAME]``; their parameters in ``[NAME.parameters]``. ``[[connections]]`` adds
connections (one into an input that the default system already feeds replaces that one); a study
that adds units gives ``[study] order``.
"""
from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from cosim.errors import CosimError
from cosim.config import ObserverSpec, Ramp, Record, RunConfig, ScheduleEvent, UnitSpec
from cosim.system import Connection

from . import builtins as B
from . import parameters as P
from .paper import TWO_PI, initial_phases, stance_duration

KINDS = ("single", "grid", "ramp", "return_map", "nested", "sensitivity", "calibrate")
#: kinds whose runs are evaluations of parameter sets (quadruped.identify)
IDENTIFY_KINDS = ("sensitivity", "calibrate")
SYSTEM_FILE = Path(__file__).with_name("system.toml")

#: Longest run accepted without ``--allow-long`` (simulated s): 6e6 steps at 0.1 ms, about 15 min of one
#: core; a longer duration is usually a typo (and a time series of it may not fit in memory).
MAX_RUN_DURATION_S = 600.0
#: The macro step at which the body's stability is established over its documented parameter ranges
#: (docs/body.md, "Stability": at 1e-4 s with K_TL <= 3e6 N/m, D_TL <= 600 N s/m, sigma <= 1 N m s/rad;
#: the defaults diverge from 3e-4 s on, stiff legs from 2e-4 s); a larger step is warned about.
BODY_STABLE_STEP_S = 1e-4
#: The swept quantities that are not parameters of a unit: name -> (unit parameter set, meaning)
VIRTUAL = {"controller.beta": ("T_st", "duty factor β = T_st/(T_sw + T_st) (Eq. 3), set through T_st")}

NUM = (int, float)
_UNIT_KEYS = {"type": str, "fmu": str, "parameters": dict, "contract": str}
_SCHEMA: dict[str, dict[str, type | tuple]] = {
    "study": {"name": str, "kind": str, "duration_s": NUM, "step_size_s": NUM, "scheme": str, "description": str,
              "order": list, "system": str},
    "initial": {"delta_13": NUM, "phi_1": NUM},
    "record": {"timeseries": list, "every_steps": int, "min_off_s": NUM},
    "analysis": {"n_strides": int, "tol_rad": NUM, "skip_s": NUM, "bandwidth_rad": NUM},
    "grid": {"parameters": dict, "initial_delta_13": list},
    "ramp": {"parameter": str, "up": list, "down": list, "mode": str, "step": NUM, "dwell_s": NUM,
             "rate_per_s": NUM, "settle_s": NUM, "initial_delta_13": list},
    "return_map": {"parameter": str, "values": list, "clamp_delta_13": list, "clamp_gain": NUM, "clamp_s": NUM,
                   "release_s": NUM, "transient_initial_delta_13": list, "transient_s": NUM},
    "nested": {"inner": str, "parameters": dict},
    "sensitivity": {"method": str, "trajectories": int, "levels": int, "seed": int, "parameters": dict,
                    "metrics": (dict, str)},
    "calibrate": {"sampler": str, "trials": int, "batch": int, "seed": int, "parameters": dict,
                  "targets": (dict, str)},
}
_CONNECTION_KEYS = {"from": str, "to": str, "convert": str, "limbs": list, "joints": list}

DEFAULT_TIMESERIES = ["body.x_1", "body.x_3", "body.euler_1", "body.euler_2", "body.theta_w",
                      "body.contact_1", "body.contact_2", "body.contact_3", "body.contact_4",
                      "controller.phase_1", "controller.phase_2", "controller.phase_3", "controller.phase_4"]


class StudyError(CosimError):
    """A problem in a study file: names the file and the field."""

    def __init__(self, path: str | Path, fld: str, message: str):
        self.path, self.field, self.message = str(path), fld, message
        super().__init__(f"{path}: {fld}: {message}" if fld else f"{path}: {message}")


# ---------------------------------------------------------------- the system a study runs

@dataclass
class UnitDef:
    name: str
    type: str = ""
    fmu_ref: str = ""
    fmu_path: Path | None = None
    contract: str = ""
    parameters: dict[str, float] = field(default_factory=dict)


@dataclass
class SystemDef:
    units: dict[str, UnitDef]
    connections: list[Connection]
    order: list[str]
    observers: list[dict]


def _expand_connection(c: dict) -> list[Connection]:
    """A connection table; ``limbs``/``joints`` expand the ``{i}``/``{j}`` in its names."""
    out = []
    for i in c.get("limbs", [None]):
        for j in c.get("joints", [None]):
            fmt = {"i": i, "j": j}
            out.append(Connection(c["from"].format(**fmt), c["to"].format(**fmt), c.get("convert")))
    return out


@lru_cache(maxsize=8)
def _system_data(path: str) -> dict:
    return tomllib.loads(Path(path).read_text(encoding="utf-8"))


def quadruped_connections() -> list[Connection]:
    """The default system's connections: contact flags to the controller, joint targets to the body."""
    return list(default_system().connections)


def default_system(path: Path = SYSTEM_FILE) -> SystemDef:
    """A system file (default: the quadruped's system.toml), FMUs not yet resolved."""
    d = _system_data(str(path))
    units = {n: UnitDef(n, u.get("type", ""), u.get("fmu", ""), None, u.get("contract", ""))
             for n, u in d.get("units", {}).items()}
    conns = [c for t in d.get("connections", []) for c in _expand_connection(t)]
    return SystemDef(units, conns, list(d.get("order", list(units))), [dict(o) for o in d.get("observers", [])])


def base_system(p: Path, data: dict) -> SystemDef:
    """The system a study starts from: ``[study] system`` = "default" (the quadruped), "empty" (nothing:
    the study names every unit), or a system file (relative to the study file)."""
    which = data.get("study", {}).get("system", "default")
    if which == "default":
        return default_system()
    if which == "empty":
        return SystemDef({}, [], [], [])
    f = Path(which) if Path(which).is_absolute() else p.parent / which
    if not f.is_file():
        raise StudyError(p, "study.system", f"system file not found: {f}")
    try:
        return default_system(f)
    except (tomllib.TOMLDecodeError, KeyError, TypeError) as e:
        raise StudyError(p, "study.system", f"{f}: not a system file ({e})") from None


# ---------------------------------------------------------------- step 1: parse

def _type_name(want) -> str:
    return want.__name__ if isinstance(want, type) else "/".join(t.__name__ for t in want)


def _check_keys(path: Path, where: str, table: dict, schema: dict) -> None:
    for key, v in table.items():
        want = schema.get(key)
        if want is None:
            raise StudyError(path, f"{where}.{key}", f"unknown field; expected one of {', '.join(schema)}")
        if not isinstance(v, want) or isinstance(v, bool) and want is not bool:
            raise StudyError(path, f"{where}.{key}", f"must be {_type_name(want)}, got {type(v).__name__} {v!r}")


def _unit_names(data: dict) -> set[str]:
    which = data.get("study", {}).get("system", "default") if isinstance(data.get("study"), dict) else "default"
    default = set(default_system().units) if which == "default" else set()
    return default | set(data.get("units", {}))


def _check_schema(path: Path, data: dict, prefix: str = "", units: set[str] | None = None) -> None:
    """Every table and key is known and has the right type; ``[quick.*]`` by the same schema."""
    units = units if units is not None else _unit_names(data)
    for table, value in data.items():
        where = f"{prefix}{table}"
        if prefix == "" and table == "quick":
            if not isinstance(value, dict):
                raise StudyError(path, "quick", "must be a table")
            if "quick" in value or "units" in value or "connections" in value:
                bad = next(k for k in ("quick", "units", "connections") if k in value)
                raise StudyError(path, f"[quick.{bad}]", "a quick variant changes values, not the system")
            _check_schema(path, value, "quick.", units)
            continue
        if table == "units" and not prefix:
            if not isinstance(value, dict):
                raise StudyError(path, "units", "must be a table of units")
            for name, u in value.items():
                if not isinstance(u, dict):
                    raise StudyError(path, f"units.{name}", "must be a table")
                _check_keys(path, f"units.{name}", u, _UNIT_KEYS)
                if bool(u.get("type")) == bool(u.get("fmu")):
                    raise StudyError(path, f"units.{name}", "needs exactly one of type = 'module:Class' or "
                                                            "fmu = 'path.fmu'")
            continue
        if table == "connections" and not prefix:
            if not isinstance(value, list):
                raise StudyError(path, "connections", "must be an array of tables [[connections]]")
            for k, c in enumerate(value):
                if not isinstance(c, dict):
                    raise StudyError(path, f"connections[{k}]", "must be a table")
                _check_keys(path, f"connections[{k}]", c, _CONNECTION_KEYS)
                for key in ("from", "to"):
                    if key not in c:
                        raise StudyError(path, f"connections[{k}].{key}", "missing")
            continue
        if table in units:
            if not isinstance(value, dict):
                raise StudyError(path, where, "must be a table")
            _check_keys(path, where, value, _UNIT_KEYS if not prefix else {"parameters": dict})
            for k, v in value.get("parameters", {}).items():
                if isinstance(v, bool) or not isinstance(v, NUM):
                    raise StudyError(path, f"{where}.parameters.{k}", f"must be a number, got {v!r}")
            continue
        if table not in _SCHEMA:
            known = list(_SCHEMA) + sorted(units) + (["units", "connections", "quick"] if not prefix else [])
            raise StudyError(path, f"[{where}]", f"unknown table; expected one of {', '.join(known)}")
        if not isinstance(value, dict):
            raise StudyError(path, where, "must be a table")
        if table == "initial" and "phase_1" in value:
            raise StudyError(path, f"{where}.phase_1", "renamed to phi_1 (the initial phase φ_1 of limb 1, rad); "
                                                     "phase_1 is the controller's output")
        _check_keys(path, where, value, _SCHEMA[table])
    _check_finite(path, data, prefix)


def _check_finite(path: Path, obj, where: str) -> None:
    """No NaN or infinity anywhere (TOML allows both): each is named by its key."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_finite(path, v, f"{where}.{k}" if where and not where.endswith(".") else f"{where}{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _check_finite(path, v, f"{where}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise StudyError(path, where, f"must be a finite number, got {obj!r}")


def _read_text(p: Path) -> str:
    try:
        return p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise StudyError(p, "", f"not a UTF-8 text file (byte 0x{e.object[e.start]:02x} at position {e.start}); "
                                f"save it as UTF-8") from None
    except IsADirectoryError:
        raise StudyError(p, "", "is a folder, not a study file") from None
    except OSError as e:
        raise StudyError(p, "", f"cannot read the study file ({e.strerror})") from None


def parse_study(path: str | Path, text: str | None = None) -> tuple[Path, str, dict]:
    """Step 1: the file's TOML, schema-checked (every table, [quick.*] included)."""
    p = Path(path)
    if text is None:
        if not p.exists():
            raise StudyError(p, "", "study file not found")
        text = _read_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(p, "", f"not valid TOML: {e}") from None
    _check_schema(p, data)
    if "study" not in data:
        raise StudyError(p, "[study]", "missing; a study needs at least [study] with a duration_s")
    return p, text, data


# ---------------------------------------------------------------- step 2: validate

#: tables whose keys a quick variant replaces whole (its axes, parameter box, metrics, targets)
_REPLACED_WHOLE = {"grid": ("parameters",), "nested": ("parameters",),
                   "sensitivity": ("parameters", "metrics"), "calibrate": ("parameters", "targets")}


def _deep_merge(a: dict, b: dict, depth: int = 0, table: str = "") -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        whole = depth == 1 and k in _REPLACED_WHOLE.get(table, ())
        if isinstance(v, dict) and isinstance(out.get(k), dict) and not whole:
            out[k] = _deep_merge(out[k], v, depth + 1, k if depth == 0 else table)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _steps(path: Path, fld: str, seconds: float, h: float, minimum: int = 0) -> int:
    """A duration as an integer number of steps; it must be a whole number of steps (time is n·h)."""
    n = seconds / h
    k = int(round(n))
    if abs(n - k) > 1e-9 * max(1.0, abs(n)):
        raise StudyError(path, fld, f"{seconds!r} s is not a whole number of steps of step_size_s = {h!r} s "
                                    f"({n:.6g} steps); use e.g. {k * h:.10g} s")
    if k < minimum:
        raise StudyError(path, fld, f"{seconds!r} s is shorter than {minimum} step(s) of {h!r} s")
    return k


def _resolve_fmu(p: Path, fld: str, ref: str) -> Path:
    if B.is_builtin(ref):
        try:
            return B.ensure_builtin(ref)
        except ValueError as e:
            raise StudyError(p, fld, str(e)) from None
    f = Path(ref)
    return f if f.is_absolute() else (p.parent / f).resolve()


def resolve_system(p: Path, data: dict) -> SystemDef:
    """The study's system: its base system (the quadruped's by default) with the study's units,
    connections and order."""
    sysd = base_system(p, data)
    base_units = set(sysd.units)
    declared = dict(data.get("units", {}))
    for name in list(sysd.units) + list(declared):
        short = data.get(name, {})
        for key in ("type", "fmu"):
            if key in short:
                declared.setdefault(name, {})
                declared[name] = {**declared[name], **{k: v for k, v in short.items() if k in ("type", "fmu")}}
    for name, u in declared.items():
        old = sysd.units.get(name)
        contract = u.get("contract", old.contract if old else "")
        if "type" in u and "fmu" in u:
            raise StudyError(p, f"units.{name}", "give either type or fmu, not both")
        sysd.units[name] = UnitDef(name, u.get("type", ""), u.get("fmu", ""), None, contract)
    for name, u in sysd.units.items():
        params = dict(data.get("units", {}).get(name, {}).get("parameters", {}))
        params.update(data.get(name, {}).get("parameters", {}))
        u.parameters = {k: float(v) if not isinstance(v, bool) else v for k, v in params.items()}
        if u.fmu_ref:
            fld = f"{name}.fmu" if "fmu" in data.get(name, {}) else f"units.{name}.fmu"
            u.fmu_path = _resolve_fmu(p, fld, u.fmu_ref)
            if not u.fmu_path.is_file():
                raise StudyError(p, fld, f"FMU file not found: {u.fmu_path}")
    extra = [c for t in data.get("connections", []) for c in _expand_connection(t)]
    if extra:
        fed = {c.dst for c in extra}
        sysd.connections = [c for c in sysd.connections if c.dst not in fed] + extra
    added = [n for n in sysd.units if n not in base_units]
    order = data["study"].get("order")
    if order is not None:
        if sorted(order) != sorted(sysd.units):
            raise StudyError(p, "study.order", f"must list every unit once: {', '.join(sysd.units)}; got {order!r}")
        sysd.order = list(order)
    elif added and len(sysd.units) > len(added):
        raise StudyError(p, "study.order", f"the study adds unit(s) {', '.join(added)}: give the stepping order, "
                                           f"e.g. order = {list(sysd.order[:1]) + added + sysd.order[1:]!r}")
    elif added:
        sysd.order = list(sysd.units)  # an empty base: the order in which the study names its units
    return sysd


def _check_study_table(p: Path, data: dict) -> None:
    s = data["study"]
    if s.get("kind", "single") not in KINDS:
        raise StudyError(p, "study.kind", f"unknown kind {s.get('kind')!r}; expected one of {', '.join(KINDS)}")
    if "duration_s" not in s and s.get("kind", "single") in ("single", "grid"):
        raise StudyError(p, "study.duration_s", "missing")
    h = s.get("step_size_s", 1e-4)
    if not h > 0:
        raise StudyError(p, "study.step_size_s", f"must be > 0, got {h!r}")
    if "duration_s" in s:
        if not s["duration_s"] > 0:
            raise StudyError(p, "study.duration_s", f"must be > 0, got {s['duration_s']!r}")
        _steps(p, "study.duration_s", float(s["duration_s"]), float(h), 1)
    if s.get("scheme", "gauss-seidel") not in ("gauss-seidel", "jacobi"):
        raise StudyError(p, "study.scheme", f"must be 'gauss-seidel' or 'jacobi', got {s['scheme']!r}")
    rec = data.get("record", {})
    for i, name in enumerate(rec.get("timeseries", [])):
        if not isinstance(name, str) or name.count(".") != 1 or not all(name.split(".")):
            raise StudyError(p, f"record.timeseries[{i}]", f"must be 'unit.variable', got {name!r}")
    if rec.get("every_steps", 1) < 1:
        raise StudyError(p, "record.every_steps", f"must be >= 1, got {rec['every_steps']!r}")
    if "min_off_s" in rec:
        if rec["min_off_s"] < 0:
            raise StudyError(p, "record.min_off_s", f"must be >= 0, got {rec['min_off_s']!r}")
        _steps(p, "record.min_off_s", float(rec["min_off_s"]), float(h))
    a = data.get("analysis", {})
    if "n_strides" in a and a["n_strides"] < 2:
        raise StudyError(p, "analysis.n_strides", f"must be >= 2, got {a['n_strides']!r}")
    for key in ("tol_rad", "bandwidth_rad"):
        if key in a and not a[key] > 0:
            raise StudyError(p, f"analysis.{key}", f"must be > 0, got {a[key]!r}")
    if "skip_s" in a and a["skip_s"] < 0:
        raise StudyError(p, "analysis.skip_s", f"must be >= 0, got {a['skip_s']!r}")


def _warnings(data: dict) -> list[str]:
    """Accepted but suspicious values, said out loud."""
    out = []
    h = float(data["study"].get("step_size_s", 1e-4))
    if h > BODY_STABLE_STEP_S and "body" in _unit_names(data):
        out.append(f"study.step_size_s = {h!r} s is above {BODY_STABLE_STEP_S:g} s, the step at which the "
                   f"body's explicit RK4 is known to be stable (docs/body.md, Stability: the defaults diverge "
                   f"from 3e-4 s, stiff legs from 2e-4 s): runs may diverge")
    deltas = []
    ini = data.get("initial", {})
    if "delta_13" in ini:
        deltas.append(("initial.delta_13", ini["delta_13"]))
    for table in ("grid", "ramp"):
        for i, v in enumerate(data.get(table, {}).get("initial_delta_13", []) or []):
            deltas.append((f"{table}.initial_delta_13[{i}]", v))
    for i, v in enumerate(data.get("return_map", {}).get("transient_initial_delta_13", []) or []):
        deltas.append((f"return_map.transient_initial_delta_13[{i}]", v))
    for fld, v in deltas:
        if isinstance(v, NUM) and not 0 <= v < TWO_PI:
            out.append(f"{fld} = {v!r} rad is outside [0, 2π): it is used as {v % TWO_PI:.6g} rad (Eq. 5)")
    return out


@dataclass
class Study:
    path: Path
    text: str
    data: dict
    quick: bool = False
    warnings: list[str] = field(default_factory=list)
    system: SystemDef | None = None
    #: parameters fixed in every run ("unit.name", composites, controller.beta): an evaluation's parameter set
    fixed: dict[str, Any] = field(default_factory=dict)
    _runs: list[RunConfig] | None = None

    @property
    def name(self) -> str:
        return self.data["study"].get("name", self.path.stem)

    @property
    def kind(self) -> str:
        return self.data["study"].get("kind", "single")

    @property
    def controller_fmu(self) -> str:
        u = self.system.units.get("controller") if self.system else None
        return u.fmu_ref if u else ""

    def fmu_path(self, unit: str = "controller") -> Path | None:
        return self.system.units[unit].fmu_path

    def runs(self) -> list[RunConfig]:
        if self._runs is None:
            self._runs = expand(self)
        return self._runs

    def analysis(self) -> dict[str, float]:
        """The [analysis] options with their defaults (used by the report and analysis)."""
        a = self.data.get("analysis", {})
        return {"n_strides": int(a.get("n_strides", 10)), "tol_rad": float(a.get("tol_rad", 0.05)),
                "skip_s": float(a.get("skip_s", 0.0)), "bandwidth_rad": float(a.get("bandwidth_rad", 0.15))}


def load_study(path: str | Path, quick: bool = False, allow_long: bool = False, text: str | None = None) -> Study:
    """Parse, validate and expand a study file; ``quick`` applies its [quick] overrides.

    Everything is checked before the first step, whichever variant is asked for: the schema of
    every table including ``[quick.*]``, finiteness, whole numbers of steps, the system, the kind's
    own table and its expansion, for the full study and for its quick variant."""
    p, text, data = parse_study(path, text)
    if quick and "quick" not in data:
        raise StudyError(p, "[quick]", "this study has no quick variant")
    chosen = None
    for q in [False] + ([True] if "quick" in data else []):
        d = _deep_merge(data, data["quick"]) if q else copy.deepcopy(data)
        d.pop("quick", None)
        try:
            _check_study_table(p, d)
            study = Study(p, text, d, q, warnings=_warnings(d), system=resolve_system(p, d))
            _check_durations(p, study.runs(), allow_long)
        except StudyError as e:
            if q and not quick:  # checked although not asked for: say which variant
                raise StudyError(p, f"[quick] variant: {e.field}", e.message) from None
            raise
        if q == quick:
            chosen = study
    return chosen


def _check_durations(p: Path, runs: list[RunConfig], allow_long: bool) -> None:
    for r in runs:
        t = r.duration_s
        if t > MAX_RUN_DURATION_S and not allow_long:
            raise StudyError(p, "study.duration_s" if r.meta.get("kind") in ("single", "grid") else
                             str(r.meta.get("kind")), f"run {r.index} lasts {t:g} s of simulated time, more than the "
                                                      f"maximum of {MAX_RUN_DURATION_S:g} s; give --allow-long if "
                                                      f"you mean it")
        if r.record.timeseries:
            rows = r.steps // r.record.every_steps + 1
            gib = rows * (len(r.record.timeseries) + 1) * 8 / 2 ** 30
            if gib > 2.0:
                raise StudyError(p, "record.every_steps", f"run {r.index} would record {rows} time-series rows "
                                                          f"({gib:.1f} GiB); record less often")


# ---------------------------------------------------------------- step 3: expand

@dataclass
class _Draft:
    """A run under construction (mutable); becomes a frozen RunConfig at the end of expansion."""

    params: dict[str, dict[str, Any]]
    steps: int
    schedule: list[ScheduleEvent] = field(default_factory=list)
    ramps: list[Ramp] = field(default_factory=list)
    sweep: dict[str, float] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def copy(self) -> "_Draft":
        return copy.deepcopy(self)

    def set(self, unit: str, values: dict) -> None:
        self.params[unit] = dict(sorted({**self.params[unit], **values}.items()))


def _fmu_start(path: Path | None, name: str) -> float | None:
    if path is None:
        return None
    from cosim.fmu_unit import read_fmu_description, variables_from_description
    v = variables_from_description(read_fmu_description(path)).get(name)
    return None if v is None or v.start is None else float(v.start)


def _swing_duration(study: Study, d: _Draft) -> float:
    """T_sw for β: the study's, else the controller FMU's start value (one rule, Eq. 3)."""
    if "T_sw" in d.params.get("controller", {}):
        return float(d.params["controller"]["T_sw"])
    t = _fmu_start(study.system.units["controller"].fmu_path, "T_sw")
    if t is None:
        raise StudyError(study.path, "controller.parameters.T_sw", "a β sweep needs the controller's T_sw")
    return t


def _split(study: Study, fld: str, name: str, composite: bool = False) -> tuple[str, str]:
    """'unit.name' of a parameter (or, where ``composite``, of a composite parameter, quadruped.parameters)."""
    units = study.system.units
    if composite and isinstance(name, str) and P.is_composite(name):
        return tuple(name.split("."))  # type: ignore[return-value]
    if not isinstance(name, str) or name.count(".") != 1 or name.split(".")[0] not in units:
        extra = f", or a composite: {', '.join(P.COMPOSITES)}" if composite else ""
        raise StudyError(study.path, fld, f"must be 'UNIT.NAME' with UNIT one of {', '.join(units)}{extra}, "
                                          f"got {name!r}")
    if P.is_composite(name):
        raise StudyError(study.path, fld, f"{name} is a composite parameter: it cannot be swept here (only in "
                                          f"grid, nested, sensitivity and calibrate studies)")
    return tuple(name.split("."))  # type: ignore[return-value]


def _values(path: Path, fld: str, full: str, xs) -> list:
    """A sweep's values: numbers, or for a categorical composite the names of its choices."""
    if P.is_composite(full) and P.COMPOSITES[full].choices:
        if not isinstance(xs, list) or not xs or any(x not in P.COMPOSITES[full].choices for x in xs):
            raise StudyError(path, fld, f"must be a non-empty list of {', '.join(P.COMPOSITES[full].choices)}, "
                                        f"got {xs!r}")
        return list(xs)
    return _numbers(path, fld, xs)


def _numbers(path: Path, fld: str, xs, n: int | None = None, allow_empty: bool = False) -> list[float]:
    if not isinstance(xs, list) or (not xs and not allow_empty) or any(isinstance(x, bool) or not isinstance(x, NUM)
                                                                     for x in xs):
        raise StudyError(path, fld, f"must be a non-empty list of numbers, got {xs!r}")
    if n is not None and len(xs) != n:
        raise StudyError(path, fld, f"must have exactly {n} numbers [from, to], got {xs!r}")
    return [float(x) for x in xs]


def _assign(study: Study, d: _Draft, unit: str, name: str, value: float) -> dict:
    """Parameter values to set for one swept value (the virtual β maps to T_st, Eq. 3)."""
    if f"{unit}.{name}" == "controller.beta":
        return {"T_st": stance_duration(value, _swing_duration(study, d))}
    return {name: value}


def _check_swept_values(p: Path, fld: str, unit: str, name: str, values: list[float]) -> None:
    """Values a sweep gives a virtual parameter must be meaningful (the units check their own)."""
    if f"{unit}.{name}" == "controller.beta":
        for v in values:
            if not 0 < v < 1:
                raise StudyError(p, fld, f"duty factor β = {v!r} must lie strictly between 0 and 1 "
                                         f"(T_st = β T_sw/(1 − β), Eq. 3)")


def _with_initial(study: Study, d: _Draft, delta_13: float | None) -> _Draft:
    d = d.copy()
    if delta_13 is not None:
        d.set("controller", initial_phases(delta_13, study.data.get("initial", {}).get("phi_1", math.pi)))
        d.meta["initial_delta_13"] = float(delta_13)
    return d


def _set_fixed(study: Study, d: _Draft, unit: str, name: str, value) -> None:
    full = f"{unit}.{name}"
    if P.is_composite(full):
        for u, values in P.expand(full, value).items():
            if u not in d.params:
                raise StudyError(study.path, full, f"sets parameters of unit '{u}', which this study does not have")
            d.set(u, values)
        d.sweep[full] = value if isinstance(value, str) else float(value)
        return
    d.set(unit, _assign(study, d, unit, name, value))
    d.sweep[full] = float(value)


def _deltas(study: Study, table: str, key: str) -> list[float | None]:
    v = study.data.get(table, {}).get(key)
    if v is None:
        return [study.data.get("initial", {}).get("delta_13")]
    return _numbers(study.path, f"{table}.{key}", v)


def _base(study: Study) -> _Draft:
    s = study.data["study"]
    h = float(s.get("step_size_s", 1e-4))
    d = _Draft({n: dict(sorted(u.parameters.items())) for n, u in study.system.units.items()},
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
        unit, name = _split(study, f"parameter {full}", full, composite=True)
        v = study.fixed[full]
        if full in VIRTUAL:
            _check_swept_values(study.path, f"parameter {full}", unit, name, [v])
        try:
            _set_fixed(study, d, unit, name, v)
        except ValueError as e:
            raise StudyError(study.path, f"parameter {full}", str(e)) from None
    d.meta.update(kind=study.kind, initial_delta_13=float(ini["delta_13"]) if "delta_13" in ini else None,
                  direction="", sweep_parameter="", clamp_target_delta_13=None, release_t=None,
                  nested_parameter="", nested_value=None)
    return d


def _ramp_runs(study: Study, base: _Draft, rp: dict, where: str) -> list[_Draft]:
    p = study.path
    unit, name = _split(study, f"{where}.parameter", rp.get("parameter"))
    mode = rp.get("mode", "staircase")
    if mode not in ("staircase", "continuous"):
        raise StudyError(p, f"{where}.mode", f"must be 'staircase' or 'continuous', got {mode!r}")
    h = float(study.data["study"].get("step_size_s", 1e-4))
    settle = float(rp.get("settle_s", 10.0))
    if settle < 0:
        raise StudyError(p, f"{where}.settle_s", f"must be >= 0, got {settle!r}")
    s0 = _steps(p, f"{where}.settle_s", settle, h)
    dirs = [(dn_, _numbers(p, f"{where}.{dn_}", rp[dn_], 2)) for dn_ in ("up", "down") if dn_ in rp]
    if not dirs:
        raise StudyError(p, where, "needs 'up = [from, to]' and/or 'down = [from, to]'")
    if mode == "staircase":
        if "rate_per_s" in rp:
            raise StudyError(p, f"{where}.rate_per_s", "applies to mode = 'continuous' only")
        step = float(rp.get("step", 0.1))
        if not step > 0:
            raise StudyError(p, f"{where}.step", f"must be > 0 (the direction comes from 'up'/'down'), got {step!r}")
        dwell = float(rp.get("dwell_s", 5.0))
        if not dwell > 0:
            raise StudyError(p, f"{where}.dwell_s", f"must be > 0, got {dwell!r}")
        dn = _steps(p, f"{where}.dwell_s", dwell, h, 1)
    else:
        for key in ("step", "dwell_s"):
            if key in rp:
                raise StudyError(p, f"{where}.{key}", "applies to mode = 'staircase' only")
        rate = float(rp.get("rate_per_s", 0.01))
        if not rate > 0:
            raise StudyError(p, f"{where}.rate_per_s", f"must be > 0 (the direction comes from 'up'/'down'), "
                                                       f"got {rate!r}")
    runs = []
    key = f"{unit}.{name}"
    for direction, (a, b) in dirs:
        if (b - a) * (1 if direction == "up" else -1) <= 0:
            raise StudyError(p, f"{where}.{direction}", f"[{a}, {b}] does not go {direction}")
        _check_swept_values(p, f"{where}.{direction}", unit, name, [a, b])
        if mode == "staircase":
            if step > abs(b - a) + 1e-12:
                raise StudyError(p, f"{where}.step", f"{step!r} is larger than the range {direction} [{a}, {b}] "
                                                     f"({abs(b - a):g}): only the first level would run")
            n_lv = int(math.floor(abs(b - a) / step + 1e-9)) + 1
            last = a + math.copysign(step * (n_lv - 1), b - a)
            if abs(last - b) > 1e-9 * max(1.0, abs(b)):
                study.warnings.append(f"{where}.step = {step!r} does not divide the range [{a}, {b}]: the "
                                      f"staircase {direction} stops at {round(last, 12)!r}")
        for d13 in _deltas(study, where.split(".")[0], "initial_delta_13"):
            d = _with_initial(study, base, d13)
            d.meta.update(direction=direction, sweep_parameter=key)
            d.set(unit, _assign(study, d, unit, name, a))
            d.schedule = [ScheduleEvent(0, unit, _assign(study, d, unit, name, a), {key: a})]
            levels = [{"start_step": 0, "end_step": s0, "value": a, "settle": True}]
            if mode == "staircase":
                for k in range(n_lv):
                    v = round(a + math.copysign(step * k, b - a), 12)
                    st = s0 + k * dn
                    d.schedule.append(ScheduleEvent(st, unit, _assign(study, d, unit, name, v), {key: v}))
                    levels.append({"start_step": st, "end_step": st + dn, "value": v, "settle": False})
                d.steps = s0 + n_lv * dn
            else:
                # the ramp's end is a whole number of steps; its values are exact at both ends
                n_ramp = max(1, int(round(abs(b - a) / rate / h)))
                if key == "controller.beta":
                    d.ramps = [Ramp(unit, VIRTUAL[key][0], s0, s0 + n_ramp, a, b, 100, key,
                                    via="quadruped.paper:stance_duration_values",
                                    via_args={"T_sw": _swing_duration(study, d)})]
                else:
                    d.ramps = [Ramp(unit, name, s0, s0 + n_ramp, a, b, 100, key)]
                d.steps = s0 + n_ramp
            d.info["levels"] = levels
            runs.append(d)
    return runs


def _return_map_runs(study: Study, base: _Draft, rm: dict, where: str) -> list[_Draft]:
    p = study.path
    unit, name = _split(study, f"{where}.parameter", rm.get("parameter"))
    values = _numbers(p, f"{where}.values", rm.get("values"))
    _check_swept_values(p, f"{where}.values", unit, name, values)
    h = float(study.data["study"].get("step_size_s", 1e-4))
    gain = float(rm.get("clamp_gain", 40.0))
    clamp_s, release_s = float(rm.get("clamp_s", 6.0)), float(rm.get("release_s", 4.0))
    for key, v in (("clamp_gain", gain), ("clamp_s", clamp_s), ("release_s", release_s)):
        if not v > 0:
            raise StudyError(p, f"{where}.{key}", f"must be > 0, got {v!r}")
    rel = _steps(p, f"{where}.clamp_s", clamp_s, h, 1)
    n_release = _steps(p, f"{where}.release_s", release_s, h, 1)
    targets = _numbers(p, f"{where}.clamp_delta_13", rm.get("clamp_delta_13", []), allow_empty=True)
    transients = _numbers(p, f"{where}.transient_initial_delta_13", rm.get("transient_initial_delta_13", []),
                          allow_empty=True)
    if not targets and not transients:
        raise StudyError(p, where, "needs clamp_delta_13 and/or transient_initial_delta_13")
    transient_s = float(rm.get("transient_s", clamp_s + release_s))
    if not transient_s > 0:
        raise StudyError(p, f"{where}.transient_s", f"must be > 0, got {transient_s!r}")
    n_transient = _steps(p, f"{where}.transient_s", transient_s, h, 1)
    runs = []
    for v in values:
        for x in targets:
            d = _with_initial(study, base, x)
            d.sweep = dict(base.sweep)
            _set_fixed(study, d, unit, name, v)
            # Hold Δ13 (and Δ24) at x through the contract's clamp (Eq. 6 terms on limbs 1-3 and 2-4),
            # then release it.
            d.set("controller", {"clamp_gain": gain, "clamp_delta_13": x})
            d.schedule = [ScheduleEvent(rel, "controller", {"clamp_gain": 0.0}, {"clamped": 0.0})]
            d.info["clamp"] = {"target_delta_13": x, "release_step": rel, "gain": gain}
            d.meta.update(clamp_target_delta_13=x, release_t=rel * h)
            d.steps = rel + n_release
            runs.append(d)
        for x in transients:
            d = _with_initial(study, base, x)
            d.sweep = dict(base.sweep)
            _set_fixed(study, d, unit, name, v)
            d.info["clamp"] = {"target_delta_13": None, "release_step": 0, "gain": 0.0}
            d.meta.update(release_t=0.0)
            d.steps = n_transient
            runs.append(d)
    return runs


def _inner_runs(study: Study, base: _Draft, kind: str, table: dict, where: str) -> list[_Draft]:
    if kind == "ramp":
        return _ramp_runs(study, base, table, where)
    if kind == "return_map":
        return _return_map_runs(study, base, table, where)
    raise StudyError(study.path, "nested.inner", f"must be 'ramp' or 'return_map', got {kind!r}")


def _observers(study: Study, d: _Draft) -> tuple[ObserverSpec, ...]:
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
        out.append(ObserverSpec(o["type"], opts))
    return tuple(out)


def _config(study: Study, index: int, d: _Draft) -> RunConfig:
    s = study.data["study"]
    rec = study.data.get("record", {})
    sysd = study.system
    units = tuple(UnitSpec(n, type=u.type, fmu=str(u.fmu_path) if u.fmu_path else "", parameters=d.params[n])
                  for n, u in sysd.units.items())
    meta = dict(d.meta)
    meta.update({f"sweep.{k}": v for k, v in d.sweep.items()})
    return RunConfig(study=study.name, index=index, steps=d.steps, step_size_s=float(s.get("step_size_s", 1e-4)),
                     scheme=s.get("scheme", "gauss-seidel"), units=units, connections=tuple(sysd.connections),
                     order=tuple(sysd.order), schedule=tuple(d.schedule), ramps=tuple(d.ramps),
                     record=Record(tuple(rec.get("timeseries", DEFAULT_TIMESERIES)), int(rec.get("every_steps", 100))),
                     observers=_observers(study, d), meta=meta, info=d.info)


def expand(study: Study) -> list[RunConfig]:
    """Step 3: the study's independent runs, in a fixed order (the order of the file's lists)."""
    p, data = study.path, study.data
    base = _base(study)
    kind = study.kind
    if kind in IDENTIFY_KINDS:  # the evaluations' runs: sub-studies of this one (quadruped.identify)
        from .identify import configs
        return configs(study)
    if kind == "single":
        drafts = [base]
    elif kind == "grid":
        axes = []
        for full, vals in data.get("grid", {}).get("parameters", {}).items():
            unit, name = _split(study, f"grid.parameters.{full}", full, composite=True)
            axes.append((unit, name, _values(p, f"grid.parameters.{full}", full, vals)))
            _check_swept_values(p, f"grid.parameters.{full}", unit, name, axes[-1][2])
        drafts = []
        for d13 in _deltas(study, "grid", "initial_delta_13"):
            combos = [[]]
            for unit, name, vals in axes:
                combos = [c + [(unit, name, v)] for c in combos for v in vals]
            for combo in combos:
                d = _with_initial(study, base, d13)
                for unit, name, v in combo:
                    _set_fixed(study, d, unit, name, v)
                drafts.append(d)
    elif kind in ("ramp", "return_map"):
        if kind not in data:
            raise StudyError(p, f"[{kind}]", f"a {kind} study needs a [{kind}] table")
        drafts = _inner_runs(study, base, kind, data[kind], kind)
    else:  # nested: an inner ramp or return map over a grid of body parameters
        n = data.get("nested", {})
        inner = n.get("inner", "ramp")
        if inner not in data:
            raise StudyError(p, f"[{inner}]", f"a nested study with inner = '{inner}' needs a [{inner}] table")
        drafts = []
        for full, vals in n.get("parameters", {}).items():
            unit, name = _split(study, f"nested.parameters.{full}", full, composite=True)
            nvals = _values(p, f"nested.parameters.{full}", full, vals)
            _check_swept_values(p, f"nested.parameters.{full}", unit, name, nvals)
            for v in nvals:
                b = base.copy()
                _set_fixed(study, b, unit, name, v)
                b.meta.update(nested_parameter=full, nested_value=v)
                drafts += _inner_runs(study, b, inner, data[inner], inner)
        if not drafts:
            raise StudyError(p, "nested.parameters", "needs at least one 'body.NAME' = [values]")
    return [_config(study, k, d) for k, d in enumerate(drafts)]


def study_with_runs(study: Study, runs: list[RunConfig]) -> Study:
    """A copy of ``study`` whose runs are ``runs`` (e.g. with resolved FMU hashes)."""
    return replace(study, _runs=list(runs))
