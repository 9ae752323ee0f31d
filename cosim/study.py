"""Study files (TOML): parse, check every field, and expand into independent run specifications.

A study names its controller FMU, sets body and controller parameters by name, and says
what to record. Each run is identified by a hash of its resolved configuration, so the
same study file always yields the same run ids.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BUILTIN_PREFIX = "builtin:"
BUILTIN_FMUS = ("PhaseResetCPG",)

KINDS = ("single",)

_SCHEMA: dict[str, dict[str, type | tuple]] = {
    "study": {"name": str, "kind": str, "duration_s": (int, float), "step_size_s": (int, float),
              "scheme": str, "description": str},
    "controller": {"fmu": str, "parameters": dict},
    "body": {"parameters": dict},
    "initial": {"delta_13": (int, float), "phase_1": (int, float)},
    "record": {"timeseries": list, "every_steps": int, "min_off_s": (int, float)},
    "analysis": {"n_strides": int, "tol_rad": (int, float), "skip_s": (int, float)},
    "quick": {"study": dict, "controller": dict, "body": dict, "initial": dict, "record": dict,
              "analysis": dict},
}

DEFAULT_TIMESERIES = ["body.x_1", "body.x_3", "body.euler_1", "body.euler_2", "body.theta_w",
                      "body.contact_1", "body.contact_2", "body.contact_3", "body.contact_4",
                      "controller.phase_1", "controller.phase_2", "controller.phase_3", "controller.phase_4"]


class StudyError(Exception):
    """A problem in a study file: names the file and the field."""

    def __init__(self, path: str | Path, fld: str, message: str):
        self.path, self.field, self.message = str(path), fld, message
        super().__init__(f"{path}: {fld}: {message}" if fld else f"{path}: {message}")


@dataclass
class RunSpec:
    """Everything one run needs; ``config`` is hashed into ``run_id``."""

    study: str
    index: int
    config: dict
    run_id: str = ""
    sweep: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.run_id:
            self.run_id = config_hash(self.config)


def config_hash(config: dict) -> str:
    blob = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Study:
    path: Path
    text: str
    data: dict
    quick: bool = False

    @property
    def name(self) -> str:
        return self.data["study"].get("name", self.path.stem)

    @property
    def kind(self) -> str:
        return self.data["study"].get("kind", "single")

    @property
    def controller_fmu(self) -> str:
        return self.data.get("controller", {}).get("fmu", BUILTIN_PREFIX + "PhaseResetCPG")

    def fmu_path(self) -> Path:
        """The controller FMU's path: built-ins live in fmus/, others are relative to the study file."""
        ref = self.controller_fmu
        if ref.startswith(BUILTIN_PREFIX):
            from .paths import fmus_dir
            return fmus_dir() / f"{ref[len(BUILTIN_PREFIX):]}.fmu"
        p = Path(ref)
        return p if p.is_absolute() else (self.path.parent / p).resolve()

    def runs(self) -> list[RunSpec]:
        return expand(self)


def _deep_merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _check_schema(path: Path, data: dict) -> None:
    for table, value in data.items():
        if table not in _SCHEMA:
            raise StudyError(path, f"[{table}]", f"unknown table; expected one of {', '.join(_SCHEMA)}")
        if not isinstance(value, dict):
            raise StudyError(path, table, "must be a table")
        for key, v in value.items():
            want = _SCHEMA[table].get(key)
            if want is None:
                raise StudyError(path, f"{table}.{key}", f"unknown field; expected one of "
                                                        f"{', '.join(_SCHEMA[table])}")
            if not isinstance(v, want) or isinstance(v, bool) and want is not bool:
                tn = want.__name__ if isinstance(want, type) else "/".join(t.__name__ for t in want)
                raise StudyError(path, f"{table}.{key}", f"must be {tn}, got {type(v).__name__} {v!r}")
    for table in ("controller", "body"):
        for k, v in data.get(table, {}).get("parameters", {}).items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise StudyError(path, f"{table}.parameters.{k}", f"must be a number, got {v!r}")
            if not math.isfinite(v):
                raise StudyError(path, f"{table}.parameters.{k}", f"must be finite, got {v!r}")


def load_study(path: str | Path, quick: bool = False) -> Study:
    """Parse and check a study file; ``quick`` applies its [quick] overrides."""
    p = Path(path)
    if not p.is_file():
        raise StudyError(p, "", "study file not found")
    text = p.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(p, "", f"not valid TOML: {e}") from None
    _check_schema(p, data)
    if "study" not in data:
        raise StudyError(p, "[study]", "missing; a study needs at least [study] with a duration_s")
    if quick:
        if "quick" not in data:
            raise StudyError(p, "[quick]", "this study has no quick variant")
        data = _deep_merge(data, data["quick"])
    data.pop("quick", None)
    s = data["study"]
    if s.get("kind", "single") not in KINDS:
        raise StudyError(p, "study.kind", f"unknown kind {s.get('kind')!r}; expected one of {', '.join(KINDS)}")
    if "duration_s" not in s:
        raise StudyError(p, "study.duration_s", "missing")
    if not s["duration_s"] > 0:
        raise StudyError(p, "study.duration_s", f"must be > 0, got {s['duration_s']}")
    if not s.get("step_size_s", 1e-4) > 0:
        raise StudyError(p, "study.step_size_s", f"must be > 0, got {s['step_size_s']}")
    if s.get("scheme", "gauss-seidel") not in ("gauss-seidel", "jacobi"):
        raise StudyError(p, "study.scheme", f"must be 'gauss-seidel' or 'jacobi', got {s['scheme']!r}")
    ref = data.get("controller", {}).get("fmu", BUILTIN_PREFIX + "PhaseResetCPG")
    if ref.startswith(BUILTIN_PREFIX) and ref[len(BUILTIN_PREFIX):] not in BUILTIN_FMUS:
        raise StudyError(p, "controller.fmu", f"unknown built-in {ref!r}; built-ins: "
                                              f"{', '.join(BUILTIN_PREFIX + b for b in BUILTIN_FMUS)}")
    for i, name in enumerate(data.get("record", {}).get("timeseries", [])):
        if not isinstance(name, str) or "." not in name:
            raise StudyError(p, f"record.timeseries[{i}]", f"must be 'unit.variable', got {name!r}")
    if data.get("record", {}).get("every_steps", 1) < 1:
        raise StudyError(p, "record.every_steps", "must be >= 1")
    return Study(p, text, data, quick)


def initial_phases(delta_13: float, phase_1: float = math.pi) -> dict[str, float]:
    """Initial phases with Δ12 = Δ34 = π (Eq. 9) and the given Δ13 (Eq. 5), each in [0, 2π)."""
    two_pi = 2 * math.pi
    p1 = phase_1 % two_pi
    p3 = (p1 - delta_13) % two_pi
    return {"phi0_1": p1, "phi0_2": (p1 - math.pi) % two_pi, "phi0_3": p3, "phi0_4": (p3 - math.pi) % two_pi}


def base_config(study: Study) -> dict:
    d = study.data
    s = d["study"]
    ctrl = dict(d.get("controller", {}).get("parameters", {}))
    ini = d.get("initial", {})
    if "delta_13" in ini:
        for k, v in initial_phases(ini["delta_13"], ini.get("phase_1", math.pi)).items():
            ctrl.setdefault(k, v)
    h = float(s.get("step_size_s", 1e-4))
    rec = d.get("record", {})
    return {
        "study": study.name,
        "kind": study.kind,
        "steps": int(round(float(s["duration_s"]) / h)),
        "step_size_s": h,
        "scheme": s.get("scheme", "gauss-seidel"),
        "controller_fmu": study.controller_fmu,
        "controller": {k: float(v) for k, v in sorted(ctrl.items())},
        "body": {k: float(v) for k, v in sorted(d.get("body", {}).get("parameters", {}).items())},
        "initial_delta_13": float(ini["delta_13"]) if "delta_13" in ini else None,
        "schedule": [],
        "record": {"timeseries": list(rec.get("timeseries", DEFAULT_TIMESERIES)),
                   "every_steps": int(rec.get("every_steps", 100)),
                   "min_off_s": float(rec.get("min_off_s", 0.02))},
    }


def expand(study: Study) -> list[RunSpec]:
    """The study's independent runs, in a fixed order."""
    return [RunSpec(study.name, 0, base_config(study))]


def analysis_options(study: Study) -> dict[str, Any]:
    a = study.data.get("analysis", {})
    return {"n_strides": int(a.get("n_strides", 10)), "tol": float(a.get("tol_rad", 0.05)),
            "skip_s": float(a.get("skip_s", 0.0))}
