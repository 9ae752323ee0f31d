"""A pythonfmu FMU's linux64 binary replaced by a shim that embeds Python, so the FMU runs in any host.

pythonfmu's prebuilt export library only works where Python is already running (fmpy, libcosimpy): it
has no libpython dependency, and when libpython is preloaded it enters the interpreter in a way that
Exudyn's pybind11 does not survive (docs/body.md, "What the importing machine needs"). The shim
(native/pythonfmu_shim.c) becomes binaries/linux64/<modelIdentifier>.so; pythonfmu's library moves beside
it as libpythonfmu-export.so and receives every fmi2 call. In a Python host the shim only forwards; in
any other host it loads and starts the Python chosen by an environment variable, else the interpreter
recorded here at build time (resources/python_interpreter.txt).

The shim is compiled with gcc against the FMI 2.0 headers and the building interpreter's Python headers
(for the layout of PyConfig: the FMU embeds that Python minor version). gcc's output depends only on the
source, the flags and the compiler, so the archive stays byte-reproducible on one machine.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "pythonfmu_shim.c"
FMI_HEADERS = HERE.parent / "controllers" / "src"
EXPORT_LIBRARY = "libpythonfmu-export.so"
RECORD = "resources/python_interpreter.txt"
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror", "-shared"]
LIBS = ["-ldl", "-lpthread"]


class ShimError(RuntimeError):
    """The shim cannot be built here (no compiler, no Python headers, a compile error)."""


def python_include_dirs() -> list[str]:
    """Where the building interpreter's Python.h and pyconfig.h are (a venv uses its base's)."""
    paths = sysconfig.get_paths()
    dirs = list(dict.fromkeys(p for p in (paths.get("include"), paths.get("platinclude")) if p))
    if not any((Path(d) / "Python.h").is_file() for d in dirs):
        raise ShimError(f"no Python.h in {', '.join(dirs) or 'sysconfig include paths'}: the FMU's binary "
                        f"needs the headers of Python {sys.version_info.major}.{sys.version_info.minor} "
                        "(Debian: apt-get install python3-dev)")
    return dirs


def compile_shim(env_var: str) -> bytes:
    """The shim's shared library, choosing its Python by the environment variable ``env_var``."""
    if not env_var.isidentifier() or not env_var.isupper():
        raise ShimError(f"env_var {env_var!r} must be an upper-case identifier")
    cc = os.environ.get("CC", "gcc")
    with tempfile.TemporaryDirectory(prefix="pyfmushim_") as tmp:
        src = Path(tmp) / SOURCE.name
        src.write_bytes(SOURCE.read_bytes())
        # relative source and output names from inside tmp: nothing of the temporary folder reaches the binary
        cmd = [cc, *CFLAGS, f'-DSHIM_ENV_VAR="{env_var}"', f"-I{FMI_HEADERS}",
               *(f"-I{d}" for d in python_include_dirs()), "-o", "shim.so", src.name, *LIBS]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        except FileNotFoundError:
            raise ShimError(f"compiler {cc!r} not found: building this FMU needs gcc (or CC)") from None
        if res.returncode != 0:
            raise ShimError(f"compiling {SOURCE} failed:\n{' '.join(cmd)}\n{res.stdout}{res.stderr}")
        return (Path(tmp) / "shim.so").read_bytes()


def interpreter() -> str:
    """The interpreter to record: this process's, by its versioned name in its environment's bin/ (e.g.
    .venv/bin/python3.11, whichever of python, python3 or python3.11 ran the build, so that the archive
    does not depend on that), never resolved to a venv's base (the venv's site-packages must be found)."""
    exe = sys.executable
    if not exe or not os.path.isabs(exe):
        raise ShimError(f"cannot record this process's Python interpreter (sys.executable = {exe!r})")
    real = os.path.realpath(exe)
    major, minor = sys.version_info[:2]
    for name in (f"python{major}.{minor}", f"python{major}", "python"):
        candidate = os.path.join(sys.prefix, "bin", name)
        if os.path.realpath(candidate) == real:
            return candidate
    return exe


def model_identifier(model_description: bytes) -> str:
    import xml.etree.ElementTree as ET
    cs = ET.fromstring(model_description).find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise ShimError("modelDescription.xml has no CoSimulation modelIdentifier")
    return cs.get("modelIdentifier")


def wrap(members: dict[str, bytes], env_var: str, python: str | None = None) -> dict[str, bytes]:
    """``members`` of a pythonfmu archive with its linux64 binary behind the shim and ``python`` (default:
    :func:`interpreter`) recorded as the interpreter used when ``env_var`` is not set."""
    so = f"binaries/linux64/{model_identifier(members['modelDescription.xml'])}.so"
    if so not in members:
        raise ShimError(f"the archive has no {so}: not a pythonfmu FMU")
    out = dict(members)
    out[f"binaries/linux64/{EXPORT_LIBRARY}"] = out.pop(so)
    out[so] = compile_shim(env_var)
    out[RECORD] = ((python or interpreter()) + "\n").encode()
    return out


def sources() -> list[Path]:
    """What the shim is made from (for staleness)."""
    return [SOURCE, Path(__file__).resolve()]
