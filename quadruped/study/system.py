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


def expand_connection(c: dict) -> list[Connection]:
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
    conns = [c for t in d.get("connections", []) for c in expand_connection(t)]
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


def unit_names(data: dict) -> set[str]:
    """The units a study's tables may name: the default system's (unless it starts from another) and
    its own ``[units.*]``."""
    which = data.get("study", {}).get("system", "default") if isinstance(data.get("study"), dict) else "default"
    default = set(default_system().units) if which == "default" else set()
    return default | set(data.get("units", {}))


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
    extra = [c for t in data.get("connections", []) for c in expand_connection(t)]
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
