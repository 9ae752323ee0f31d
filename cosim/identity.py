"""Run identity: one digest of everything that determines a run's result.

A run is identified by a hash over its resolved configuration (steps, step size, scheme,
schedule, what is recorded), the identity of every unit it uses (for an FMU its sha256 and
every parameter value, start values included; for a Python unit its ``identity()``: class,
parameters with their defaults, and what the unit says of its code, e.g. its package's
version and a hash of its source), the source of every observer's module (observers write
results) and the orchestrator's own code. Changing a default in a unit's source or
rebuilding an FMU from changed C therefore changes the run id, and stale results are never
taken for current ones.

:func:`identify` gives a configuration its identity and run id; :func:`identity_mismatch`
says which part of an identity this process's code would not reproduce (a worker with other
code); :func:`describe_changes` says, in words, what differs between two identities.
The core names no package here: the orchestrator is this package's code and version, the
units and observers describe themselves.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import replace
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Mapping

from . import __version__
from .config import RunConfig, UnitSpec
from .errors import UnitError
from .fmu_cache import sha256_file
from .fmu_unit import fmu_identity
from .observers import resolve

#: Modules of this package whose code decides a run's numbers: their source is part of every
#: run's identity (the analysis of results is not).
RESULT_MODULES = ("unit.py", "fmu_unit.py", "system.py", "master.py", "observers.py", "run.py", "config.py")


def _canonical(obj: Any) -> Any:
    """JSON-safe and order-independent: NaN and inf become strings, floats keep their repr."""
    if isinstance(obj, float):
        return repr(obj) if not math.isfinite(obj) else obj
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    return obj


def canonical_json(obj: Any) -> str:
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), default=str, allow_nan=False)


def digest(obj: Any, length: int = 16) -> str:
    """Hex sha256 of the canonical JSON of ``obj`` (first ``length`` characters)."""
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:length]


@lru_cache(maxsize=None)
def source_hash(paths: tuple[str, ...]) -> str:
    """sha256 over the given source files (or every *.py, *.c, *.h of the given folders), by name and content."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.suffix in (".py", ".c", ".h", ".toml")
                            and "__pycache__" not in f.parts)
        elif p.is_file():
            files.append(p)
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


def package_version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


def run_id(identity: Mapping[str, Any]) -> str:
    return digest(identity)


# ---------------------------------------------------------------- the parts of a run's identity

def orchestrator_identity() -> dict:
    """The core's version and the source of the modules that decide a run's numbers."""
    here = Path(__file__).resolve().parent
    return {"version": __version__, "source": source_hash(tuple(str(here / m) for m in RESULT_MODULES))}


@lru_cache(maxsize=4096)
def _python_unit_identity(type_path: str, name: str, params: str) -> str:
    cls = resolve(type_path)
    values = json.loads(params)
    try:
        unit = cls(name)
        unit.set_parameters(values)
        return canonical_json(unit.identity())
    except UnitError:  # the run will fail at set-up, naming the parameter; it still needs an identity
        idn = cls(name).identity()
        idn["parameters"].update(values)
        return canonical_json({**idn, "rejected": True})


def unit_identity(spec: UnitSpec) -> dict:
    """What about this unit determines its results: an FMU's sha256 and parameter values, or a Python
    unit's own ``identity()`` (class, parameters with defaults, its code's version)."""
    if spec.fmu:
        return fmu_identity(Path(spec.fmu), dict(spec.parameters), spec.fmu_sha256 or None)
    return json.loads(_python_unit_identity(spec.type, spec.name, json.dumps(dict(spec.parameters),
                                                                             sort_keys=True)))


def with_fmu_hashes(cfg: RunConfig) -> RunConfig:
    return cfg.with_units(tuple(replace(u, fmu_sha256=u.fmu_sha256 or sha256_file(Path(u.fmu))) if u.fmu else u
                                for u in cfg.units))


@lru_cache(maxsize=256)
def observer_identity(type_path: str) -> str:
    """The source of an observer's module: observers write results (an application's landing events),
    so their code is part of what determines a run's tables."""
    import importlib.util
    module = type_path.split(":", 1)[0]
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.origin or not Path(spec.origin).is_file():
        return f"unresolved:{module}"  # the run fails at set-up, naming the observer
    return source_hash((spec.origin,))


def run_identity(cfg: RunConfig) -> dict:
    """Everything that determines a run's result: its configuration (without file paths), every unit's
    identity, the observers' code and the orchestrator's code."""
    return {"config": _canonical(cfg.identity_dict()),
            "units": _canonical({u.name: unit_identity(u) for u in cfg.units}),
            "observers": {o.type: observer_identity(o.type) for o in cfg.observers},
            "orchestrator": orchestrator_identity()}


def identify(cfg: RunConfig) -> tuple[RunConfig, dict, str]:
    """(cfg with FMU hashes, identity, run id)."""
    cfg = with_fmu_hashes(cfg)
    idn = run_identity(cfg)
    return cfg, idn, run_id(idn)


def identity_mismatch(cfg: RunConfig, identity: dict) -> str:
    """The part of a run's identity that this process's code would not reproduce ('' if none)."""
    if not identity:
        return ""
    if identity.get("orchestrator") != orchestrator_identity():
        return "the orchestrator's code"
    for o in cfg.observers:
        if identity.get("observers", {}).get(o.type) != observer_identity(o.type):
            return f"observer {o.type}: its code"
    for spec in cfg.units:
        if spec.fmu:
            continue
        want = identity.get("units", {}).get(spec.name, {})
        have = unit_identity(spec)
        for key in ("source", "version", "class") + tuple(k for k in have if k not in ("parameters", "kind")):
            if want.get(key) != have.get(key):
                return f"unit '{spec.name}': {key}"
    return ""


# ---------------------------------------------------------------- what changed, in words


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: obj}


def _short(v: Any) -> str:
    s = json.dumps(v, default=str) if not isinstance(v, str) else v
    return s if len(s) <= 40 else s[:18] + "…" + s[-6:]


def _priority(key: str) -> int:
    """Code and FMUs first (what a unit, an observer or the orchestrator says of its code: source,
    sha256, versions of what it runs on), then the configuration, then parameter values."""
    if ".parameters." in key:
        return 2
    return 0 if key.split(".", 1)[0] in ("units", "observers", "orchestrator") else 1


def describe_changes(old: Iterable[Mapping[str, Any]], new: Iterable[Mapping[str, Any]], limit: int = 8) -> list[str]:
    """What differs between two sets of run identities, as short lines, code and FMU first
    ('units.body.source: 3f… → 9b…'); keys of one table that changed alike are grouped
    ('units.body.parameters.kappa_1_1, … (8 values): 10.0 → 30.0'). Keys that differ in several
    compared pairs are reported once; a different number of runs is said."""
    old_f = [_flatten(o) for o in old]
    new_f = [_flatten(n) for n in new]
    changes: dict[str, tuple[Any, Any]] = {}
    for a, b in zip(old_f, new_f):
        for k in set(a) | set(b):
            if k not in changes and a.get(k) != b.get(k):
                changes[k] = (a.get(k, "(absent)"), b.get(k, "(absent)"))
    groups: dict[tuple, list[str]] = {}
    for k, (va, vb) in changes.items():
        parent = k.rsplit(".", 1)[0] if "." in k else ""
        groups.setdefault((parent, json.dumps(va, default=str), json.dumps(vb, default=str)), []).append(k)
    lines = []
    for (parent, _, _), keys in sorted(groups.items(), key=lambda g: (min(_priority(k) for k in g[1]),
                                                                      -len(g[1]), sorted(g[1])[0])):
        keys = sorted(keys)
        va, vb = changes[keys[0]]
        name = keys[0] if len(keys) == 1 else f"{keys[0]}, … ({len(keys)} values)"
        lines.append(f"{name}: {_short(va)} → {_short(vb)}")
    if len(old_f) != len(new_f):
        lines.append(f"number of runs: {len(old_f)} → {len(new_f)}")
    if len(lines) > limit:
        lines = lines[:limit] + [f"… and {len(lines) - limit} more differences"]
    return lines
