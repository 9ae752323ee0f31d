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
    """Everything one run needs. ``run_id`` starts as a hash of ``config``; the execution replaces it
    with the hash of the full ``identity`` (config plus every unit's identity, cosim.identity)."""

    study: str
    index: int
    config: dict
    run_id: str = ""
    sweep: dict = field(default_factory=dict)
    identity: dict = field(default_factory=dict)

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
    warnings: list[str] = field(default_factory=list)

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


#: Longest run accepted without ``--allow-long`` (simulated s): 6e6 steps at 0.1 ms, about 15 min of one
#: core; a longer duration is usually a typo (and a time series of it may not fit in memory).
MAX_RUN_DURATION_S = 600.0
#: The macro step at which the body's stability is established over its documented parameter ranges
#: (docs/body.md, "Stability": at 1e-4 s with K_TL <= 3e6 N/m, D_TL <= 600 N s/m, sigma <= 1 N m s/rad;
#: the defaults diverge from 3e-4 s on, stiff legs from 2e-4 s); a larger step is warned about.
BODY_STABLE_STEP_S = 1e-4


def _type_name(want) -> str:
    return want.__name__ if isinstance(want, type) else "/".join(t.__name__ for t in want)


def _check_schema(path: Path, data: dict, prefix: str = "") -> None:
    """Every table and key is known and has the right type; ``[quick.*]`` by the same schema."""
    for table, value in data.items():
        where = f"{prefix}{table}"
        if prefix == "" and table == "quick":
            if not isinstance(value, dict):
                raise StudyError(path, "quick", "must be a table")
            for sub, v in value.items():
                if sub not in _SCHEMA["quick"]:
                    raise StudyError(path, f"[quick.{sub}]", f"unknown table; expected one of "
                                                             f"{', '.join(_SCHEMA['quick'])}")
            _check_schema(path, value, "quick.")
            continue
        if table not in _SCHEMA or table == "quick":
            raise StudyError(path, f"[{where}]", f"unknown table; expected one of "
                                                 f"{', '.join(t for t in _SCHEMA if t != 'quick')}")
        if not isinstance(value, dict):
            raise StudyError(path, where, "must be a table")
        for key, v in value.items():
            want = _SCHEMA[table].get(key)
            if want is None:
                raise StudyError(path, f"{where}.{key}", f"unknown field; expected one of "
                                                         f"{', '.join(_SCHEMA[table])}")
            if not isinstance(v, want) or isinstance(v, bool) and want is not bool:
                raise StudyError(path, f"{where}.{key}", f"must be {_type_name(want)}, got {type(v).__name__} {v!r}")
        for unit in ("controller", "body"):
            if table == unit:
                for k, v in value.get("parameters", {}).items():
                    if isinstance(v, bool) or not isinstance(v, (int, float)):
                        raise StudyError(path, f"{where}.parameters.{k}", f"must be a number, got {v!r}")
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


def _steps(path: Path, fld: str, seconds: float, h: float, minimum: int = 0) -> int:
    """A duration as an integer number of steps; it must be a whole number of steps (time is n·h)."""
    n = seconds / h
    k = int(round(n))
    if abs(n - k) > 1e-9 * max(1.0, abs(n)):
        raise StudyError(path, fld, f"{seconds!r} s is not a whole number of steps of step_size_s = {h!r} s "
                                    f"({n:.6g} steps); use e.g. {k * h:.10g} s")
    if k < minimum:
        raise StudyError(path, fld, f"{seconds!r} s is shorter than {minimum} step(s) of {h!r} s")
    return k


def _check_study_table(p: Path, data: dict) -> None:
    s = data["study"]
    if s.get("kind", "single") not in KINDS:
        raise StudyError(p, "study.kind", f"unknown kind {s.get('kind')!r}; expected one of {', '.join(KINDS)}")
    if "duration_s" not in s and s.get("kind", "single") in ("single", "grid"):
        raise StudyError(p, "study.duration_s", "missing")
    h = s.get("step_size_s", 1e-4)
    if not h > 0:
        raise StudyError(p, "study.step_size_s", f"must be > 0, got {h!r}")
    if "duration_s" in s:
        if not s["duration_s"] > 0:
            raise StudyError(p, "study.duration_s", f"must be > 0, got {s['duration_s']!r}")
        _steps(p, "study.duration_s", float(s["duration_s"]), float(h), 1)
    if s.get("scheme", "gauss-seidel") not in ("gauss-seidel", "jacobi"):
        raise StudyError(p, "study.scheme", f"must be 'gauss-seidel' or 'jacobi', got {s['scheme']!r}")
    ref = data.get("controller", {}).get("fmu", BUILTIN_PREFIX + "PhaseResetCPG")
    if ref.startswith(BUILTIN_PREFIX) and ref[len(BUILTIN_PREFIX):] not in BUILTIN_FMUS:
        raise StudyError(p, "controller.fmu", f"unknown built-in {ref!r}; built-ins: "
                                              f"{', '.join(BUILTIN_PREFIX + b for b in BUILTIN_FMUS)}")
    rec = data.get("record", {})
    for i, name in enumerate(rec.get("timeseries", [])):
        if not isinstance(name, str) or name.count(".") != 1 or not all(name.split(".")):
            raise StudyError(p, f"record.timeseries[{i}]", f"must be 'unit.variable', got {name!r}")
    if rec.get("every_steps", 1) < 1:
        raise StudyError(p, "record.every_steps", f"must be >= 1, got {rec['every_steps']!r}")
    if "min_off_s" in rec:
        if rec["min_off_s"] < 0:
            raise StudyError(p, "record.min_off_s", f"must be >= 0, got {rec['min_off_s']!r}")
        _steps(p, "record.min_off_s", float(rec["min_off_s"]), float(h))
    a = data.get("analysis", {})
    for key in ("n_strides",):
        if key in a and a[key] < 2:
            raise StudyError(p, f"analysis.{key}", f"must be >= 2, got {a[key]!r}")
    for key in ("tol_rad", "bandwidth_rad"):
        if key in a and not a[key] > 0:
            raise StudyError(p, f"analysis.{key}", f"must be > 0, got {a[key]!r}")
    if "skip_s" in a and a["skip_s"] < 0:
        raise StudyError(p, "analysis.skip_s", f"must be >= 0, got {a['skip_s']!r}")


def _warnings(data: dict) -> list[str]:
    """Accepted but suspicious values, said out loud."""
    out = []
    h = float(data["study"].get("step_size_s", 1e-4))
    if h > BODY_STABLE_STEP_S:
        out.append(f"study.step_size_s = {h!r} s is above {BODY_STABLE_STEP_S:g} s, the step at which the "
                   f"body's explicit RK4 is known to be stable (docs/body.md, Stability: the defaults diverge "
                   f"from 3e-4 s, stiff legs from 2e-4 s): runs may diverge")
    deltas = []
    ini = data.get("initial", {})
    if "delta_13" in ini:
        deltas.append(("initial.delta_13", ini["delta_13"]))
    for table in ("grid", "ramp"):
        for i, v in enumerate(data.get(table, {}).get("initial_delta_13", []) or []):
            deltas.append((f"{table}.initial_delta_13[{i}]", v))
    for i, v in enumerate(data.get("return_map", {}).get("transient_initial_delta_13", []) or []):
        deltas.append((f"return_map.transient_initial_delta_13[{i}]", v))
    for fld, v in deltas:
        if isinstance(v, (int, float)) and not 0 <= v < 2 * math.pi:
            out.append(f"{fld} = {v!r} rad is outside [0, 2π): it is used as {v % (2 * math.pi):.6g} rad (Eq. 5)")
    return out


def load_study(path: str | Path, quick: bool = False, allow_long: bool = False) -> Study:
    """Parse and check a study file; ``quick`` applies its [quick] overrides.

    Everything is checked before the first step, whichever variant is asked for: the schema of
    every table including ``[quick.*]``, finiteness, whole numbers of steps, the kind's own table
    and its expansion, for the full study and for its quick variant."""
    p = Path(path)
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
    if quick and "quick" not in data:
        raise StudyError(p, "[quick]", "this study has no quick variant")
    variants = [False] + ([True] if "quick" in data else [])
    chosen = None
    for q in variants:
        d = _deep_merge(data, data["quick"]) if q else copy.deepcopy(data)
        d.pop("quick", None)
        try:
            _check_study_table(p, d)
            study = Study(p, text, d, q, warnings=_warnings(d))
            runs = expand(study)
            _check_durations(p, runs, allow_long)
        except StudyError as e:
            if q and not quick:  # checked although not asked for: say which variant
                raise StudyError(p, f"[quick] variant: {e.field}", e.message) from None
            raise
        if q == quick:
            chosen = study
    return chosen


def _check_durations(p: Path, runs: list, allow_long: bool) -> None:
    for r in runs:
        t = r.config["steps"] * r.config["step_size_s"]
        if t > MAX_RUN_DURATION_S and not allow_long:
            raise StudyError(p, "study.duration_s" if r.config["kind"] in ("single", "grid") else r.config["kind"],
                             f"run {r.index} lasts {t:g} s of simulated time, more than the maximum of "
                             f"{MAX_RUN_DURATION_S:g} s; give --allow-long if you mean it")
        rec = r.config["record"]
        if rec["timeseries"]:
            rows = r.config["steps"] // rec["every_steps"] + 1
            gib = rows * (len(rec["timeseries"]) + 1) * 8 / 2 ** 30
            if gib > 2.0:
                raise StudyError(p, "record.every_steps", f"run {r.index} would record {rows} time-series rows "
                                                          f"({gib:.1f} GiB); record less often")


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
        "steps": int(round(float(s.get("duration_s", 0.0)) / h)),  # checked whole; ramps and maps set their own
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


def _check_swept_values(p: Path, fld: str, unit: str, name: str, values: list[float]) -> None:
    """Values a sweep gives a virtual parameter must be meaningful (the units check their own)."""
    if (unit, name) == ("controller", "beta"):
        for v in values:
            if not 0 < v < 1:
                raise StudyError(p, fld, f"duty factor β = {v!r} must lie strictly between 0 and 1 "
                                         f"(T_st = β T_sw/(1 − β), Eq. 3)")


def _ramp_runs(study: Study, base: dict, rp: dict, where: str) -> list[dict]:
    p = study.path
    unit, name = _split(p, f"{where}.parameter", rp.get("parameter"))
    mode = rp.get("mode", "staircase")
    if mode not in ("staircase", "continuous"):
        raise StudyError(p, f"{where}.mode", f"must be 'staircase' or 'continuous', got {mode!r}")
    h = base["step_size_s"]
    settle = float(rp.get("settle_s", 10.0))
    if settle < 0:
        raise StudyError(p, f"{where}.settle_s", f"must be >= 0, got {settle!r}")
    s0 = _steps(p, f"{where}.settle_s", settle, h)
    dirs = [(d, _numbers(p, f"{where}.{d}", rp[d], 2)) for d in ("up", "down") if d in rp]
    if not dirs:
        raise StudyError(p, where, "needs 'up = [from, to]' and/or 'down = [from, to]'")
    if mode == "staircase":
        for key in ("rate_per_s",):
            if key in rp:
                raise StudyError(p, f"{where}.{key}", "applies to mode = 'continuous' only")
        step = float(rp.get("step", 0.1))
        if not step > 0:
            raise StudyError(p, f"{where}.step", f"must be > 0 (the direction comes from 'up'/'down'), got {step!r}")
        dwell = float(rp.get("dwell_s", 5.0))
        if not dwell > 0:
            raise StudyError(p, f"{where}.dwell_s", f"must be > 0, got {dwell!r}")
        dn = _steps(p, f"{where}.dwell_s", dwell, h, 1)
    else:
        for key in ("step", "dwell_s"):
            if key in rp:
                raise StudyError(p, f"{where}.{key}", "applies to mode = 'staircase' only")
        rate = float(rp.get("rate_per_s", 0.01))
        if not rate > 0:
            raise StudyError(p, f"{where}.rate_per_s", f"must be > 0 (the direction comes from 'up'/'down'), "
                                                       f"got {rate!r}")
    runs = []
    for direction, (a, b) in dirs:
        if (b - a) * (1 if direction == "up" else -1) <= 0:
            raise StudyError(p, f"{where}.{direction}", f"[{a}, {b}] does not go {direction}")
        _check_swept_values(p, f"{where}.{direction}", unit, name, [a, b])
        if mode == "staircase":
            if step > abs(b - a) + 1e-12:
                raise StudyError(p, f"{where}.step", f"{step!r} is larger than the range {direction} [{a}, {b}] "
                                                     f"({abs(b - a):g}): only the first level would run")
            n_lv = int(math.floor(abs(b - a) / step + 1e-9)) + 1
            last = a + math.copysign(step * (n_lv - 1), b - a)
            if abs(last - b) > 1e-9 * max(1.0, abs(b)):
                study.warnings.append(f"{where}.step = {step!r} does not divide the range [{a}, {b}]: the "
                                      f"staircase {direction} stops at {round(last, 12)!r}")
        for d13 in _deltas(study, where.split(".")[0] if "." in where else where, "initial_delta_13", None):
            cfg = _with_initial(base, d13)
            cfg["direction"] = direction
            cfg[unit].update(_assign(cfg, unit, name, a))
            cfg[unit] = dict(sorted(cfg[unit].items()))
            cfg["sweep_parameter"] = f"{unit}.{name}"
            cfg["schedule"] = [[0, unit, _assign(cfg, unit, name, a), {f"{unit}.{name}": a}]]
            levels = []
            if mode == "staircase":
                levels.append({"start_step": 0, "end_step": s0, "value": a, "settle": True})
                for k in range(n_lv):
                    v = a + math.copysign(step * k, b - a)
                    v = round(v, 12)
                    st = s0 + k * dn
                    cfg["schedule"].append([st, unit, _assign(cfg, unit, name, v), {f"{unit}.{name}": v}])
                    levels.append({"start_step": st, "end_step": st + dn, "value": v, "settle": False})
                cfg["steps"] = s0 + n_lv * dn
            else:
                # the ramp's end is a whole number of steps; its values are exact at both ends
                n_ramp = max(1, int(round(abs(b - a) / rate / h)))
                cfg["ramps"] = [{"unit": unit, "name": name, "start_step": s0,
                                 "end_step": s0 + n_ramp, "from": a, "to": b,
                                 "every_steps": 100, "record_key": f"{unit}.{name}"}]
                cfg["steps"] = s0 + n_ramp
                levels.append({"start_step": 0, "end_step": s0, "value": a, "settle": True})
            cfg["levels"] = levels
            runs.append(cfg)
    return runs


def _return_map_runs(study: Study, base: dict, rm: dict, where: str) -> list[dict]:
    p = study.path
    unit, name = _split(p, f"{where}.parameter", rm.get("parameter"))
    values = _numbers(p, f"{where}.values", rm.get("values"))
    _check_swept_values(p, f"{where}.values", unit, name, values)
    h = base["step_size_s"]
    gain = float(rm.get("clamp_gain", 40.0))
    clamp_s, release_s = float(rm.get("clamp_s", 6.0)), float(rm.get("release_s", 4.0))
    for key, v in (("clamp_gain", gain), ("clamp_s", clamp_s), ("release_s", release_s)):
        if not v > 0:
            raise StudyError(p, f"{where}.{key}", f"must be > 0, got {v!r}")
    rel = _steps(p, f"{where}.clamp_s", clamp_s, h, 1)
    n_release = _steps(p, f"{where}.release_s", release_s, h, 1)
    targets = _numbers(p, f"{where}.clamp_delta_13", rm.get("clamp_delta_13", []), allow_empty=True)
    transients = _numbers(p, f"{where}.transient_initial_delta_13", rm.get("transient_initial_delta_13", []),
                          allow_empty=True)
    if not targets and not transients:
        raise StudyError(p, where, "needs clamp_delta_13 and/or transient_initial_delta_13")
    transient_s = float(rm.get("transient_s", clamp_s + release_s))
    if not transient_s > 0:
        raise StudyError(p, f"{where}.transient_s", f"must be > 0, got {transient_s!r}")
    n_transient = _steps(p, f"{where}.transient_s", transient_s, h, 1)
    runs = []
    for v in values:
        for x in targets:
            cfg = _with_initial(base, x)
            cfg["sweep"] = {}
            _set_fixed(cfg, unit, name, v)
            # Hold Δ13 (and Δ24) at x with temporary couplings (Eq. 6); then release to K = 0.
            hold = {"K_1_3": gain, "K_3_1": gain, "K_2_4": gain, "K_4_2": gain,
                    "Delta_1_3": x, "Delta_3_1": -x, "Delta_2_4": x, "Delta_4_2": -x}
            free = {"K_1_3": 0.0, "K_3_1": 0.0, "K_2_4": 0.0, "K_4_2": 0.0}
            cfg["controller"].update(hold)
            cfg["controller"] = dict(sorted(cfg["controller"].items()))
            cfg["schedule"] = [[rel, "controller", free, {"clamped": 0.0}]]
            cfg["clamp"] = {"target_delta_13": x, "release_step": rel, "gain": gain}
            cfg["steps"] = rel + n_release
            runs.append(cfg)
        for x in transients:
            cfg = _with_initial(base, x)
            cfg["sweep"] = {}
            _set_fixed(cfg, unit, name, v)
            cfg["clamp"] = {"target_delta_13": None, "release_step": 0, "gain": 0.0}
            cfg["steps"] = n_transient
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
            _check_swept_values(p, f"grid.parameters.{full}", unit, name, axes[-1][2])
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
            nvals = _numbers(p, f"nested.parameters.{full}", vals)
            _check_swept_values(p, f"nested.parameters.{full}", unit, name, nvals)
            for v in nvals:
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
