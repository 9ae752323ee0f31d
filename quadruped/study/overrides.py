"""Values given on the command line over a study file's: ``cosim run STUDY --set NAME=VALUE --duration S
--step-size S`` (fmpy's --start-values, --stop-time and --step-size; cosim-cli's -d and -b), so that a
parameter, the duration or the step can change without copying the TOML.

An override is a value the study file could hold, so it passes the file's checks: it becomes a
fragment of a study file (``{"body": {"parameters": {"f": 2.6}}}``) laid over the study (after its
``[quick]`` variant, so an override wins over both), checked by the file's schema and then by
everything :func:`quadruped.study.load_study` checks. A NAME is, in this order:

- a composite of quadruped.parameters (``system.knees=animal``, ``controller.K_lr=8``): the unit
  parameters it sets, which the study's units must have;
- ``UNIT.PARAM``: a parameter of a unit of the study's system (``[UNIT.parameters] PARAM``); that the
  unit has it is checked with the file's own parameters once the system is resolved
  (quadruped.study.system.check_parameter_names);
- ``TABLE.FIELD`` of the study's own tables (``study.scheme=jacobi``, ``initial.delta_13=1.6``,
  ``analysis.skip_s=2``, a kind's table), by that table's schema.

Each problem is a StudyError naming the study file and the option as given (``--set body.ff=2``),
with the names meant (cosim.suggest). The overrides are recorded in the manifest and in every run's
``meta`` (so a run's identity and its row in runs.parquet say that it was changed from the file).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from cosim.suggest import unknown

from .. import parameters as P
from .errors import StudyError
from .schema import NUM, _type_name, tables
from .system import unit_names

#: the option each named study field comes from when not from --set
OPTION_FIELDS = {"study.duration_s": "--duration", "study.step_size_s": "--step-size"}
#: names that are not parameters of a unit: said what to give instead
VIRTUAL_HINTS = {"controller.beta": "the duty factor β is set through T_st (Eq. 3: T_st = β T_sw/(1 − β)); "
                                    "give --set controller.T_st=..."}


@dataclass(frozen=True)
class Override:
    """One value over the study file's: ``name`` as given (``body.f``, ``system.knees``,
    ``study.duration_s``), its ``value`` (a TOML value), and the option that gave it (``source``)."""
    name: str
    value: Any
    source: str


def parse_value(text: str) -> Any:
    """A value as TOML reads it (2.6, 5, true, "x", [1, 2]); a bare word that is not TOML (animal,
    jacobi) is a string, and a number TOML does not accept (.5, 5.) a float."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        try:
            return float(text)
        except ValueError:
            return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` of a ``--set`` (a ValueError says what is wrong)."""
    name, eq, raw = text.partition("=")
    name, raw = name.strip(), raw.strip()
    if not eq or not name or not raw:
        raise ValueError(f"--set {text}: expected NAME=VALUE, e.g. --set body.f=2.6 or --set system.knees=animal")
    if name.count(".") < 1 or not all(name.split(".")):
        raise ValueError(f"--set {text}: NAME must be UNIT.PARAMETER, a composite such as system.knees, or "
                         f"TABLE.FIELD such as study.scheme; got {name!r}")
    return name, parse_value(raw)


def from_options(sets: Iterable[str] = (), duration_s: float | None = None,
                 step_size_s: float | None = None) -> list[Override]:
    """The overrides of the command line's ``--set`` (each NAME once), ``--duration`` and ``--step-size``."""
    out: dict[str, Override] = {}
    for text in sets or ():
        name, value = parse_assignment(text)
        if name in out:
            raise ValueError(f"--set {text}: {name} is given twice ({out[name].source})")
        out[name] = Override(name, value, f"--set {text}")
    for opt, name, value in (("--duration", "study.duration_s", duration_s),
                             ("--step-size", "study.step_size_s", step_size_s)):
        if value is not None:
            if name in out:
                raise ValueError(f"{opt} {value:g} and {out[name].source} both set {name}")
            out[name] = Override(name, value, f"{opt} {value:g}")
    return list(out.values())


def from_record(record: dict[str, Any]) -> list[Override]:
    """The overrides a manifest recorded (:func:`record`), to plan the same study again (cosim status)."""
    return [Override(n, v, f"--set {n}={v}") for n, v in record.items()]


def record(overrides: Iterable[Override]) -> dict[str, Any]:
    """{name: value}, sorted: what the manifest holds of the overrides."""
    return {o.name: o.value for o in sorted(overrides, key=lambda o: o.name)}


def label(overrides: Iterable[Override]) -> str:
    """'body.f=2.6, study.duration_s=5': the overrides in one line (a run's meta, messages)."""
    return ", ".join(f"{n}={v}" for n, v in record(overrides).items())


def _check_number(path: Path, o: Override, what: str) -> None:
    if isinstance(o.value, bool) or not isinstance(o.value, NUM):
        raise StudyError(path, o.source, f"{what} must be a number, got {o.value!r}")
    if not math.isfinite(o.value):
        raise StudyError(path, o.source, f"{what} must be a finite number, got {o.value!r}")


def fragment(path: Path, data: dict, overrides: list[Override]) -> tuple[dict, dict[str, str]]:
    """The overrides as a fragment of a study file, and {field of the file: the option} for errors.

    ``data`` is the study file's (for its units and kind)."""
    units = unit_names(data, path)
    schema = tables()
    frag: dict[str, dict] = {}
    fields: dict[str, str] = {}
    set_by: dict[str, str] = {}   # "unit.param" -> the option that set it

    def put(o: Override, unit: str, params: dict) -> None:
        for k, v in params.items():
            full = f"{unit}.{k}"
            if full in set_by:
                raise StudyError(path, o.source, f"sets {full}, which {set_by[full]} sets too")
            set_by[full] = o.source
            frag.setdefault(unit, {}).setdefault("parameters", {})[k] = v
            fields[f"{unit}.parameters.{k}"] = o.source

    for o in overrides:
        head, _, rest = o.name.partition(".")
        if P.is_composite(o.name):
            try:
                values = P.expand(o.name, o.value)
            except ValueError as e:
                raise StudyError(path, o.source, str(e)) from None
            missing = [u for u in values if u not in units]
            if missing:
                raise StudyError(path, o.source, f"{o.name} sets parameters of unit '{missing[0]}', which this "
                                                 f"study does not have (its units: {', '.join(sorted(units))})")
            for u, params in values.items():
                put(o, u, params)
        elif o.name in VIRTUAL_HINTS:
            raise StudyError(path, o.source, VIRTUAL_HINTS[o.name])
        elif head in units:
            if "." in rest:
                raise StudyError(path, o.source, f"expected {head}.PARAMETER, got {o.name!r}")
            _check_number(path, o, f"{o.name} (a parameter of unit '{head}')")
            put(o, head, {rest: o.value})
        elif head in schema and head not in units:
            if "." in rest:
                raise StudyError(path, o.source, f"expected {head}.FIELD, got {o.name!r}")
            want = schema[head].get(rest)
            if want is None:
                raise StudyError(path, o.source, unknown(f"field of [{head}]", rest, schema[head]))
            v = o.value
            if want == NUM and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)   # --duration 5: a duration in seconds
            if not isinstance(v, want) or isinstance(v, bool) and want is not bool:
                raise StudyError(path, o.source, f"{o.name} must be {_type_name(want)}, got {type(v).__name__} "
                                                 f"{v!r}")
            if isinstance(v, float) and not math.isfinite(v):
                raise StudyError(path, o.source, f"{o.name} must be a finite number, got {v!r}")
            frag.setdefault(head, {})[rest] = v
            fields[o.name] = o.source
        elif head == "system":
            raise StudyError(path, o.source, unknown("composite", o.name,
                                                     [c for c in P.COMPOSITES if c.startswith("system.")]))
        else:
            raise StudyError(path, o.source, unknown("unit or table", head, sorted(units) + list(schema)
                                                     + ["system"])
                             + "; NAME is UNIT.PARAMETER, a composite (system.knees, ...) or TABLE.FIELD")
    if "study.duration_s" in fields:
        from .registry import kinds
        kind = frag.get("study", {}).get("kind", data.get("study", {}).get("kind", "single"))
        k = kinds().get(kind)
        if k is not None and not k.needs_duration:
            raise StudyError(path, fields["study.duration_s"], f"a {kind} study's runs last as its own table says; "
                                                               f"a duration applies to single and grid studies")
    return frag, fields


def unused(runs, frag: dict, fields: dict[str, str]) -> list[str]:
    """Warnings for unit parameters the overrides set that a run's own sweep sets otherwise (a grid's or
    a ramp's value wins over an override)."""
    out = []
    for unit, table in frag.items():
        for k, v in (table.get("parameters", {}) if isinstance(table, dict) else {}).items():
            for r in runs:
                try:
                    got = r.unit(unit).parameters.get(k)
                except KeyError:
                    continue
                if got is not None and got != v:
                    out.append(f"{fields[f'{unit}.parameters.{k}']}: run {r.index} has {unit}.{k} = {got!r} from "
                               f"the study's own table, which takes precedence")
                    break
    return out
