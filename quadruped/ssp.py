"""The system as SSP 1.0 (Modelica Association, System Structure and Parameterization): export, run, inspect.

`cosim export-ssp STUDY.toml -o system.ssp` writes one run of a study as an SSP archive:

    SystemStructure.ssd          the system: one Component per unit (an FMU in resources/), its
                                 connectors (every input and output, with units), the connections,
                                 the units used, and a DefaultExperiment (stopTime = the run's
                                 duration)
    resources/<FMU>.fmu          the units; the Exudyn body as QuadrupedBody.fmu (quadruped.body_fmu)
    resources/<unit>.ssv         the run's parameter values of each unit (SSV 1.0), bound to its
                                 component by a ParameterBinding

Parameter sets: SSP 1.0 binds parameter values to the element they parameterise (names relative to
that element) and gives each ParameterSet a name "for presenting it to the user, e.g. when selecting
from alternatives". The run is one parameterisation of the whole system, split per component, so
every SSV carries the same name: the system's (the SSD's System name, e.g. "trot"). Engines that
group sets by name apply them together (Ecos: ``init(parameter_set="trot")``); libcosim applies
each component's first binding by default (docs/interop.md).

Two annotations of the DefaultExperiment say what SSP 1.0 cannot:
- ``com.opensimulationplatform``: ``<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize=h/>``, the
  communication step as libcosim reads it (without one, libcosimpy's ``from_ssp_file`` crashes). Its
  namespace is declared on the root element: libcosim's parser reads XML attributes as children, so
  an ``xmlns`` on ``osp:Algorithm`` would read as an unknown algorithm.
- ``org.quadruped-cosim.run`` (JSON): the communication step, the stepping scheme and order, what
  to record, the observers (landing events) and the run's schedule. `cosim run system.ssp` reads it,
  so it runs exactly the run that was exported (tests/test_ssp.py); other engines run the system
  from the SSD and SSVs alone (tests/test_interop.py runs it in libcosim and Ecos).

The element prefixes are the conventional ssd:/ssc:/ssv:/osp: because libcosim and Ecos look the
elements up by prefixed name, not by namespace.

Reading (`cosim run|validate|inspect FILE.ssp`) refuses, naming the file and the element, connector or
parameter, what it would otherwise silently get wrong: nested systems, system-level parameter
bindings, parameter mappings, connection transformations, connectors that are not variables of their
FMU, parameters the FMU lacks or of another type.
"""
from __future__ import annotations

import hashlib
import json
import tempfile
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
ANNOTATION = "org.quadruped-cosim.run"
OSP_ANNOTATION = "com.opensimulationplatform"  # libcosim's step size: <osp:FixedStepAlgorithm baseStepSize=h/>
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


def _ssv(unit: str, name: str, variables, parameters) -> str:
    """The unit's parameter values as an SSV 1.0 ParameterSet called ``name``."""
    rows = []
    for pname, value in sorted(parameters.items()):
        v = variables.get(pname)
        if v is None:
            raise SspError(f"parameter {unit}.{pname}: the FMU has no such variable")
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
            # one name for the run's parameterisation, whichever component it parameterises (module docstring)
            members[ssv] = _ssv(u.name, cfg.study, variables[u.name], u.parameters).encode("utf-8")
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
           f"xmlns:ssv=\"{NS['ssv']}\" xmlns:osp=\"{NS['osp']}\" version=\"1.0\"{_attr(name=cfg.study, generationTool='quadruped-cosim ' + package_version('quadruped-cosim'))}>"
           f"<ssd:System{_attr(name=cfg.study, description=description)}><ssd:Elements>{''.join(comps)}</ssd:Elements>"
           f"<ssd:Connections>{''.join(links)}</ssd:Connections></ssd:System>"
           f"{_unit_definitions(used_units)}"
           f"<ssd:DefaultExperiment startTime=\"0.0\" stopTime={quoteattr(repr(cfg.duration_s))}>"
           f"<ssd:Annotations><ssc:Annotation type=\"{OSP_ANNOTATION}\"><osp:Algorithm>"
           f"<osp:FixedStepAlgorithm baseStepSize={quoteattr(repr(cfg.step_size_s))}/></osp:Algorithm></ssc:Annotation>"
           f"<ssc:Annotation type=\"{ANNOTATION}\"><qc:Run xmlns:qc=\"{RUN_NS}\">{note}</qc:Run>"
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

def is_ssp_file(path) -> bool:
    """An SSP file by name (.ssp) or by content (a zip archive with SystemStructure.ssd and no
    modelDescription.xml), so `cosim validate|inspect` take it whatever it is called."""
    p = Path(path)
    if p.suffix.lower() == ".ssp":
        return True
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return "SystemStructure.ssd" in names and "modelDescription.xml" not in names


def _problems(path: Path, problems: list[str]) -> SspError:
    if len(problems) == 1:
        return SspError(f"{path}: {problems[0]}")
    return SspError(f"{path}: {len(problems)} problem(s):\n  - " + "\n  - ".join(problems))


def _member(path: Path, z: zipfile.ZipFile, name: str) -> bytes:
    """One file of the archive; a damaged one (CRC, truncation) named as such."""
    import zlib
    try:
        return z.read(name)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as e:
        raise SspError(f"{path}: damaged archive: {name}: {e}") from None


def _ssd_root(path: Path):
    """The SSD's XML root, after the archive checks every reader needs (names the file)."""
    import xml.etree.ElementTree as ET
    if not path.is_file():
        raise SspError(f"{path}: not found")
    try:
        z = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise SspError(f"{path}: not an SSP archive (not a zip file)") from None
    with z:
        names = set(z.namelist())
        if "SystemStructure.ssd" not in names:
            raise SspError(f"{path}: no SystemStructure.ssd in the archive")
        text = _member(path, z, "SystemStructure.ssd")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise SspError(f"{path}: SystemStructure.ssd is not well-formed XML ({e})") from None
    return root, names


def _check_structure(path: Path, root, names: set[str]) -> None:
    """What fmpy's reader would silently drop or fail on without naming it: every referenced file in
    the archive, and no SSP feature this reader does not apply (nested systems, system-level
    parameter bindings, parameter mappings, connection transformations)."""
    d, c = f"{{{NS['ssd']}}}", f"{{{NS['ssc']}}}"
    problems = []
    system = root.find(f"{d}System")
    if system is None:
        raise SspError(f"{path}: SystemStructure.ssd has no System element")
    if system.find(f"{d}ParameterBindings") is not None:
        problems.append(f"System '{system.get('name')}': system-level ParameterBindings are not supported "
                        f"(bind each component's parameters to the component)")
    for el in system.find(f"{d}Elements") if system.find(f"{d}Elements") is not None else []:
        tag = el.tag.split("}")[-1]
        name = el.get("name")
        if tag == "System":
            problems.append(f"element '{name}': nested systems are not supported")
        elif tag == "Component":
            src = el.get("source")
            if src and src not in names:
                problems.append(f"component '{name}': its source {src} is not in the archive")
            for b in el.findall(f"{d}ParameterBindings/{d}ParameterBinding"):
                s = b.get("source")
                if s and s not in names:
                    problems.append(f"component '{name}': ParameterBinding source {s} is not in the archive")
                if b.find(f"{d}ParameterMapping") is not None:
                    problems.append(f"component '{name}': ParameterBinding {s or '(inline)'}: ParameterMapping "
                                    f"is not supported")
    for conn in system.findall(f"{d}Connections/{d}Connection"):
        for tr in conn:
            if tr.tag.split("}")[-1].endswith("Transformation"):
                problems.append(f"connection {conn.get('startElement')}.{conn.get('startConnector')} -> "
                                f"{conn.get('endElement')}.{conn.get('endConnector')}: "
                                f"{tr.tag.split('}')[-1]} is not supported")
    if problems:
        raise _problems(path, problems)


def _schema_problems(path: Path, root) -> list[str]:
    """The SSD and every SSV it binds, each against its SSP 1.0 schema (fmpy's copies), each error
    naming its file and line (fmpy's own check calls every file SystemStructure.ssd)."""
    import fmpy
    from lxml import etree
    schemas = Path(fmpy.__file__).parent / "ssp" / "schema"
    d = f"{{{NS['ssd']}}}"
    members = [("SystemStructure.ssd", "SystemStructureDescription.xsd")]
    members += [(b.get("source"), "SystemStructureParameterValues.xsd")
                for b in root.iter(f"{d}ParameterBinding") if b.get("source")]
    prefixes = {f"{{{uri}}}": f"{k}:" for k, uri in NS.items()}
    problems = []
    with zipfile.ZipFile(path) as z:
        for member, xsd in dict(members).items():
            schema = etree.XMLSchema(file=str(schemas / xsd))
            try:
                doc = etree.fromstring(_member(path, z, member))
            except etree.XMLSyntaxError as e:
                problems.append(f"{member}: not well-formed XML ({e})")
                continue
            if not schema.validate(doc):
                for err in schema.error_log:
                    msg = err.message
                    for uri, pre in prefixes.items():
                        msg = msg.replace(uri, pre)
                    problems.append(f"{member}{_named_ancestor(doc, err.path)}: {msg} (SSP 1.0 schema)")
    return problems


def _named_ancestor(doc, xpath: str | None) -> str:
    """' Parameter 'T_st'' for a schema error inside <ssv:Parameter name="T_st">: the element a
    reader can find (our SSD and SSVs are one line each, so a line number says little)."""
    try:
        found = doc.getroottree().xpath(xpath, namespaces=NS) if xpath else []
    except Exception:
        found = []
    el = found[0] if found and hasattr(found[0], "tag") else None
    while el is not None:
        if el.get("name") is not None:
            return f" {el.tag.split('}')[-1]} '{el.get('name')}'"
        el = el.getparent()
    return ""


def read_ssp(path: Path):
    """fmpy's SSP reader, after the archive and structure checks above and the SSD's and SSVs'
    validation against the SSP 1.0 schemas."""
    from fmpy.ssp.ssd import read_ssd
    path = Path(path)
    root, names = _ssd_root(path)
    _check_structure(path, root, names)
    problems = _schema_problems(path, root)
    if problems:
        raise _problems(path, problems)
    try:
        return read_ssd(str(path), validate=False)  # validated above, naming each file
    except Exception as e:
        raise SspError(f"{path}: {type(e).__name__}: {str(e).splitlines()[0][:300]}") from None


def _annotation(path: Path) -> dict | None:
    root, _ = _ssd_root(path)
    for a in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if a.get("type") == ANNOTATION:
            el = a.find(f"{{{RUN_NS}}}Run")
            try:
                return json.loads(el.text if el is not None else "")
            except json.JSONDecodeError as e:
                raise SspError(f"{path}: annotation {ANNOTATION} is not JSON ({e})") from None
    return None


def _osp_step_size(root) -> float | None:
    """libcosim's base step (the OSP annotation of the DefaultExperiment), if any."""
    for a in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if a.get("type") == OSP_ANNOTATION:
            el = a.find(f"{{{NS['osp']}}}Algorithm/{{{NS['osp']}}}FixedStepAlgorithm")
            if el is not None and el.get("baseStepSize"):
                return float(el.get("baseStepSize"))
    return None


def _typed(v, value: str):
    """An SSV value as the FMU variable's type; ValueError if it is not one."""
    t = v.type.value
    if t == "Real":
        return float(value)
    if t == "Integer":
        return int(value)
    if t == "Boolean":
        if value in ("true", "1"):
            return True
        if value in ("false", "0"):
            return False
        raise ValueError(value)
    raise ValueError(value)


def _component_fmus(path: Path, ssd, root: Path) -> dict:
    """Each component's FMU, extracted under ``root`` (once), and its variables."""
    from cosim.fmu_unit import FmuLoadError
    out, problems = {}, []
    with zipfile.ZipFile(path) as z:
        for comp in ssd.system.elements:
            if getattr(comp, "source", None) is None or getattr(comp, "type", FMU_TYPE) not in (FMU_TYPE, None):
                problems.append(f"element '{comp.name}' is not an FMU component (only FMUs are supported)")
                continue
            target = root / comp.source
            if not target.is_file():
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(_member(path, z, comp.source))
            try:
                out[comp.name] = (comp, target, _variables(target))
            except FmuLoadError as e:
                problems.append(f"component '{comp.name}' ({comp.source}): {e.message}")
    if problems:
        raise _problems(path, problems)
    return out


def _component_parameters(comp, variables) -> tuple[dict, list[str]]:
    """The values of every ParameterBinding of the component, in the SSD's order (a later binding
    overrides an earlier one, SSP 1.0), typed as the FMU declares them; and the problems found."""
    params, problems = {}, []
    for b in comp.parameterBindings:
        where = b.source or "inline ParameterValues"
        prefix = getattr(b, "prefix", None) or ""
        for ps in b.parameterValues:
            for p in ps.parameters:
                name = p.name
                if prefix:
                    if not name.startswith(prefix):
                        problems.append(f"{where}: parameter '{name}' does not start with the binding's prefix "
                                        f"'{prefix}'")
                        continue
                    name = name[len(prefix):]
                v = variables.get(name)
                if v is None:
                    problems.append(f"{where}: {comp.name} has no variable '{name}'")
                    continue
                if p.type != v.type.value:
                    problems.append(f"{where}: parameter {comp.name}.{name} is {p.type} in the SSV but "
                                    f"{v.type.value} in the FMU")
                    continue
                try:
                    params[name] = _typed(v, p.value)
                except (TypeError, ValueError):
                    problems.append(f"{where}: parameter {comp.name}.{name}: {p.value!r} is not a "
                                    f"{v.type.value} value")
    return params, problems


def _connector_problems(comp, variables) -> list[str]:
    """An SSD connector must be a variable of the component's FMU, of the same type and kind."""
    problems = []
    for c in comp.connectors:
        v = variables.get(c.name)
        if v is None:
            problems.append(f"component '{comp.name}': connector '{c.name}' is not a variable of its FMU")
        elif c.kind in ("input", "output", "parameter", "calculatedParameter") and c.kind != v.causality.value:
            problems.append(f"component '{comp.name}': connector '{c.name}' is declared {c.kind} but the FMU's "
                            f"variable is {v.causality.value}")
    return problems


def ssp_run_config(path: Path, extract_to: Path | None = None):
    """The RunConfig of an SSP file: units and parameters and connections from the SSD and SSVs, the
    rest from our annotation (without one: h from the OSP annotation or else the FMUs'
    DefaultExperiment, the SSD's order, Gauss-Seidel, nothing recorded but the connected outputs every
    100 steps). Raises SspError naming the file and, for each problem, the element, connector or
    parameter."""
    from cosim.config import Record, RunConfig, UnitSpec
    from cosim.system import Connection
    path = Path(path)
    ssd = read_ssp(path)
    xml_root, _ = _ssd_root(path)
    note = _annotation(path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    root = Path(extract_to) if extract_to else Path(tempfile.gettempdir()) / f"cosim-ssp-{digest}"
    fmus = _component_fmus(path, ssd, root)
    units, problems = [], []
    for name, (comp, target, variables) in fmus.items():
        problems += _connector_problems(comp, variables)
        params, more = _component_parameters(comp, variables)
        problems += more
        units.append(UnitSpec(comp.name, fmu=str(target), parameters=params))
    connectors = {name: {c.name for c in comp.connectors} for name, (comp, _, _) in fmus.items()}
    for c in ssd.system.connections:
        for el, con in ((c.startElement, c.startConnector), (c.endElement, c.endConnector)):
            if el not in connectors:
                problems.append(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                f"{c.endConnector}: no element '{el}'")
            elif con not in connectors[el]:
                problems.append(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                f"{c.endConnector}: element '{el}' has no connector '{con}'")
    if problems:
        raise _problems(path, problems)
    convert = {(c["src"], c["dst"]): c.get("convert") for c in (note or {}).get("connections", [])}
    conns = []
    for c in ssd.system.connections:
        src, dst = f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}"
        conns.append(Connection(src, dst, convert.get((src, dst))))
    stop = None
    de = xml_root.find(f"{{{NS['ssd']}}}DefaultExperiment")
    if de is not None and de.get("stopTime"):
        stop = float(de.get("stopTime"))
    if note is not None:
        cfg = RunConfig.from_dict({**note, "units": [u.to_dict() for u in units],
                                   "connections": [c.to_dict() for c in conns]})
        if stop is not None and abs(stop - cfg.duration_s) > 0.5 * cfg.step_size_s:  # the SSD's stopTime wins
            cfg = replace(cfg, steps=int(round(stop / cfg.step_size_s)))
        return cfg
    h = _osp_step_size(xml_root)
    if h is None:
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


# ---------------------------------------------------------------- inspecting

@dataclass(frozen=True)
class SspComponent:
    name: str
    source: str
    size_bytes: int
    sha256: str
    model_name: str
    fmi_version: str
    guid: str


@dataclass(frozen=True)
class SspParameterSet:
    component: str
    source: str          # the SSV file, or "inline"
    name: str            # the ParameterSet's name (SSV 1.0)
    values: tuple        # (parameter, type, value, unit)


@dataclass(frozen=True)
class SspContents:
    """What an SSP file holds, as `cosim inspect FILE.ssp` lists it."""
    path: Path
    system: str
    generation_tool: str
    start_s: float | None
    stop_s: float | None
    step_size_s: float | None       # the OSP annotation's base step (what libcosim steps at)
    annotations: tuple[str, ...]    # the DefaultExperiment's annotation types
    components: tuple[SspComponent, ...]
    connections: tuple[tuple[str, str], ...]
    parameter_sets: tuple[SspParameterSet, ...]


def inspect_ssp(path: Path) -> SspContents:
    """Read an SSP file's components (with each FMU's sha256 and size), connections and parameter sets
    (with their values), as they are written: no FMU is instantiated."""
    from cosim.fmu_unit import FmuLoadError, read_fmu_description
    path = Path(path)
    ssd = read_ssp(path)
    root, _ = _ssd_root(path)
    comps, sets, problems = [], [], []
    with zipfile.ZipFile(path) as z, tempfile.TemporaryDirectory(prefix="cosim-ssp-inspect-") as tmp:
        for c in ssd.system.elements:
            src = getattr(c, "source", None)
            if not src:
                problems.append(f"element '{c.name}' has no source")
                continue
            data = _member(path, z, src)
            f = Path(tmp) / Path(src).name
            f.write_bytes(data)
            try:
                md = read_fmu_description(f, c.name)
            except FmuLoadError as e:
                problems.append(f"component '{c.name}' ({src}): {e.message}")
                continue
            comps.append(SspComponent(c.name, src, len(data), hashlib.sha256(data).hexdigest(), md.modelName,
                                      md.fmiVersion, md.guid))
            for b in c.parameterBindings:
                for ps in b.parameterValues:
                    sets.append(SspParameterSet(c.name, b.source or "inline", ps.name or "",
                                                tuple((p.name, p.type, p.value, getattr(p, "unit", None) or "")
                                                      for p in ps.parameters)))
    if problems:
        raise _problems(path, problems)
    de = root.find(f"{{{NS['ssd']}}}DefaultExperiment")
    num = (lambda k: float(de.get(k)) if de is not None and de.get(k) else None)
    notes = tuple(a.get("type", "") for a in de.iter(f"{{{NS['ssc']}}}Annotation")) if de is not None else ()
    conns = tuple((f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}")
                  for c in ssd.system.connections)
    return SspContents(path, ssd.system.name or "", root.get("generationTool", ""), num("startTime"),
                       num("stopTime"), _osp_step_size(root), notes, tuple(comps), conns, tuple(sets))
