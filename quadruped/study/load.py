"""Steps 2 and 3 of loading a study: validate it, then expand it into its runs.

:func:`load_study` parses the file (quadruped.study.schema), resolves its system
(quadruped.study.system), checks the values (whole numbers of steps, durations, the kind's own
table by expanding it) for the full study and its quick variant alike, and returns a
:class:`Study`; :func:`expand` gives its runs through the kind registered under its name
(quadruped.study.registry), one :class:`cosim.config.RunConfig` per run.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cosim.config import RunConfig

from ..paper import DEFAULT_DELTA_13_READING, DELTA_13_READINGS, TWO_PI
from .errors import StudyError
from .registry import kinds
from . import overrides as O
from .schema import NUM, _check_schema, parse_study, whole_steps
from .system import SystemDef, check_parameter_names, check_run_parameter_names, resolve_system, unit_names

#: Longest run accepted without ``--allow-long`` (simulated s): 6e6 steps at 0.1 ms, about 15 min of one
#: core; a longer duration is usually a typo (and a time series of it may not fit in memory).
MAX_RUN_DURATION_S = 600.0
#: The macro step at which the body's stability is established over its documented parameter ranges
#: (docs/body.md, "Stability": at 1e-4 s with K_TL <= 3e6 N/m, D_TL <= 600 N s/m, sigma <= 1 N m s/rad;
#: the defaults diverge from 3e-4 s on, stiff legs from 2e-4 s); a larger step is warned about.
BODY_STABLE_STEP_S = 1e-4


def deep_merge(a: dict, b: dict, depth: int = 0, table: str = "") -> dict:
    """``a`` with ``b`` laid over it, table by table (b wins); a key that a kind's table replaces whole
    (its axes, its parameter box: Kind.replaced_whole) is replaced, not merged. How a ``[quick]``
    variant and a setting (cosim reproduce --setting) change a study."""
    whole_keys = {k.table: k.replaced_whole for k in kinds().values() if k.table}
    out = copy.deepcopy(a)
    for k, v in b.items():
        whole = depth == 1 and k in whole_keys.get(table, ())
        if isinstance(v, dict) and isinstance(out.get(k), dict) and not whole:
            out[k] = deep_merge(out[k], v, depth + 1, k if depth == 0 else table)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _check_study_table(p: Path, data: dict) -> None:
    s = data["study"]
    known = kinds()
    if s.get("kind", "single") not in known:
        from cosim.suggest import close_matches
        near = close_matches(str(s.get("kind")), known)
        hint = f" (did you mean {' or '.join(repr(n) for n in near)}?)" if near else ""
        raise StudyError(p, "study.kind", f"unknown kind {s.get('kind')!r}{hint}; expected one of {', '.join(known)}")
    if "duration_s" not in s and known[s.get("kind", "single")].needs_duration:
        raise StudyError(p, "study.duration_s", "missing")
    if s.get("until_settled") and not known[s.get("kind", "single")].needs_duration:
        raise StudyError(p, "study.until_settled", f"a {s.get('kind')} study's runs follow a schedule; only single "
                                                   f"and grid runs can end when Δ13 has settled")
    h = s.get("step_size_s", 1e-4)
    if not h > 0:
        raise StudyError(p, "study.step_size_s", f"must be > 0, got {h!r}")
    if "duration_s" in s:
        if not s["duration_s"] > 0:
            raise StudyError(p, "study.duration_s", f"must be > 0, got {s['duration_s']!r}")
        whole_steps(p, "study.duration_s", float(s["duration_s"]), float(h), 1)
    if s.get("scheme", "gauss-seidel") not in ("gauss-seidel", "jacobi"):
        raise StudyError(p, "study.scheme", f"must be 'gauss-seidel' or 'jacobi', got {s['scheme']!r}")
    rec = data.get("record", {})
    for i, name in enumerate(rec.get("timeseries", [])):
        if not isinstance(name, str) or name.count(".") != 1 or not all(name.split(".")):
            raise StudyError(p, f"record.timeseries[{i}]", f"must be 'unit.variable', got {name!r}")
    if rec.get("every_steps", 1) < 1:
        raise StudyError(p, "record.every_steps", f"must be >= 1, got {rec['every_steps']!r}")
    if "min_off_s" in rec:
        if rec["min_off_s"] < 0:
            raise StudyError(p, "record.min_off_s", f"must be >= 0, got {rec['min_off_s']!r}")
        whole_steps(p, "record.min_off_s", float(rec["min_off_s"]), float(h))
    a = data.get("analysis", {})
    if "n_strides" in a and a["n_strides"] < 2:
        raise StudyError(p, "analysis.n_strides", f"must be >= 2, got {a['n_strides']!r}")
    for key in ("tol_rad", "bandwidth_rad"):
        if key in a and not a[key] > 0:
            raise StudyError(p, f"analysis.{key}", f"must be > 0, got {a[key]!r}")
    if "skip_s" in a and a["skip_s"] < 0:
        raise StudyError(p, "analysis.skip_s", f"must be >= 0, got {a['skip_s']!r}")
    if "delta_13_reading" in a and a["delta_13_reading"] not in DELTA_13_READINGS:
        raise StudyError(p, "analysis.delta_13_reading", f"must be one of {', '.join(DELTA_13_READINGS)}, "
                                                         f"got {a['delta_13_reading']!r}")


def _warnings(data: dict) -> list[str]:
    """Accepted but suspicious values, said out loud."""
    out = []
    h = float(data["study"].get("step_size_s", 1e-4))
    if h > BODY_STABLE_STEP_S and "body" in unit_names(data):
        out.append(f"study.step_size_s = {h!r} s is above {BODY_STABLE_STEP_S:g} s, the step at which the "
                   f"body's explicit RK4 is known to be stable (docs/body.md, Stability: the defaults diverge "
                   f"from 3e-4 s, stiff legs from 2e-4 s): runs may diverge")
    deltas = []
    ini = data.get("initial", {})
    if "delta_13" in ini:
        deltas.append(("initial.delta_13", ini["delta_13"]))
    for kind in kinds().values():  # the initial Δ13 of every kind's table the study has
        deltas += kind.initial_deltas(data)
    for fld, v in deltas:
        if isinstance(v, NUM) and not 0 <= v < TWO_PI:
            out.append(f"{fld} = {v!r} rad is outside [0, 2π): it is used as {v % TWO_PI:.6g} rad (Eq. 5)")
    return out


@dataclass
class Study:
    path: Path
    text: str
    data: dict
    quick: bool = False
    warnings: list[str] = field(default_factory=list)
    system: SystemDef | None = None
    #: parameters fixed in every run ("unit.name", composites, controller.beta): an evaluation's parameter set
    fixed: dict[str, Any] = field(default_factory=dict)
    _runs: list[RunConfig] | None = None
    #: values given on the command line over the file's ({name: value}, quadruped.study.overrides)
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.data["study"].get("name", self.path.stem)

    @property
    def kind(self) -> str:
        return self.data["study"].get("kind", "single")

    @property
    def controller_fmu(self) -> str:
        u = self.system.units.get("controller") if self.system else None
        return u.fmu_ref if u else ""

    def fmu_path(self, unit: str = "controller") -> Path | None:
        return self.system.units[unit].fmu_path

    def runs(self) -> list[RunConfig]:
        if self._runs is None:
            self._runs = expand(self)
        return self._runs

    def analysis(self) -> dict[str, float | str]:
        """The [analysis] options with their defaults (used by the report and analysis)."""
        a = self.data.get("analysis", {})
        return {"n_strides": int(a.get("n_strides", 10)), "tol_rad": float(a.get("tol_rad", 0.05)),
                "skip_s": float(a.get("skip_s", 0.0)), "bandwidth_rad": float(a.get("bandwidth_rad", 0.15)),
                "delta_13_reading": str(a.get("delta_13_reading", DEFAULT_DELTA_13_READING))}


def load_study(path: str | Path, quick: bool = False, allow_long: bool = False, text: str | None = None,
               overrides: list[O.Override] | tuple = ()) -> Study:
    """Parse, validate and expand a study file; ``quick`` applies its [quick] overrides, then
    ``overrides`` (the command line's --set, --duration, --step-size: quadruped.study.overrides) are
    laid over the variant.

    Everything is checked before the first step, whichever variant is asked for: the schema of
    every table including ``[quick.*]``, finiteness, whole numbers of steps, the system, the kind's
    own table and its expansion, for the full study and for its quick variant, with the overrides."""
    p, text, data = parse_study(path, text)
    if quick and "quick" not in data:
        raise StudyError(p, "[quick]", "this study has no quick variant")
    overrides = list(overrides)
    frag, fields = O.fragment(p, data, overrides) if overrides else ({}, {})
    chosen = None
    for q in [False] + ([True] if "quick" in data else []):
        d = deep_merge(data, data["quick"]) if q else copy.deepcopy(data)
        d.pop("quick", None)
        d = deep_merge(d, frag)
        try:
            try:
                _check_schema(p, frag, units=unit_names(d, p))
                _check_study_table(p, d)
                study = Study(p, text, d, q, warnings=_warnings(d), system=resolve_system(p, d),
                              overrides=O.record(overrides))
                check_parameter_names(p, study.system, d, fields)
                _check_durations(p, study.runs(), allow_long)
                check_run_parameter_names(p, study.system, study.runs(), d,
                                          [k.table for k in kinds().values() if k.table and k.table in d])
                study.warnings += O.unused(study.runs(), frag, fields)
            except StudyError as e:  # a value the command line gave: say which option
                src = fields.get(e.field)
                if src:
                    raise StudyError(p, f"{e.field} ({src})", e.message) from None
                raise
        except StudyError as e:
            if q and not quick:  # checked although not asked for: say which variant
                raise StudyError(p, f"[quick] variant: {e.field}", e.message) from None
            raise
        if q == quick:
            chosen = study
    return chosen


def _check_durations(p: Path, runs: list[RunConfig], allow_long: bool) -> None:
    for r in runs:
        t = r.duration_s
        if t > MAX_RUN_DURATION_S and not allow_long:
            kind = kinds().get(str(r.meta.get("kind")))
            raise StudyError(p, "study.duration_s" if kind is not None and kind.needs_duration else
                             str(r.meta.get("kind")), f"run {r.index} lasts {t:g} s of simulated time, more than the "
                                                      f"maximum of {MAX_RUN_DURATION_S:g} s; give --allow-long if "
                                                      f"you mean it")
        if r.record.timeseries:
            rows = r.steps // r.record.every_steps + 1
            gib = rows * (len(r.record.timeseries) + 1) * 8 / 2 ** 30
            if gib > 2.0:
                raise StudyError(p, "record.every_steps", f"run {r.index} would record {rows} time-series rows "
                                                          f"({gib:.1f} GiB); record less often")


def expand(study: Study) -> list[RunConfig]:
    """Step 3: the study's independent runs, in a fixed order (the order of the file's lists), by the
    kind registered under its name. A study with command-line overrides says so in every run's meta
    (``overrides``: part of the run's identity and its row in runs.parquet)."""
    runs = kinds()[study.kind].configs(study)
    if study.overrides:
        said = ", ".join(f"{n}={v}" for n, v in study.overrides.items())
        runs = [replace(r, meta={**r.meta, "overrides": said}) for r in runs]
    return runs


def study_with_runs(study: Study, runs: list[RunConfig]) -> Study:
    """A copy of ``study`` whose runs are ``runs`` (e.g. with resolved FMU hashes)."""
    return replace(study, _runs=list(runs))
