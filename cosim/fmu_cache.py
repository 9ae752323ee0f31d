"""The one FMU cache: content hashes, FMUs stored by content, and extraction once per process.

An FMU is identified by its sha256. A worker that receives an FMU's bytes stores them once per
machine under that hash (:func:`stored_fmu`); :func:`extract_once` unpacks an FMU once per process
and hash, so a long-lived worker pays extraction once for all its runs.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
import zlib
from pathlib import Path

from .errors import FmuLoadError


def cache_root() -> Path:
    root = Path(tempfile.gettempdir()) / f"cosim-fmu-{os.getuid()}"
    root.mkdir(parents=True, exist_ok=True)
    return root


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_EXTRACTED: dict[str, Path] = {}


def extract_once(path: Path, digest: str, unit_name: str = "fmu") -> Path:
    """Extract an FMU once per process and content hash (workers reuse it across runs).

    A damaged archive raises FmuLoadError naming the file and leaves no partial folder behind."""
    if digest in _EXTRACTED and _EXTRACTED[digest].is_dir():
        return _EXTRACTED[digest]
    root = cache_root()
    target = root / digest[:24]
    if not (target / "modelDescription.xml").is_file():
        tmp = Path(tempfile.mkdtemp(dir=root, prefix=".x-"))
        try:
            with zipfile.ZipFile(path) as z:
                z.extractall(tmp)
        except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as e:
            shutil.rmtree(tmp, ignore_errors=True)
            raise FmuLoadError(unit_name, "load", f"{path}: damaged FMU archive ({type(e).__name__}: {e})") from None
        try:
            os.replace(tmp, target)  # atomic: another process may race us
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    _EXTRACTED[digest] = target
    return target


def stored_fmu(data: bytes, sha: str) -> Path:
    """The FMU of these bytes in the machine's cache (written once, atomically, by content)."""
    p = cache_root() / f"{sha}.fmu"
    if not p.is_file() or sha256_file(p) != sha:
        tmp = p.parent / f".{sha}.{os.getpid()}.tmp"
        tmp.write_bytes(data)
        os.replace(tmp, p)
    return p
