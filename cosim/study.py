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
BUILTIN_FMUS = ("PhaseResetCPG", "KuramotoCPG", "PyOpenLoopGait")

KINDS = ("single", "grid", "ramp", "return_map", "nested")

_SCHEMA: dict[str, dict[str, type | tuple]] = {
    "study": {"name": str, "kind": str, "duration_s": (int, float), "step_size_s": (int, float),
              "scheme": str, "description": str},
    "controller": {"fmu": str, "parameters": dict},
    "body": {"parameters": dict},
    "initial": {"delta_13": (int, float), "phase_1": (int, float)},
    "record": {"timeseries": list, "every_steps": int, "min_off_s": (int, float)},
    "analysis": {"n_strides": int, "tol_rad": (int, float), "skip_s": (int, float),
                 "bandwidth_rad": (int, float)},
    "grid": {"parameters": dict, "initial_delta_13": list},
    "ramp": {"parameter": str, "up": list, "down": list, "mode": str, "step": (int, float),
             "dwell_s": (int, float), "rate_per_s": (int, float), "settle_s": (int, float),
             "initial_delta_13": list},
    "return_map": {"parameter": str, "values": list, "clamp_delta_13": list, "clamp_gain": (int, float),
                   "clamp_s": (int, float), "release_s": (int, float), "transient_initial_delta_13": list,
                   "transient_s": (int, float)},
    "nested": {"inner": str, "parameters": dict},
    "quick": {"study": dict, "controller": dict, "body": dict, "initial": dict, "record": dict,
              "analysis": dict, "grid": dict, "ramp": dict, "return_map": dict, "nested": dict},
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


_REPLACED_WHOLE = ("parameters",)  # under [grid] and [nested]: a quick variant's axes replace the full ones


def _deep_merge(a: dict, b: dict, depth: int = 0, table: str = "") -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        whole = depth == 1 and table in ("grid", "nested") and k in _REPLACED_WHOLE
        if isinstance(v, dict) and isinstance(out.get(k), dict) and not whole:
            out[k] = _deep_merge(out[k], v, depth + 1, k if depth == 0 else table)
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
    if "duration_s" not in s and s.get("kind", "single") in ("single", "grid"):
        raise StudyError(p, "study.duration_s", "missing")
    if not s.get("duration_s", 1.0) > 0:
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
    study = Study(p, text, data, quick)
    _check_kind(study)
    return study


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
        "steps": int(round(float(s.get("duration_s", 0.0)) / h)),  # ramps and return maps set their own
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


SWEEPABLE_VIRTUAL = {"controller.beta": "duty factor β = T_st/(T_sw + T_st) (Eq. 3), set through T_st"}


def _split(path: Path, fld: str, name: str) -> tuple[str, str]:
    if not isinstance(name, str) or name.count(".") != 1 or name.split(".")[0] not in ("body", "controller"):
        raise StudyError(path, fld, f"must be 'body.NAME' or 'controller.NAME', got {name!r}")
    return tuple(name.split("."))  # type: ignore[return-value]


def _numbers(path: Path, fld: str, xs, n: int | None = None, allow_empty: bool = False) -> list[float]:
    if not isinstance(xs, list) or (not xs and not allow_empty) or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                 for x in xs):
        raise StudyError(path, fld, f"must be a non-empty list of numbers, got {xs!r}")
    if n is not None and len(xs) != n:
        raise StudyError(path, fld, f"must have exactly {n} numbers [from, to], got {xs!r}")
    return [float(x) for x in xs]


def _check_kind(study: Study) -> None:
    """Check the kind's own table now, so `cosim validate` reports it before anything runs."""
    expand(study)


def _assign(cfg: dict, unit: str, name: str, value: float) -> dict:
    """Parameter values to set for one swept value (the virtual β maps to T_st, Eq. 3)."""
    if (unit, name) == ("controller", "beta"):
        t_sw = cfg["controller"].get("T_sw", 0.1)
        return {"T_st": value * t_sw / (1.0 - value)}
    return {name: value}


def _with_initial(cfg: dict, delta_13: float | None, phase_1: float = math.pi) -> dict:
    cfg = copy.deepcopy(cfg)
    if delta_13 is not None:
        cfg["controller"].update(initial_phases(delta_13, phase_1))
        cfg["controller"] = dict(sorted(cfg["controller"].items()))
        cfg["initial_delta_13"] = float(delta_13)
    return cfg


def _set_fixed(cfg: dict, unit: str, name: str, value: float) -> None:
    cfg[unit].update(_assign(cfg, unit, name, value))
    cfg[unit] = dict(sorted(cfg[unit].items()))
    cfg["sweep"][f"{unit}.{name}"] = float(value)


def _deltas(study: Study, table: str, key: str, default: list | None) -> list[float | None]:
    v = study.data.get(table, {}).get(key)
    if v is None:
        ini = study.data.get("initial", {}).get("delta_13")
        return default if default is not None else [ini]
    return _numbers(study.path, f"{table}.{key}", v)


def _ramp_runs(study: Study, base: dict, rp: dict, where: str) -> list[dict]:
    p = study.path
    unit, name = _split(p, f"{where}.parameter", rp.get("parameter"))
    mode = rp.get("mode", "staircase")
    if mode not in ("staircase", "continuous"):
        raise StudyError(p, f"{where}.mode", f"must be 'staircase' or 'continuous', got {mode!r}")
    h = base["step_size_s"]
    settle = float(rp.get("settle_s", 10.0))
    if settle < 0:
        raise StudyError(p, f"{where}.settle_s", "must be >= 0")
    dirs = [(d, _numbers(p, f"{where}.{d}", rp[d], 2)) for d in ("up", "down") if d in rp]
    if not dirs:
        raise StudyError(p, where, "needs 'up = [from, to]' and/or 'down = [from, to]'")
    runs = []
    for direction, (a, b) in dirs:
        if (b - a) * (1 if direction == "up" else -1) <= 0:
            raise StudyError(p, f"{where}.{direction}", f"[{a}, {b}] does not go {direction}")
        for d13 in _deltas(study, where.split(".")[0] if "." in where else where, "initial_delta_13", None):
            cfg = _with_initial(base, d13)
            cfg["direction"] = direction
            s0 = int(round(settle / h))
            cfg[unit].update(_assign(cfg, unit, name, a))
            cfg[unit] = dict(sorted(cfg[unit].items()))
            cfg["sweep_parameter"] = f"{unit}.{name}"
            cfg["schedule"] = [[0, unit, _assign(cfg, unit, name, a), {f"{unit}.{name}": a}]]
            levels = []
            if mode == "staircase":
                step = abs(float(rp.get("step", 0.1)))
                dwell = float(rp.get("dwell_s", 5.0))
                if step <= 0 or dwell <= 0:
                    raise StudyError(p, f"{where}.step", "step and dwell_s must be > 0")
                n_lv = int(math.floor(abs(b - a) / step + 1e-9)) + 1
                dn = int(round(dwell / h))
                levels.append({"start_step": 0, "end_step": s0, "value": a, "settle": True})
                for k in range(n_lv):
                    v = a + math.copysign(step * k, b - a)
                    v = round(v, 12)
                    st = s0 + k * dn
                    cfg["schedule"].append([st, unit, _assign(cfg, unit, name, v), {f"{unit}.{name}": v}])
                    levels.append({"start_step": st, "end_step": st + dn, "value": v, "settle": False})
                cfg["steps"] = s0 + n_lv * dn
            else:
                rate = abs(float(rp.get("rate_per_s", 0.01)))
                if rate <= 0:
                    raise StudyError(p, f"{where}.rate_per_s", "must be > 0")
                dur = abs(b - a) / rate
                cfg["ramps"] = [{"unit": unit, "name": name, "start_step": s0,
                                 "end_step": s0 + int(round(dur / h)), "from": a, "to": b,
                                 "every_steps": 100, "record_key": f"{unit}.{name}"}]
                cfg["steps"] = s0 + int(round(dur / h))
                levels.append({"start_step": 0, "end_step": s0, "value": a, "settle": True})
            cfg["levels"] = levels
            runs.append(cfg)
    return runs


def _return_map_runs(study: Study, base: dict, rm: dict, where: str) -> list[dict]:
    p = study.path
    unit, name = _split(p, f"{where}.parameter", rm.get("parameter"))
    values = _numbers(p, f"{where}.values", rm.get("values"))
    h = base["step_size_s"]
    gain = float(rm.get("clamp_gain", 40.0))
    clamp_s, release_s = float(rm.get("clamp_s", 6.0)), float(rm.get("release_s", 4.0))
    if gain <= 0 or clamp_s <= 0 or release_s <= 0:
        raise StudyError(p, where, "clamp_gain, clamp_s and release_s must be > 0")
    targets = _numbers(p, f"{where}.clamp_delta_13", rm.get("clamp_delta_13", []), allow_empty=True)
    transients = _numbers(p, f"{where}.transient_initial_delta_13", rm.get("transient_initial_delta_13", []),
                          allow_empty=True)
    if not targets and not transients:
        raise StudyError(p, where, "needs clamp_delta_13 and/or transient_initial_delta_13")
    transient_s = float(rm.get("transient_s", clamp_s + release_s))
    runs = []
    for v in values:
        for x in targets:
            cfg = _with_initial(base, x)
            cfg["sweep"] = {}
            _set_fixed(cfg, unit, name, v)
            rel = int(round(clamp_s / h))
            # Hold Δ13 (and Δ24) at x with temporary couplings (Eq. 6); then release to K = 0.
            hold = {"K_1_3": gain, "K_3_1": gain, "K_2_4": gain, "K_4_2": gain,
                    "Delta_1_3": x, "Delta_3_1": -x, "Delta_2_4": x, "Delta_4_2": -x}
            free = {"K_1_3": 0.0, "K_3_1": 0.0, "K_2_4": 0.0, "K_4_2": 0.0}
            cfg["controller"].update(hold)
            cfg["controller"] = dict(sorted(cfg["controller"].items()))
            cfg["schedule"] = [[rel, "controller", free, {"clamped": 0.0}]]
            cfg["clamp"] = {"target_delta_13": x, "release_step": rel, "gain": gain}
            cfg["steps"] = rel + int(round(release_s / h))
            runs.append(cfg)
        for x in transients:
            cfg = _with_initial(base, x)
            cfg["sweep"] = {}
            _set_fixed(cfg, unit, name, v)
            cfg["clamp"] = {"target_delta_13": None, "release_step": 0, "gain": 0.0}
            cfg["steps"] = int(round(transient_s / h))
            runs.append(cfg)
    return runs


def _inner_runs(study: Study, base: dict, kind: str, table: dict, where: str) -> list[dict]:
    if kind == "ramp":
        return _ramp_runs(study, base, table, where)
    if kind == "return_map":
        return _return_map_runs(study, base, table, where)
    raise StudyError(study.path, "nested.inner", f"must be 'ramp' or 'return_map', got {kind!r}")


def expand(study: Study) -> list[RunSpec]:
    """The study's independent runs, in a fixed order (the order of the file's lists)."""
    p, d = study.path, study.data
    base = base_config(study)
    base.setdefault("sweep", {})
    kind = study.kind
    if kind == "single":
        cfgs = [base]
    elif kind == "grid":
        g = d.get("grid", {})
        params = g.get("parameters", {})
        axes = []
        for full, vals in params.items():
            unit, name = _split(p, f"grid.parameters.{full}", full)
            axes.append((unit, name, _numbers(p, f"grid.parameters.{full}", vals)))
        cfgs = []
        for d13 in _deltas(study, "grid", "initial_delta_13", None):
            combos = [[]]
            for unit, name, vals in axes:
                combos = [c + [(unit, name, v)] for c in combos for v in vals]
            for combo in combos:
                cfg = _with_initial(base, d13)
                for unit, name, v in combo:
                    _set_fixed(cfg, unit, name, v)
                cfgs.append(cfg)
    elif kind == "ramp":
        if "ramp" not in d:
            raise StudyError(p, "[ramp]", "a ramp study needs a [ramp] table")
        cfgs = _ramp_runs(study, base, d["ramp"], "ramp")
    elif kind == "return_map":
        if "return_map" not in d:
            raise StudyError(p, "[return_map]", "a return_map study needs a [return_map] table")
        cfgs = _return_map_runs(study, base, d["return_map"], "return_map")
    else:  # nested: an inner ramp or return map over a grid of body parameters
        n = d.get("nested", {})
        inner = n.get("inner", "ramp")
        if inner not in d:
            raise StudyError(p, f"[{inner}]", f"a nested study with inner = '{inner}' needs a [{inner}] table")
        cfgs = []
        for full, vals in n.get("parameters", {}).items():
            unit, name = _split(p, f"nested.parameters.{full}", full)
            for v in _numbers(p, f"nested.parameters.{full}", vals):
                b = copy.deepcopy(base)
                _set_fixed(b, unit, name, v)
                b["nested"] = {"parameter": full, "value": v}
                cfgs += _inner_runs(study, b, inner, d[inner], inner)
        if not cfgs:
            raise StudyError(p, "nested.parameters", "needs at least one 'body.NAME' = [values]")
    return [RunSpec(study.name, k, c) for k, c in enumerate(cfgs)]


def analysis_options(study: Study) -> dict[str, Any]:
    a = study.data.get("analysis", {})
    return {"n_strides": int(a.get("n_strides", 10)), "tol": float(a.get("tol_rad", 0.05)),
            "skip_s": float(a.get("skip_s", 0.0))}
