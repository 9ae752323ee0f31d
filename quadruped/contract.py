"""The quadruped-controller contract in machine-readable form, and the conformance check.

docs/controller-contract.md is the prose; QUADRUPED_CONTROLLER here is what
``cosim inspect FMU --contract quadruped-controller`` and ``cosim validate`` check,
so a swapped controller FMU is refused before the first step with a table that
says what is missing or wrong, instead of failing somewhere inside a run.

Optional variables form **features** (``VarSpec.feature``): a study that needs one (a
return map needs ``clamp``) passes it to ``check_fmu(..., features=...)``, and then its
variables are required.

    from quadruped.contract import check_fmu
    rep = check_fmu("fmus/KuramotoCPG.fmu")
    print(rep.table()); assert rep.ok
"""
from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, NamedTuple

from cosim.unit import Variable

OK, WARN, FAIL = "ok", "warning", "FAIL"
#: wall-clock limit of the behavioural stage (about 3 s for the built-ins)
BEHAVIOUR_TIMEOUT_S = 120.0
REQUIRED, RECOMMENDED, OPTIONAL = "required", "recommended", "optional"


@dataclass(frozen=True)
class VarSpec:
    """One variable of the contract. ``level``: required (missing = FAIL), recommended (missing =
    warning: some study features need it), optional (used when present; if present it must match)."""
    name: str
    type: str        # "Real" | "Integer" | "Boolean"
    causality: str   # "input" | "output" | "parameter"
    unit: str        # for Real: the unit that must be declared ("" = any); informative otherwise
    level: str
    meaning: str
    feature: str = ""  # an optional feature this variable belongs to (required when a study needs it)


@dataclass(frozen=True)
class Contract:
    name: str
    fmi_version: str
    step_size_s: float        # the master's default communication step
    variables: tuple[VarSpec, ...]

    def names(self, level: str | None = None) -> list[str]:
        return [v.name for v in self.variables if level is None or v.level == level]


def _quadruped_variables() -> tuple[VarSpec, ...]:
    L = range(1, 5)
    v = [VarSpec(f"contact_{i}", "Boolean", "input", "", REQUIRED,
                 f"true while the tip of limb {i} touches the ground") for i in L]
    v += [VarSpec(f"phase_{i}", "Real", "output", "rad", REQUIRED,
                  f"oscillator phase of limb {i} in [0, 2pi); 0 = PEP") for i in L]
    v += [VarSpec(f"theta_ref_{i}_{j}", "Real", "output", "rad", REQUIRED,
                  f"target angle of joint {j} of limb {i}") for i in L for j in (1, 2)]
    v += [VarSpec("T_sw", "Real", "parameter", "s", REQUIRED, "swing duration (Eq. 3); with T_st gives phi_AEP"),
          VarSpec("T_st", "Real", "parameter", "s", REQUIRED, "stance duration (Eq. 3); the speed knob of studies")]
    v += [VarSpec("D", "Real", "parameter", "m", RECOMMENDED,
                  "distance AEP-PEP of the stance line (the stride length is S = (T_sw + T_st)/T_st D, Eq. 3)")]
    v += [VarSpec("ramp_time", "Real", "parameter", "s", OPTIONAL,
                  "stride ramp: the AEP-PEP distance grows from 0 (standing, the t = 0 posture) to D over "
                  "ramp_time; the quick studies shorten it", "stride-ramp")]
    v += [VarSpec(f"phi0_{i}", "Real", "parameter", "rad", RECOMMENDED,
                  f"initial phase of limb {i}; a study's [initial] delta_13 sets phi0_1..4") for i in L]
    v += [VarSpec(f"landings_{i}", "Integer", "output", "", OPTIONAL,
                  f"landing counter of limb {i}: its increments are the recorded landing events",
                  "landing-counters") for i in L]
    v += [VarSpec(f"phi_land_{i}", "Real", "output", "rad", OPTIONAL,
                  f"phase of limb {i} at its last landing (recorded as phi_land)", "landing-phase") for i in L]
    v += [VarSpec("clamp_gain", "Real", "parameter", "1/s", OPTIONAL,
                  "gain K_c of clamp terms -K_c sin(phi_1 - phi_3 - clamp_delta_13) (and 3-1, 2-4, 4-2) added to "
                  "Eq. 6; 0 = no clamp; tunable (a return map releases it)", "clamp"),
          VarSpec("clamp_delta_13", "Real", "parameter", "rad", OPTIONAL,
                  "the Delta_13 = Delta_24 the clamp holds while clamp_gain > 0", "clamp")]
    return tuple(v)


#: What each optional feature is for (docs/controller-contract.md).
FEATURES = {
    "landing-counters": "landing events are the controller's own (else detected from the body's contacts)",
    "landing-phase": "the phase before a reset is recorded as phi_land",
    "clamp": "clamp-and-release return maps (kind = 'return_map', Fig. 7)",
    "stride-ramp": "a study sets ramp_time (the quick variants shorten the start)",
}

#: What the body expects of a controller's behaviour (checked by quadruped.behaviour, PASS/FAIL with
#: the measured numbers): the defaults of body_exudyn.params unless a study's body says otherwise.
BEHAVIOUR = (
    "at t = 0 the forward kinematics of theta_ref (links l_upper, l_lower = 0.08 m) puts every tip under "
    "its hip (|x| <= 5 mm); a limb in stance (phase >= phi_AEP) at the body's stance depth stance_depth0 "
    "(0.14 m, +- 1 mm), a limb in swing at most 30 mm above it",
    "knees bend to the body's side: fore knees forward (theta2 > 0, knee_dir_fore = +1), hind knees backward "
    "(theta2 < 0, knee_dir_hind = -1)",
    "in free running (no contact) the phases advance at omega = 2 pi/(T_sw + T_st) (Eq. 3), within 2 %",
    "on a flat ground at the stance depth, every swing lifts the tip at least 5 mm and every stance moves it "
    "at least 10 mm backwards",
    "no joint target changes by more than 0.02 rad in one 0.1 ms step (what the PD joints can follow)",
    "a landing counter rises by 1, only on a step whose contact is true",
)


QUADRUPED_CONTROLLER = Contract("quadruped-controller", "2.0", 1e-4, _quadruped_variables())
CONTRACTS: dict[str, Contract] = {QUADRUPED_CONTROLLER.name: QUADRUPED_CONTROLLER}


class Row(NamedTuple):
    item: str
    expected: str
    found: str
    status: str   # OK | WARN | FAIL


@dataclass
class ConformanceReport:
    """Result of a conformance check: ``ok`` is False as soon as one row is FAIL."""
    source: str
    contract: str
    rows: list[Row] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not any(r.status == FAIL for r in self.rows)

    @property
    def problems(self) -> list[Row]:
        return [r for r in self.rows if r.status == FAIL]

    @property
    def warnings(self) -> list[Row]:
        return [r for r in self.rows if r.status == WARN]

    def row(self, item: str) -> Row | None:
        return next((r for r in self.rows if r.item == item), None)

    def table(self) -> str:
        """A readable fixed-width table, problems first, then a one-line verdict."""
        order = {FAIL: 0, WARN: 1, OK: 2}
        rows = sorted(self.rows, key=lambda r: order.get(r.status, 3))
        head = Row("item", "expected", "found", "status")
        cols = list(zip(*([head] + rows)))
        w = [min(max(len(str(x)) for x in c), cap) for c, cap in zip(cols, (34, 44, 80, 7))]

        def fmt(r: Row) -> str:
            cells = [str(x) if len(str(x)) <= wi else str(x)[:wi - 1] + "…" for x, wi in zip(r, w)]
            return "  ".join(c.ljust(wi) for c, wi in zip(cells, w)).rstrip()
        lines = [f"{self.source}: contract {self.contract}", fmt(head), "  ".join("-" * x for x in w)]
        lines += [fmt(r) for r in rows]
        n_f, n_w = len(self.problems), len(self.warnings)
        lines.append(f"=> conforms ({n_w} warning(s))" if self.ok
                     else f"=> does NOT conform: {n_f} problem(s), {n_w} warning(s)")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def _describe(v: Variable) -> str:
    unit = f" [{v.unit}]" if v.unit else ""
    return f"{v.type.value} {v.causality.value}{unit}"


def check_variables(variables: Mapping[str, Variable], contract: Contract = QUADRUPED_CONTROLLER,
                    features: tuple[str, ...] = ()) -> list[Row]:
    """Rows for the contract's variables: missing, wrong type, causality or unit. The variables of the
    ``features`` asked for are required."""
    rows: list[Row] = []
    for spec in contract.variables:
        exp = f"{spec.type} {spec.causality}" + (f" [{spec.unit}]" if spec.unit and spec.type == "Real" else "")
        v = variables.get(spec.name)
        if v is None:
            if spec.level == REQUIRED:
                rows.append(Row(spec.name, exp, "missing", FAIL))
            elif spec.feature and spec.feature in features:
                rows.append(Row(spec.name, exp + f" (feature '{spec.feature}': {FEATURES[spec.feature]})",
                                "missing", FAIL))
            elif spec.level == RECOMMENDED:
                rows.append(Row(spec.name, exp + " (recommended)", "missing", WARN))
            continue
        found = _describe(v)
        bad = []
        if v.type.value != spec.type:
            bad.append(f"type {v.type.value}")
        if v.causality.value != spec.causality:
            bad.append(f"causality {v.causality.value}")
        if bad:
            rows.append(Row(spec.name, exp, found + ": wrong " + ", ".join(bad), FAIL))
        elif spec.type == "Real" and spec.unit and not v.unit:
            rows.append(Row(spec.name, exp, found + " (no unit declared)", WARN))
        elif spec.type == "Real" and spec.unit and v.unit != spec.unit:
            rows.append(Row(spec.name, exp, found + f": wrong unit {v.unit!r}", FAIL))
        else:
            rows.append(Row(spec.name, exp, found, OK))
    # landing counters are used only as a complete set (LandingRecorder)
    counters = [f"landings_{i}" for i in range(1, 5)]
    have = [c for c in counters if c in variables]
    if contract is QUADRUPED_CONTROLLER:
        if not have:
            rows.append(Row("landing events", "landings_1..4 (optional)", "absent: detected from body contacts", OK))
        elif len(have) < 4:
            rows.append(Row("landing events", "all of landings_1..4 or none", f"only {', '.join(have)}: "
                            "ignored, landings detected from body contacts", WARN))
    return rows


def _step_row(cs, default_experiment, h: float) -> Row:
    """Variable step size, or a fixed one the master's constant step h is compatible with."""
    exp = f"variable, or fixed dividing {h:g} s"
    if cs.canHandleVariableCommunicationStepSize:
        return Row("step size", exp, "canHandleVariableCommunicationStepSize = true", OK)
    step = getattr(default_experiment, "stepSize", None) if default_experiment is not None else None
    if step in (None, ""):
        return Row("step size", exp, "fixed step, size not stated (no DefaultExperiment stepSize); "
                   f"the master uses a constant {h:g} s", WARN)
    step = float(step)
    ratio = h / step if step > 0 else math.inf
    if step > 0 and abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1:
        return Row("step size", exp, f"fixed step {step:g} s (DefaultExperiment)", OK)
    return Row("step size", exp, f"fixed step {step:g} s (DefaultExperiment): incompatible with {h:g} s", FAIL)


def _fmi_version(path) -> str | None:
    """fmiVersion of the FMU's modelDescription.xml, or None when the file cannot be read as one."""
    import xml.etree.ElementTree as ET
    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None
    return root.get("fmiVersion")


def study_parameter_names(study, unit: str = "controller") -> dict[str, list[str]]:
    """The parameters of ``unit`` a study file names, in either variant (full and [quick]), with where:
    its [UNIT.parameters] and [units.UNIT] tables, swept or screened 'UNIT.NAME' keys."""
    from .study import parse_study
    _, _, data = parse_study(study.path, study.text)
    out: dict[str, list[str]] = {}

    def add(names, where):
        for n in names:
            out.setdefault(n, [])
            if where not in out[n]:
                out[n].append(where)

    for prefix, d in (("", data), ("quick.", data.get("quick", {}))):
        if not isinstance(d, dict):
            continue
        add(d.get(unit, {}).get("parameters", {}) if isinstance(d.get(unit), dict) else {},
            f"[{prefix}{unit}.parameters]")
        add(d.get("units", {}).get(unit, {}).get("parameters", {}), f"[{prefix}units.{unit}]")
        for table, key in (("grid", "parameters"), ("nested", "parameters"), ("sensitivity", "parameters"),
                           ("calibrate", "parameters")):
            t = d.get(table, {})
            names = t.get(key, {}) if isinstance(t, dict) else {}
            add([k.split(".", 1)[1] for k in names if isinstance(k, str) and k.startswith(unit + ".")],
                f"[{prefix}{table}.{key}]")
        for table in ("ramp", "return_map"):
            par = d.get(table, {}).get("parameter", "") if isinstance(d.get(table), dict) else ""
            if isinstance(par, str) and par.startswith(unit + "."):
                add([par.split(".", 1)[1]], f"[{prefix}{table}] parameter")
    out.pop("beta", None)  # the virtual duty factor, set through T_st
    return out


def requirements(study) -> tuple[str, ...]:
    """The optional contract features a study needs of its controller (either variant)."""
    inner = study.data.get("nested", {}).get("inner", "ramp") if study.kind == "nested" else study.kind
    need = ["clamp"] if inner == "return_map" else []
    names = study_parameter_names(study)
    for spec in QUADRUPED_CONTROLLER.variables:
        if spec.feature and spec.causality == "parameter" and spec.name in names and spec.feature not in need:
            need.append(spec.feature)
    return tuple(need)


def non_contract_parameters(study, contract: Contract = QUADRUPED_CONTROLLER) -> dict[str, list[str]]:
    """The controller parameters a study sets that the contract does not list (a controller swapped in
    may not have them): name -> where in the file (both variants)."""
    known = {v.name for v in contract.variables if v.causality == "parameter"}
    return {n: w for n, w in study_parameter_names(study).items() if n not in known}


def check_fmu(path: str | os.PathLike, contract: Contract | str = QUADRUPED_CONTROLLER,
              step_size_s: float | None = None, features: tuple[str, ...] = (), behaviour: bool = False,
              parameters: Mapping[str, float] | None = None, posture=None) -> ConformanceReport:
    """Check an FMU file against *contract* (default: the quadruped controller). Never raises for a
    bad FMU: every problem is a FAIL row. ``step_size_s`` is the master's step (default 1e-4 s).

    ``behaviour``: when the interface conforms, also drive the FMU alone (quadruped.behaviour, in a
    child process: a crashing FMU is a FAIL row) with ``parameters`` against the body ``posture``."""
    rep = _check_interface(path, contract, step_size_s, features)
    if behaviour:
        rep.rows.extend(behaviour_rows(path, parameters, posture, step_size_s or 1e-4) if rep.ok else
                        [Row("behaviour", "checked once the interface conforms", "not checked", FAIL)])
    return rep


def behaviour_rows(path, parameters=None, posture=None, h: float = 1e-4) -> list[Row]:
    from cosim.child import ChildCrashed, ChildError, ChildTimeout, shared_child
    try:
        rows = shared_child().call("quadruped.behaviour:behaviour_task", (str(path), dict(parameters or {}),
                                                                           posture, h), timeout_s=BEHAVIOUR_TIMEOUT_S)
    except ChildCrashed as e:
        return [Row("behaviour", "the FMU runs", f"the process crashed ({e.reason})", FAIL)]
    except ChildError as e:
        return [Row("behaviour", "the FMU runs", str(e).splitlines()[0][:200], FAIL)]
    except ChildTimeout:
        return [Row("behaviour", f"the scripted runs end within {BEHAVIOUR_TIMEOUT_S:g} s",
                    "timed out (the FMU hangs or is very slow)", FAIL)]
    return [Row(*r) for r in rows]


def _check_interface(path, contract, step_size_s, features) -> ConformanceReport:
    import fmpy

    from cosim.fmu_unit import FmuLoadError, read_fmu_description, variables_from_description
    if isinstance(contract, str):
        if contract not in CONTRACTS:
            raise ValueError(f"unknown contract {contract!r}; known: {', '.join(CONTRACTS)}")
        contract = CONTRACTS[contract]
    h = contract.step_size_s if step_size_s is None else float(step_size_s)
    rep = ConformanceReport(str(path), contract.name)
    ver = _fmi_version(path)  # first, so an FMI 3.0 FMU is named as such, not as unreadable
    if ver is not None and ver != contract.fmi_version:
        note = f"{ver}: FMI {ver} is not supported" if ver.startswith("3") else f"{ver}: not supported"
        rep.rows.append(Row("FMI version", contract.fmi_version, note, FAIL))
        return rep
    try:
        md = read_fmu_description(path)
    except FmuLoadError as e:
        rep.rows.append(Row("FMU file", "an FMU: zip with modelDescription.xml", str(e).split(": ", 2)[-1], FAIL))
        return rep
    rep.rows.append(Row("FMI version", contract.fmi_version, str(md.fmiVersion), OK))
    cs = md.coSimulation
    kinds = [k for k, x in (("co-simulation", cs), ("model exchange", md.modelExchange)) if x is not None]
    if cs is None:
        rep.rows.append(Row("co-simulation", "CoSimulation element", ", ".join(kinds) + " only" if kinds
                            else "neither", FAIL))
    else:
        rep.rows.append(Row("co-simulation", "CoSimulation element", ", ".join(kinds), OK))
        plat = fmpy.platform
        binary = f"binaries/{plat}/{cs.modelIdentifier}{fmpy.sharedLibraryExtension}"
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if binary in names:
            rep.rows.append(Row("binary", f"{plat} shared library", binary, OK))
        else:
            src = any(n.startswith("sources/") for n in names)
            rep.rows.append(Row("binary", f"{plat} shared library", f"no {binary}" +
                                (" (sources/ present: compile it first)" if src else ""), FAIL))
        rep.rows.append(_step_row(cs, md.defaultExperiment, h))
        if cs.canBeInstantiatedOnlyOncePerProcess:
            rep.rows.append(Row("instances", "many per process", "canBeInstantiatedOnlyOncePerProcess = true: "
                                "run each study run in its own process", WARN))
        if cs.needsExecutionTool:
            rep.rows.append(Row("execution tool", "none needed", "needsExecutionTool = true (pythonfmu: runs its "
                                "script in a Python 3 of the importing process, or libpython3)", WARN))
    try:
        variables = variables_from_description(md)
    except ValueError as e:  # an unknown causality/variability string
        rep.rows.append(Row("ModelVariables", "FMI 2.0 attributes", str(e), FAIL))
        return rep
    rep.rows.extend(check_variables(variables, contract, features))
    return rep


def check_unit(unit, contract: Contract = QUADRUPED_CONTROLLER) -> ConformanceReport:
    """The variable part of the contract for a unit already loaded (an FmuUnit or any cosim Unit)."""
    rep = ConformanceReport(str(getattr(unit, "path", unit.name)), contract.name)
    rep.rows.extend(check_variables(unit.variables, contract))
    return rep


def contract_markdown(contract: Contract = QUADRUPED_CONTROLLER) -> str:
    """The variable table of docs/controller-contract.md, generated from the contract."""
    lines = ["| name | type | causality | unit | level | meaning |", "|---|---|---|---|---|---|"]
    for v in contract.variables:
        lines.append(f"| `{v.name}` | {v.type} | {v.causality} | {v.unit or '–'} | {v.level} | {v.meaning} |")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m quadruped.contract FMU...
    import sys
    code = 0
    for p in sys.argv[1:]:
        r = check_fmu(Path(p))
        print(r.table())
        code |= 0 if r.ok else 1
    raise SystemExit(code)
