"""Run identity: one digest of everything that determines a run's result.

A run is identified by a hash over its resolved configuration (steps, step size, scheme,
schedule, what is recorded) and the identity of every unit it uses: for an FMU its sha256
and every parameter value (start values included), for a Python unit its class, its
package's version and a hash of its source, and every parameter value (defaults
included). Changing a default in the body's source or rebuilding the FMU from changed C
therefore changes the run id, and stale results are never taken for current ones.

``describe_changes`` says, in words, what differs between two identities.
"""
from __future__ import annotations

import hashlib
import json
import math
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Mapping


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


def run_identity(config: Mapping[str, Any], units: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The identity record of one run: its resolved configuration and its units' identities."""
    return {"config": _canonical(config), "units": _canonical(units)}


def run_id(identity: Mapping[str, Any]) -> str:
    return digest(identity)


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
    last = key.rsplit(".", 1)[-1]
    if last in ("source", "sha256", "version", "exudyn", "numba", "class", "guid"):
        return 0
    return 2 if ".parameters." in key else 1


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
