"""The built-in controller FMUs a study can name as ``builtin:NAME`` (built on first use)."""
from __future__ import annotations

from pathlib import Path

from controllers.build import BUILTINS, build_builtin, is_stale

from .paths import fmus_dir

PREFIX = "builtin:"
NAMES = tuple(BUILTINS)


def is_builtin(ref: str) -> bool:
    return ref.startswith(PREFIX)


def builtin_path(ref: str) -> Path:
    """fmus/NAME.fmu for ``builtin:NAME`` (not built)."""
    return fmus_dir() / f"{ref[len(PREFIX):]}.fmu"


def ensure_builtin(ref: str) -> Path:
    """The FMU of ``builtin:NAME``, (re)built when it is missing or older than its sources."""
    name = ref[len(PREFIX):]
    if name not in BUILTINS:
        raise ValueError(f"unknown built-in {ref!r}; built-ins: {', '.join(PREFIX + b for b in BUILTINS)}")
    path = builtin_path(ref)
    if is_stale(name, path):
        build_builtin(name, path.parent)
    return path
