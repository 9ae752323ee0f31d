"""The one error of study files."""
from __future__ import annotations

from pathlib import Path

from cosim.errors import CosimError


class StudyError(CosimError):
    """A problem in a study file: names the file and the field."""

    def __init__(self, path: str | Path, fld: str, message: str):
        self.path, self.field, self.message = str(path), fld, message
        super().__init__(f"{path}: {fld}: {message}" if fld else f"{path}: {message}")
