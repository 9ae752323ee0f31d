"""The system as SSP 1.0 (Modelica Association, System Structure and Parameterization): export and run.

`cosim export-ssp STUDY.toml -o system.ssp` writes one run of a study as an SSP archive:

    SystemStructure.ssd          the system: one Component per unit (an FMU in resources/), its
                                 connectors (every input and output, with units), the connections,
                                 the units used, and a DefaultExperiment (stopTime = the run's
                                 duration)
    resources/<FMU>.fmu          the units; the Exudyn body as QuadrupedBody.fmu (quadruped.body_fmu)
    resources/<unit>.ssv         the run's parameter values of each unit (SSV 1.0), bound to its
                                 component by a ParameterBinding

What SSP 1.0 cannot say is kept in one annotation of the DefaultExperiment (type
``org.quadruped-cosim.run``, JSON): the communication step, the stepping scheme and order, what to
record, the observers (landing events) and the run's schedule. Any SSP tool can run the system from
the SSD and SSV alone; `cosim run system.ssp` also reads the annotation, so it runs exactly the run
that was exported (tests/test_ssp.py checks both).
"""
from __future__ import annotations

import hashlib
import json
import tempfile
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
ANNOTATION = "org.quadruped-cosim.run"
RUN_NS = "urn:quadruped-cosim:run"   # the annotation's one element, <qc:Run>, holds the run as JSON
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSV_TYPE = "application/x-ssp-parameter-set"


class SspError(ValueError):
    """A problem with an SSP file or an export; names the file."""


def _attr(**kw) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None and v != "")


def _fmu_of(unit, h: float) -> Path:
    """The unit's FMU file: its own, or the body's FMU for the in-process Exudyn body."""
    if unit.fmu:
        return Path(unit.fmu)
    if unit.type == "body_exudyn:BodyUnit":
        from .builtins import resolve_builtin
        return Path(resolve_builtin("QuadrupedBody"))
    raise SspError(f"unit '{unit.name}' is a Python unit ({unit.type}): an SSP file needs every unit as an FMU")


def _variables(fmu: Path):
    from cosim.fmu_unit import read_fmu_description, variables_from_description
    return variables_from_description(read_fmu_description(fmu))


def _value_xml(v, value) -> str:
    t = v.type.value
    if t == "Real":
        return f"<ssv:Real value={quoteattr(repr(float(value)))}{_attr(unit=v.unit)}/>"
    if t == "Integer":
        return f"<ssv:Integer value=\"{int(value)}\"/>"
    if t == "Boolean":
        return f"<ssv:Boolean value=\"{'true' if bool(value) else 'false'}\"/>"
    raise SspError(f"parameter {v.name}: type {t} is not supported in the SSV")


def _ssv(name: str, variables, parameters) -> str:
    rows = []
    for pname, value in sorted(parameters.items()):
        v = variables.get(pname)
        if v is None:
            raise SspError(f"parameter {name}.{pname}: the FMU has no such variable")
        rows.append(f"<ssv:Parameter name={quoteattr(pname)}>{_value_xml(v, value)}</ssv:Parameter>")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            f"<ssv:ParameterSet xmlns:ssv=\"{NS['ssv']}\" xmlns:ssc=\"{NS['ssc']}\" version=\"1.0\" "
            f"name={quoteattr(name)}><ssv:Parameters>{''.join(rows)}</ssv:Parameters></ssv:ParameterSet>\n")


def _unit_definitions(units: set[str]) -> str:
    from .body_fmu import BASE_UNITS
    from controllers.variables import UNITS as CPG_UNITS
    table = {**CPG_UNITS, **BASE_UNITS}
    out = []
    for u in sorted(units):
        base = table.get(u)
        if base is None:
            continue
        out.append(f"<ssc:Unit name={quoteattr(u)}><ssc:BaseUnit{_attr(**{k: e for k, e in base.items()})}/>"
                   f"</ssc:Unit>")
    return f"<ssd:Units>{''.join(out)}</ssd:Units>" if out else ""


def export_ssp(cfg, dest: Path, description: str = "") -> Path:
    """Write one RunConfig as an SSP archive (see the module docstring)."""
    dest = Path(dest)
    fmus = {u.name: _fmu_of(u, cfg.step_size_s) for u in cfg.units}
    for name, f in fmus.items():
        if not f.is_file():
            raise SspError(f"unit '{name}': FMU not found: {f}")
    variables = {name: _variables(f) for name, f in fmus.items()}
    members: dict[str, bytes] = {}
    used_units: set[str] = set()
    comps = []
    for u in cfg.units:
        fmu = fmus[u.name]
        src = f"resources/{fmu.name}"
        members[src] = fmu.read_bytes()
        conns = []
        for v in variables[u.name].values():
            if v.causality.value not in ("input", "output"):
                continue
            typ = v.type.value
            inner = f"<ssc:{typ}{_attr(unit=v.unit) if typ == 'Real' else ''}/>"
            if typ == "Real" and v.unit:
                used_units.add(v.unit)
            conns.append(f"<ssd:Connector{_attr(name=v.name, kind=v.causality.value)}>{inner}</ssd:Connector>")
        binding = ""
        if u.parameters:
            ssv = f"resources/{u.name}.ssv"
            members[ssv] = _ssv(u.name, variables[u.name], u.parameters).encode("utf-8")
            binding = (f"<ssd:ParameterBindings><ssd:ParameterBinding{_attr(type=SSV_TYPE, source=ssv)}/>"
                       f"</ssd:ParameterBindings>")
        comps.append(f"<ssd:Component{_attr(name=u.name, type=FMU_TYPE, source=src)}>"
                     f"<ssd:Connectors>{''.join(conns)}</ssd:Connectors>{binding}</ssd:Component>")
    links = []
    for c in cfg.connections:
        links.append(f"<ssd:Connection{_attr(startElement=c.src_unit, startConnector=c.src_var, endElement=c.dst_unit, endConnector=c.dst.split('.', 1)[1])}/>")
    run = cfg.to_dict()
    run.pop("units")
    run["units"] = [{"name": u.name, "fmu": fmus[u.name].name} for u in cfg.units]
    note = escape(json.dumps(run, sort_keys=True))
    from cosim.identity import package_version
    ssd = ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
           f"<ssd:SystemStructureDescription xmlns:ssd=\"{NS['ssd']}\" xmlns:ssc=\"{NS['ssc']}\" "
           f"xmlns:ssv=\"{NS['ssv']}\" version=\"1.0\"{_attr(name=cfg.study, generationTool='quadruped-cosim ' + package_version('quadruped-cosim'))}>"
           f"<ssd:System{_attr(name=cfg.study, description=description)}><ssd:Elements>{''.join(comps)}</ssd:Elements>"
           f"<ssd:Connections>{''.join(links)}</ssd:Connections></ssd:System>"
           f"{_unit_definitions(used_units)}"
           f"<ssd:DefaultExperiment startTime=\"0.0\" stopTime={quoteattr(repr(cfg.duration_s))}>"
           f"<ssd:Annotations><ssc:Annotation type=\"{ANNOTATION}\"><qc:Run xmlns:qc=\"{RUN_NS}\">{note}</qc:Run>"
           f"</ssc:Annotation></ssd:Annotations>"
           f"</ssd:DefaultExperiment></ssd:SystemStructureDescription>\n")
    members["SystemStructure.ssd"] = ssd.encode("utf-8")
    from controllers.build import write_reproducible_zip
    dest.parent.mkdir(parents=True, exist_ok=True)
    write_reproducible_zip(members, dest)
    try:
        read_ssp(dest)  # what we write, we can read (and the SSD is valid against the SSP 1.0 schema)
    except SspError as e:
        dest.unlink(missing_ok=True)
        raise SspError(f"internal: the exported {dest} does not read back: {e}") from None
    return dest


# ---------------------------------------------------------------- reading

def read_ssp(path: Path):
    """fmpy's SSP reader, with the SSD validated against the SSP 1.0 schema (fmpy's copy)."""
    from fmpy.ssp.ssd import read_ssd
    path = Path(path)
    if not path.is_file():
        raise SspError(f"{path}: not found")
    try:
        return read_ssd(str(path), validate=True)
    except zipfile.BadZipFile:
        raise SspError(f"{path}: not an SSP archive (not a zip file)") from None
    except KeyError:
        raise SspError(f"{path}: no SystemStructure.ssd in the archive") from None
    except Exception as e:  # lxml's schema and syntax errors
        raise SspError(f"{path}: {type(e).__name__}: {str(e).splitlines()[0][:300]}") from None


def _annotation(path: Path) -> dict | None:
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    for a in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if a.get("type") == ANNOTATION:
            el = a.find(f"{{{RUN_NS}}}Run")
            try:
                return json.loads(el.text if el is not None else "")
            except json.JSONDecodeError as e:
                raise SspError(f"{path}: annotation {ANNOTATION} is not JSON ({e})") from None
    return None


def _typed(v, value: str):
    t = v.type.value
    if t == "Real":
        return float(value)
    if t == "Integer":
        return int(value)
    if t == "Boolean":
        return value in ("true", "1", True)
    raise SspError(f"parameter {v.name}: unsupported type {t}")


def ssp_run_config(path: Path, extract_to: Path | None = None):
    """The RunConfig of an SSP file: units and parameters and connections from the SSD and SSVs, the
    rest from our annotation (without one: h from the FMUs' DefaultExperiment, the SSD's order,
    Gauss-Seidel, nothing recorded but the connected outputs every 100 steps)."""
    from cosim.config import Record, RunConfig, UnitSpec
    from cosim.system import Connection
    path = Path(path)
    ssd = read_ssp(path)
    note = _annotation(path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    root = Path(extract_to) if extract_to else Path(tempfile.gettempdir()) / f"cosim-ssp-{digest}"
    units = []
    with zipfile.ZipFile(path) as z:
        for comp in ssd.system.elements:
            if getattr(comp, "source", None) is None or getattr(comp, "type", FMU_TYPE) not in (FMU_TYPE, None):
                raise SspError(f"{path}: element '{comp.name}' is not an FMU component (only FMUs are supported)")
            target = root / comp.source
            if not target.is_file():
                target.parent.mkdir(parents=True, exist_ok=True)
                try:
                    target.write_bytes(z.read(comp.source))
                except KeyError:
                    raise SspError(f"{path}: component '{comp.name}': {comp.source} is not in the archive") from None
            variables = _variables(target)
            params = {}
            for b in comp.parameterBindings:
                for ps in b.parameterValues:
                    for p in ps.parameters:
                        v = variables.get(p.name)
                        if v is None:
                            raise SspError(f"{path}: {b.source or 'ParameterBinding'}: {comp.name} has no variable "
                                           f"'{p.name}'")
                        params[p.name] = _typed(v, p.value)
            units.append(UnitSpec(comp.name, fmu=str(target), parameters=params))
    convert = {(c["src"], c["dst"]): c.get("convert") for c in (note or {}).get("connections", [])}
    conns = []
    for c in ssd.system.connections:
        src, dst = f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}"
        conns.append(Connection(src, dst, convert.get((src, dst))))
    stop = None
    with zipfile.ZipFile(path) as z:
        import xml.etree.ElementTree as ET
        de = ET.fromstring(z.read("SystemStructure.ssd")).find(f"{{{NS['ssd']}}}DefaultExperiment")
        if de is not None and de.get("stopTime"):
            stop = float(de.get("stopTime"))
    if note is not None:
        cfg = RunConfig.from_dict({**note, "units": [u.to_dict() for u in units],
                                   "connections": [c.to_dict() for c in conns]})
        if stop is not None and abs(stop - cfg.duration_s) > 0.5 * cfg.step_size_s:  # the SSD's stopTime wins
            cfg = replace(cfg, steps=int(round(stop / cfg.step_size_s)))
        return cfg
    steps_of = []
    for u in units:
        from cosim.fmu_unit import read_fmu_description
        md = read_fmu_description(u.fmu)
        s = getattr(md.defaultExperiment, "stepSize", None) if md.defaultExperiment else None
        if s:
            steps_of.append(float(s))
    h = min(steps_of) if steps_of else 1e-4
    if stop is None:
        raise SspError(f"{path}: no DefaultExperiment stopTime: the run's duration is unknown")
    outputs = tuple(c.src for c in conns)
    return RunConfig(ssd.system.name or path.stem, 0, int(round(stop / h)), h, "gauss-seidel", tuple(units),
                     tuple(conns), tuple(u.name for u in units), record=Record(outputs, 100),
                     meta={"kind": "single"})


def ssp_batch(path: Path):
    """An SSP file as a batch of its one run (the manifest names the SSP file; cosim status replans
    from it)."""
    from cosim.batch import Batch, plan_runs
    path = Path(path).resolve()
    cfg = ssp_run_config(path)
    about = {"study_file": str(path), "study_text": "", "quick": False, "kind": "single", "ssp": True,
             "analysis": {"n_strides": 10, "tol_rad": 0.05, "skip_s": 0.0, "bandwidth_rad": 0.15}}
    from .provenance import PACKAGES
    return Batch(cfg.study, plan_runs([cfg]), about, source=str(path), packages=PACKAGES)
