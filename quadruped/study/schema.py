"""Step 1 of loading a study: the file's TOML and its schema.

Every table and key is known and has the right type (the study's own tables here, each kind's table
from its registered Kind, the unit tables from the system), ``[quick.*]`` by the same schema, and
no number is NaN or infinite; each problem is a StudyError naming the file and the field.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from cosim.suggest import unknown

from .errors import StudyError
from .registry import kinds
from .system import unit_names

NUM = (int, float)
UNIT_KEYS = {"type": str, "fmu": str, "parameters": dict, "contract": str}
#: the tables every study may have, whatever its kind
STUDY_TABLES: dict[str, dict[str, type | tuple]] = {
    "study": {"name": str, "kind": str, "duration_s": NUM, "step_size_s": NUM, "scheme": str, "description": str,
              "order": list, "system": str, "until_settled": bool, "settle_min_s": NUM},
    "initial": {"delta_13": NUM, "phi_1": NUM},
    "record": {"timeseries": list, "every_steps": int, "min_off_s": NUM, "motion": bool, "motion_every_steps": int},
    "analysis": {"n_strides": int, "tol_rad": NUM, "skip_s": NUM, "bandwidth_rad": NUM, "delta_13_reading": str},
}
CONNECTION_KEYS = {"from": str, "to": str, "convert": str, "limbs": list, "joints": list, "optional": bool}


def tables() -> dict[str, dict[str, type | tuple]]:
    """Every table a study may have and its keys: the study's own, then each kind's (in the kinds' order)."""
    return {**STUDY_TABLES, **{k.table: k.schema for k in kinds().values() if k.table}}


def _type_name(want) -> str:
    return want.__name__ if isinstance(want, type) else "/".join(t.__name__ for t in want)


def _check_keys(path: Path, where: str, table: dict, schema: dict) -> None:
    for key, v in table.items():
        want = schema.get(key)
        if want is None:
            raise StudyError(path, f"{where}.{key}", unknown("field", key, schema))
        if not isinstance(v, want) or isinstance(v, bool) and want is not bool:
            raise StudyError(path, f"{where}.{key}", f"must be {_type_name(want)}, got {type(v).__name__} {v!r}")


def _check_schema(path: Path, data: dict, prefix: str = "", units: set[str] | None = None) -> None:
    """Every table and key is known and has the right type; ``[quick.*]`` by the same schema."""
    units = units if units is not None else unit_names(data, path)
    for table, value in data.items():
        where = f"{prefix}{table}"
        if prefix == "" and table == "quick":
            if not isinstance(value, dict):
                raise StudyError(path, "quick", "must be a table")
            if "quick" in value or "units" in value or "connections" in value:
                bad = next(k for k in ("quick", "units", "connections") if k in value)
                raise StudyError(path, f"[quick.{bad}]", "a quick variant changes values, not the system")
            _check_schema(path, value, "quick.", units)
            continue
        if table == "units" and not prefix:
            if not isinstance(value, dict):
                raise StudyError(path, "units", "must be a table of units")
            for name, u in value.items():
                if not isinstance(u, dict):
                    raise StudyError(path, f"units.{name}", "must be a table")
                _check_keys(path, f"units.{name}", u, UNIT_KEYS)
                if bool(u.get("type")) == bool(u.get("fmu")):
                    raise StudyError(path, f"units.{name}", "needs exactly one of type = 'module:Class' or "
                                                            "fmu = 'path.fmu'")
            continue
        if table == "connections" and not prefix:
            if not isinstance(value, list):
                raise StudyError(path, "connections", "must be an array of tables [[connections]]")
            for k, c in enumerate(value):
                if not isinstance(c, dict):
                    raise StudyError(path, f"connections[{k}]", "must be a table")
                _check_keys(path, f"connections[{k}]", c, CONNECTION_KEYS)
                for key in ("from", "to"):
                    if key not in c:
                        raise StudyError(path, f"connections[{k}].{key}", "missing")
            continue
        if table in units:
            if not isinstance(value, dict):
                raise StudyError(path, where, "must be a table")
            _check_keys(path, where, value, UNIT_KEYS if not prefix else {"parameters": dict})
            for k, v in value.get("parameters", {}).items():
                if isinstance(v, bool) or not isinstance(v, NUM):
                    raise StudyError(path, f"{where}.parameters.{k}", f"must be a number, got {v!r}")
            continue
        schema = tables()
        if table not in schema:
            known = list(schema) + sorted(units) + (["units", "connections", "quick"] if not prefix else [])
            raise StudyError(path, f"[{where}]", unknown("table", table, known))
        if not isinstance(value, dict):
            raise StudyError(path, where, "must be a table")
        if table == "initial" and "phase_1" in value:
            raise StudyError(path, f"{where}.phase_1", "renamed to phi_1 (the initial phase φ_1 of limb 1, rad); "
                                                     "phase_1 is the controller's output")
        _check_keys(path, where, value, schema[table])
    _check_finite(path, data, prefix)


def _check_finite(path: Path, obj, where: str) -> None:
    """No NaN or infinity anywhere (TOML allows both): each is named by its key."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_finite(path, v, f"{where}.{k}" if where and not where.endswith(".") else f"{where}{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _check_finite(path, v, f"{where}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise StudyError(path, where, f"must be a finite number, got {obj!r}")


def _read_text(p: Path) -> str:
    try:
        return p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise StudyError(p, "", f"not a UTF-8 text file (byte 0x{e.object[e.start]:02x} at position {e.start}); "
                                f"save it as UTF-8") from None
    except IsADirectoryError:
        raise StudyError(p, "", "is a folder, not a study file") from None
    except OSError as e:
        raise StudyError(p, "", f"cannot read the study file ({e.strerror})") from None


def parse_study(path: str | Path, text: str | None = None) -> tuple[Path, str, dict]:
    """Step 1: the file's TOML, schema-checked (every table, [quick.*] included)."""
    p = Path(path)
    if text is None:
        if not p.exists():
            raise StudyError(p, "", "study file not found")
        text = _read_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(p, "", f"not valid TOML: {e}") from None
    _check_schema(p, data)
    if "study" not in data:
        raise StudyError(p, "[study]", "missing; a study needs at least [study] with a duration_s")
    return p, text, data


def whole_steps(path: Path, fld: str, seconds: float, h: float, minimum: int = 0) -> int:
    """A duration as an integer number of steps; it must be a whole number of steps (time is n·h)."""
    n = seconds / h
    k = int(round(n))
    if abs(n - k) > 1e-9 * max(1.0, abs(n)):
        raise StudyError(path, fld, f"{seconds!r} s is not a whole number of steps of step_size_s = {h!r} s "
                                    f"({n:.6g} steps); use e.g. {k * h:.10g} s")
    if k < minimum:
        raise StudyError(path, fld, f"{seconds!r} s is shorter than {minimum} step(s) of {h!r} s")
    return k
