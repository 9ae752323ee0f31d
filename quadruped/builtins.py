"""The built-in FMUs a study can name as ``builtin:NAME`` (built on first use): the controllers of
controllers/build.py and the body as an FMU (quadruped.body_fmu)."""
from __future__ import annotations

from pathlib import Path

from controllers.build import BUILTINS, build_builtin, is_stale

from .paths import fmus_dir

PREFIX = "builtin:"
BODY = "QuadrupedBody"
NAMES = tuple(BUILTINS) + (BODY,)


def is_builtin(ref: str) -> bool:
    return ref.startswith(PREFIX)


def builtin_path(ref: str) -> Path:
    """fmus/NAME.fmu for ``builtin:NAME`` (not built)."""
    return fmus_dir() / f"{ref[len(PREFIX):]}.fmu"


def build(name: str, out_dir: Path) -> Path:
    if name == BODY:
        from .body_fmu import build_body_fmu
        return build_body_fmu(out_dir)
    return build_builtin(name, out_dir)


def stale(name: str, path: Path) -> bool:
    if name == BODY:
        from .body_fmu import sources
        return not path.is_file() or any(s.stat().st_mtime > path.stat().st_mtime for s in sources())
    return is_stale(name, path)


def ensure_builtin(ref: str) -> Path:
    """The FMU of ``builtin:NAME``, (re)built when it is missing or older than its sources."""
    name = ref[len(PREFIX):]
    if name not in NAMES:
        raise ValueError(f"unknown built-in {ref!r}; built-ins: {', '.join(PREFIX + b for b in NAMES)}")
    path = builtin_path(ref)
    if stale(name, path):
        build(name, path.parent)
    return path


def resolve_builtin(name: str) -> Path:
    return ensure_builtin(PREFIX + name)
