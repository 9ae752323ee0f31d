"""The system a study runs: its units (by import path or FMU file) and their connections, the
observers, the stepping order. A study starts from a base system (the quadruped's
``quadruped/system.toml`` by default, an empty one, or a system file of its own) and adds or
replaces units and connections."""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from cosim.system import Connection

from .. import builtins as B
from .errors import StudyError

SYSTEM_FILE = Path(__file__).resolve().parent.parent / "system.toml"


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
    #: connections made only where both ends exist (``optional = true`` in a system file): e.g. the
    #: measured joint angles a controller may read for its landing position (docs/cpg.md)
    optional: list[Connection] = field(default_factory=list)


def expand_connection(c: dict) -> list[Connection]:
    """A connection table; ``limbs``/``joints`` expand the ``{i}``/``{j}`` in its names."""
    out = []
    for i in c.get("limbs", [None]):
        for j in c.get("joints", [None]):
            fmt = {"i": i, "j": j}
            out.append(Connection(c["from"].format(**fmt), c["to"].format(**fmt), c.get("convert")))
    return out


def _unit_variables(u: UnitDef) -> set[str] | None:
    """The variable names of a resolved unit (an FMU's from its description, a Python unit's from an
    instance), or None where they cannot be known here."""
    try:
        if u.fmu_path is not None:
            from cosim.fmu_unit import read_fmu_description, variables_from_description
            return set(variables_from_description(read_fmu_description(u.fmu_path)))
        if u.type:
            import importlib
            mod, _, cls = u.type.partition(":")
            return set(getattr(importlib.import_module(mod), cls)(u.name).variables)
    except Exception:  # the unit's own error shows at validation, naming it
        return None
    return None


def unit_parameters(u: UnitDef) -> list[str] | None:
    """The names of a resolved unit's parameters (an FMU's from its description, a Python unit's from an
    instance), or None where they cannot be known here (the unit's own error shows at validation)."""
    from cosim.unit import Causality
    try:
        if u.fmu_path is not None:
            from cosim.fmu_unit import read_fmu_description, variables_from_description
            vs = variables_from_description(read_fmu_description(u.fmu_path))
        elif u.type:
            from cosim.observers import resolve
            vs = resolve(u.type)(u.name).variables
        else:
            return None
    except Exception:
        return None
    return sorted(n for n, v in vs.items() if v.causality is Causality.PARAMETER)


def check_parameter_names(p: Path, sysd: SystemDef, data: dict, options: dict[str, str] | None = None) -> None:
    """Every parameter the study sets is one of its unit's: a StudyError naming the field (or the command-line
    option, ``options``: {"UNIT.parameters.NAME": "--set ..."}) and the names probably meant otherwise, before
    anything runs (where a unit's parameters can be known here; validation checks the rest)."""
    from cosim.suggest import did_you_mean, shortlist

    from .. import parameters as P
    options = options or {}
    for name, u in sysd.units.items():
        if not u.parameters:
            continue
        names = unit_parameters(u)
        if names is None:
            continue
        for k in u.parameters:
            if k in names:
                continue
            src = options.get(f"{name}.parameters.{k}")
            if src and not src.startswith(f"--set {name}.{k}="):   # a composite's parameter
                raise StudyError(p, src, f"sets {name}.{k}, which unit '{name}' ({u.fmu_ref or u.type}) does not have")
            cands = names + ([c.split(".", 1)[1] for c in P.COMPOSITES if c.startswith(f"{name}.")] if src else [])
            fld = src or (f"{name}.parameters.{k}" if k in data.get(name, {}).get("parameters", {})
                          else f"units.{name}.parameters.{k}")
            hint = did_you_mean(k, cands).strip(" ()")
            raise StudyError(p, fld, f"unit '{name}' ({u.fmu_ref or u.type}) has no parameter '{k}'; "
                                     f"{hint + ' ' if hint else ''}its parameters are: {shortlist(k, cands)}")


def _strings(obj) -> set[str]:
    """Every string key and value in a TOML table, recursively."""
    if isinstance(obj, dict):
        return {k for k in obj if isinstance(k, str)} | {s for v in obj.values() for s in _strings(v)}
    if isinstance(obj, list):
        return {s for v in obj for s in _strings(v)}
    return {obj} if isinstance(obj, str) else set()


def check_run_parameter_names(p: Path, sysd: SystemDef, runs, data: dict, tables: list[str]) -> None:
    """The parameters a study's own tables sweep ('UNIT.NAME' in ``tables``, the kind tables it has: a grid's
    axes, a ramp's parameter) are their units': a StudyError naming the table and the names meant. The
    parameters a kind sets by itself (a return map's clamp) are left to the contract's check."""
    from cosim.suggest import did_you_mean, shortlist
    named = {s for t in tables for s in _strings(data.get(t, {}))}
    known: dict[str, list[str] | None] = {}
    for r in runs:
        used = [(u.name, k) for u in r.units for k in u.parameters]
        used += [(e.unit, k) for e in r.schedule for k in e.values]
        used += [(m.unit, m.parameter) for m in r.ramps if not getattr(m, "via", None)]
        for unit, k in used:
            if unit not in sysd.units or f"{unit}.{k}" not in named:
                continue
            if unit not in known:
                known[unit] = unit_parameters(sysd.units[unit])
            names = known[unit]
            if names is None or k in names:
                continue
            u = sysd.units[unit]
            where = f"[{tables[0]}] {unit}.{k}" if tables else f"run {r.index}: {unit}.{k}"
            hint = did_you_mean(k, names).strip(" ()")
            raise StudyError(p, where, f"unit '{unit}' ({u.fmu_ref or u.type}) has no parameter '{k}'; "
                                       f"{hint + ' ' if hint else ''}its parameters are: {shortlist(k, names)}")


def connect_optional(sysd: SystemDef) -> None:
    """Add each optional connection whose two ends exist and whose input nothing else feeds."""
    if not sysd.optional:
        return
    names = {n: _unit_variables(u) for n, u in sysd.units.items()}
    fed = {c.dst for c in sysd.connections}
    for c in sysd.optional:
        su, sv = c.src.split(".", 1)
        du, dv = c.dst.split(".", 1)
        if c.dst not in fed and sv in (names.get(su) or ()) and dv in (names.get(du) or ()):
            sysd.connections.append(c)
    sysd.optional = []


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
    conns = [c for t in d.get("connections", []) if not t.get("optional") for c in expand_connection(t)]
    optional = [c for t in d.get("connections", []) if t.get("optional") for c in expand_connection(t)]
    return SystemDef(units, conns, list(d.get("order", list(units))), [dict(o) for o in d.get("observers", [])],
                     optional)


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


def unit_names(data: dict, path: Path | None = None) -> set[str]:
    """The units a study's tables may name: its base system's (the default system's, or the units of
    the system file it names, relative to the study file at ``path``) and its own ``[units.*]``."""
    which = data.get("study", {}).get("system", "default") if isinstance(data.get("study"), dict) else "default"
    if which == "default":
        base = set(default_system().units)
    elif which == "empty" or not isinstance(which, str):
        base = set()
    else:
        f = Path(which) if Path(which).is_absolute() or path is None else Path(path).parent / which
        try:
            base = set(_system_data(str(f)).get("units", {})) if f.is_file() else set()
        except (tomllib.TOMLDecodeError, OSError):
            base = set()  # base_system names the file's problem
    return base | set(data.get("units", {}))


def resolve_fmu(p: Path, fld: str, ref: str) -> Path:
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
            u.fmu_path = resolve_fmu(p, fld, u.fmu_ref)
            if not u.fmu_path.is_file():
                raise StudyError(p, fld, f"FMU file not found: {u.fmu_path}")
    extra = [c for t in data.get("connections", []) if not t.get("optional") for c in expand_connection(t)]
    sysd.optional += [c for t in data.get("connections", []) if t.get("optional") for c in expand_connection(t)]
    if extra:
        fed = {c.dst for c in extra}
        sysd.connections = [c for c in sysd.connections if c.dst not in fed] + extra
        sysd.optional = [c for c in sysd.optional if c.dst not in fed]
    connect_optional(sysd)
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
