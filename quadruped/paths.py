"""Where built FMUs and default outputs live."""
from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path | None:
    """The source checkout this package runs from, if any (editable install or a clone)."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "controllers").is_dir() else None


def fmus_dir() -> Path:
    """fmus/ of the checkout (or $COSIM_FMU_DIR, or ./fmus when installed elsewhere)."""
    env = os.environ.get("COSIM_FMU_DIR")
    if env:
        return Path(env)
    root = project_root()
    return (root if root else Path.cwd()) / "fmus"
