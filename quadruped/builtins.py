"""The built-in FMUs a study can name as ``builtin:NAME`` (built on first use): the controllers of
controllers/build.py and the body as an FMU (quadruped.body_fmu)."""
from __future__ import annotations

import sys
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
        from cosim.suggest import did_you_mean
        raise ValueError(f"unknown built-in {ref!r}{did_you_mean(ref, [PREFIX + b for b in NAMES])}; built-ins: "
                         f"{', '.join(PREFIX + b for b in NAMES)}")
    path = builtin_path(ref)
    if stale(name, path):
        # said on stderr: the first run of a fresh clone compiles C for a few seconds
        why = "missing" if not path.is_file() else "older than its sources"
        print(f"cosim: building {_shown(path)} from {_shown(made_from(name))} ({why}) ...", file=sys.stderr,
              flush=True)
        build(name, path.parent)
    return path


def made_from(name: str) -> Path:
    """What a built-in FMU is built from, in a word: controllers/src for the C controllers, the script of a
    pythonfmu one."""
    if name == BODY:
        from .body_fmu import SLAVE
        return Path(SLAVE)
    from controllers.build import PY_CONTROLLER_SCRIPT, SRC
    return Path(SRC) if BUILTINS[name] == "c" else Path(PY_CONTROLLER_SCRIPT)


def _shown(p: Path) -> str:
    """``p`` relative to the current folder when it lies below it (fmus/PhaseResetCPG.fmu), else absolute."""
    try:
        return str(Path(p).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def resolve_builtin(name: str) -> Path:
    return ensure_builtin(PREFIX + name)
