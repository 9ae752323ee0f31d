"""The system as SSP 1.0 (quadruped.ssp): `cosim export-ssp` writes what fmpy's SSP reader reads and
the SSP 1.0 schema accepts; `cosim run FILE.ssp` runs it back to the study's events; a plain fmpy
loop in this file (not our master) runs body FMU + CPG FMU from the SSP file to the same landings;
bad SSP files get clear errors."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from quadruped.cli import main as cosim_main

ROOT = Path(__file__).resolve().parent.parent
H = 1e-4


def _quick_steps() -> int:
    from quadruped.study import load_study
    return load_study(ROOT / "studies" / "trot.toml", quick=True).runs()[0].steps


#: the steps of studies/trot.toml's quick run (its duration is the study's to choose)
QUICK_STEPS = _quick_steps()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """studies/trot.toml's quick run: run in-process, and exported as SSP."""
    d = tmp_path_factory.mktemp("ssp")
    study = ROOT / "studies" / "trot.toml"
    assert cosim_main(["run", str(study), "--quick", "--out", str(d / "inproc"), "--no-progress"]) == 0
    assert cosim_main(["export-ssp", str(study), "--quick", "-o", str(d / "trot.ssp")]) == 0
    return d


def test_fmpy_reads_it_and_the_ssp_schemas_accept_it(exported):
    import fmpy
    from fmpy.ssp.ssd import read_ssd
    from lxml import etree
    ssp = exported / "trot.ssp"
    ssd = read_ssd(str(ssp), validate=True)  # fmpy's reader, with its schema check
    comps = {c.name: c for c in ssd.system.elements}
    assert set(comps) == {"body", "controller"}
    assert comps["body"].source == "resources/QuadrupedBody.fmu"
    # 8 joint targets, 4 contacts, and the 8 measured joint angles the CPG's landing-position option reads
    assert len(ssd.system.connections) == 20
    schemas = Path(fmpy.__file__).parent / "ssp" / "schema"
    z = zipfile.ZipFile(ssp)
    ssd_xsd = etree.XMLSchema(file=str(schemas / "SystemStructureDescription.xsd"))
    assert ssd_xsd.validate(etree.fromstring(z.read("SystemStructure.ssd"))), ssd_xsd.error_log
    ssv_xsd = etree.XMLSchema(file=str(schemas / "SystemStructureParameterValues.xsd"))
    for name in ("resources/body.ssv", "resources/controller.ssv"):
        assert ssv_xsd.validate(etree.fromstring(z.read(name))), (name, ssv_xsd.error_log)
    params = {p.name: p.value for b in comps["controller"].parameterBindings for s in b.parameterValues
              for p in s.parameters}
    assert float(params["T_st"]) == 0.3 and float(params["D"]) == 0.056  # the study's values
    body = {p.name: p.value for b in comps["body"].parameterBindings for s in b.parameterValues for p in s.parameters}
    assert float(body["f"]) == 2.6


def test_cosim_runs_the_ssp_file_to_the_studys_events(exported):
    out = exported / "from_ssp"
    assert cosim_main(["run", str(exported / "trot.ssp"), "--out", str(out), "--no-progress"]) == 0
    a = pd.read_parquet(exported / "inproc" / "events.parquet").drop(columns=["run_id"])
    b = pd.read_parquet(out / "events.parquet").drop(columns=["run_id"])
    assert len(a) > 40
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert cosim_main(["status", str(out)]) == 0  # replanned from the SSP file: current


def plain_loop(ssp: Path, stop_s: float) -> dict[int, list[float]]:
    """Any importer's loop: both FMUs from the SSP file, its parameters, Gauss-Seidel at h."""
    import tempfile
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.ssp.ssd import read_ssd
    ssd, tmp, f, vr = read_ssd(str(ssp)), tempfile.mkdtemp(), {}, {}
    zipfile.ZipFile(ssp).extractall(tmp)
    for c in ssd.system.elements:
        md = read_model_description(os.path.join(tmp, c.source))
        vr[c.name] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        f[c.name] = FMU2Slave(guid=md.guid, unzipDirectory=extract(os.path.join(tmp, c.source)), instanceName=c.name,
                              modelIdentifier=md.coSimulation.modelIdentifier)
        f[c.name].instantiate(), f[c.name].setupExperiment(startTime=0.0)
        for p in (p for b in c.parameterBindings for s in b.parameterValues for p in s.parameters):
            r, t = vr[c.name][p.name]
            getattr(f[c.name], f"set{t}")([r], [{"Real": float, "Integer": int}.get(t, lambda v: v == "true")(p.value)])
        f[c.name].enterInitializationMode(), f[c.name].exitInitializationMode()

    def move(src):  # every connection out of unit src
        for c in (c for c in ssd.system.connections if c.startElement == src):
            (a, t), (b, _) = vr[src][c.startConnector], vr[c.endElement][c.endConnector]
            getattr(f[c.endElement], f"set{t}")([b], getattr(f[src], f"get{t}")([a]))
    lands, counters = {i: [] for i in range(1, 5)}, [vr["controller"][f"landings_{i}"][0] for i in range(1, 5)]
    last = f["controller"].getInteger(counters)
    move("controller")
    for n in range(int(round(stop_s / H))):
        f["body"].doStep(n * H, H), move("body"), f["controller"].doStep(n * H, H), move("controller")
        now = f["controller"].getInteger(counters)
        [lands[i + 1].append(n + 1) for i in range(4) if now[i] > last[i]]
        last = now
    return lands


def test_a_plain_fmpy_loop_from_the_ssp_file_lands_where_we_do(exported):
    lands = plain_loop(exported / "trot.ssp", 5.0)
    ev = pd.read_parquet(exported / "inproc" / "events.parquet")
    ev = ev[ev["t"] <= 5.0]
    assert sum(map(len, lands.values())) == len(ev) > 30
    for i in range(1, 5):
        ours = ev[ev["limb"] == i]["step"].astype(int).tolist()
        assert len(ours) == len(lands[i])
        assert max(abs(a - b) for a, b in zip(ours, lands[i])) <= 1, i  # within one step


def test_bad_ssp_files_get_clear_errors(tmp_path, capsys, exported):
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    assert cosim_main(["run", str(bad), "--out", str(tmp_path / "o1")]) == 2
    assert "not an SSP archive" in capsys.readouterr().err
    # an SSV naming a variable the FMU does not have
    src = zipfile.ZipFile(exported / "trot.ssp")
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(broken, "w") as z:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "resources/controller.ssv":
                data = data.replace(b'name="T_st"', b'name="T_stance"')
            z.writestr(item, data)
    assert cosim_main(["run", str(broken), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert "controller has no variable 'T_stance'" in err and "Traceback" not in err
    # a study with a Python unit (other than the body, which is exported as its FMU) cannot be exported
    py = tmp_path / "py.toml"
    py.write_text('[study]\nname = "py"\nkind = "single"\nsystem = "empty"\nduration_s = 0.01\nstep_size_s = 0.001\n'
                  '[units.q]\ntype = "mock:Quadratic"\n')
    assert cosim_main(["export-ssp", str(py), "-o", str(tmp_path / "d.ssp")]) == 2
    assert "unit 'q' is a Python unit (mock:Quadratic)" in capsys.readouterr().err


def edited(src: Path, dst: Path, edits: dict[str, list[tuple[bytes, bytes]]]) -> Path:
    """A copy of an SSP archive with byte replacements in some members (each must apply)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            for old, new in edits.get(name, []):
                assert old in data, (name, old)
                data = data.replace(old, new)
            zout.writestr(name, data)
    return dst


def test_the_export_carries_libcosims_step_and_one_parameter_set_name(exported):
    """libcosim needs the OSP step annotation (libcosimpy crashes without one), with its namespace on
    the root element; Ecos applies parameter sets by name, one name per init: every SSV carries the
    system's name (tests/test_interop.py runs the file in both)."""
    import xml.etree.ElementTree as ET
    from quadruped.ssp import NS
    z = zipfile.ZipFile(exported / "trot.ssp")
    text = z.read("SystemStructure.ssd").decode("utf-8")
    root_tag = text[text.index("<ssd:SystemStructureDescription"):].split(">", 1)[0]
    assert f'xmlns:osp="{NS["osp"]}"' in root_tag and text.count("xmlns:osp") == 1
    root = ET.fromstring(text)
    (osp,) = [a for a in root.iter(f"{{{NS['ssc']}}}Annotation") if a.get("type") == "com.opensimulationplatform"]
    (algo,) = osp.findall(f"{{{NS['osp']}}}Algorithm/{{{NS['osp']}}}FixedStepAlgorithm")
    assert float(algo.get("baseStepSize")) == H
    system = root.find(f"{{{NS['ssd']}}}System").get("name")
    assert system == "trot"
    names = {ET.fromstring(z.read(n)).get("name") for n in z.namelist() if n.endswith(".ssv")}
    assert names == {system}


def test_cosim_validate_checks_an_ssp_file_as_run_does(exported, tmp_path, capsys):
    ssp = exported / "trot.ssp"
    assert cosim_main(["validate", str(ssp)]) == 0
    out = capsys.readouterr().out
    assert f"valid (SSP 1.0, 1 run: {QUICK_STEPS} steps of 0.0001 s, gauss-seidel; body QuadrupedBody.fmu, controller " \
           "PhaseResetCPG.fmu)" in out
    cases = {  # each broken file: what the error must name
        "schema": ({"resources/controller.ssv": [(b'<ssv:Real value="0.3"', b'<ssv:Real value="fast"')]},
                   ["resources/controller.ssv Parameter 'T_st'", "'fast' is not a valid value", "SSP 1.0 schema"]),
        "type": ({"resources/controller.ssv": [(b'name="D"><ssv:Real value="0.056" unit="m"/>',
                                                b'name="D"><ssv:Integer value="1"/>')]},
                 ["parameter controller.D is Integer in the SSV but Real in the FMU"]),
        "connector": ({"SystemStructure.ssd": [(b'<ssd:Connector name="contact_1" kind="input">',
                                                b'<ssd:Connector name="contact_one" kind="input">')]},
                      ["component 'controller': connector 'contact_one' is not a variable of its FMU",
                       "connection body.contact_1 -> controller.contact_1: element 'controller' has no connector "
                       "'contact_1'"]),
        "not settable": ({"resources/controller.ssv": [(b'name="T_st"', b'name="phase_1"')]},
                         ["unit 'controller' variable 'phase_1' is a output, not a settable parameter"]),
        "missing ssv": ({"SystemStructure.ssd": [(b'source="resources/body.ssv"', b'source="resources/nobody.ssv"')]},
                        ["component 'body': ParameterBinding source resources/nobody.ssv is not in the archive"]),
        "transformation": ({"SystemStructure.ssd": [(
            b'endConnector="contact_1"/>',
            b'endConnector="contact_1"><ssc:LinearTransformation factor="2"/></ssd:Connection>')]},
            ["connection body.contact_1 -> controller.contact_1: LinearTransformation is not supported"]),
    }
    for label, (edits, wanted) in cases.items():
        bad = edited(ssp, tmp_path / f"{label.replace(' ', '_')}.ssp", edits)
        assert cosim_main(["validate", str(bad)]) == 2, label
        err = capsys.readouterr().err
        assert str(bad) in err and "Traceback" not in err, (label, err)
        for w in wanted:
            assert w in err, (label, w, err)
    assert cosim_main(["validate", str(ssp), "--quick"]) == 2
    assert "an SSP file has no quick variant" in capsys.readouterr().err


def test_cosim_inspect_lists_an_ssp_files_contents(exported, capsys):
    import hashlib
    ssp = exported / "trot.ssp"
    assert cosim_main(["inspect", str(ssp)]) == 0
    out = capsys.readouterr().out
    z = zipfile.ZipFile(ssp)
    for comp, member in (("body", "resources/QuadrupedBody.fmu"), ("controller", "resources/PhaseResetCPG.fmu")):
        data = z.read(member)
        line = next(ln for ln in out.splitlines() if ln.strip().startswith(comp + " "))
        assert member in line and f"{len(data)} bytes" in line and hashlib.sha256(data).hexdigest() in line
    assert "connections (20):" in out and "body.theta_2_1 -> controller.theta_2_1" in out and "body.contact_3 -> controller.contact_3" in out
    assert "base step 0.0001 s (OSP annotation)" in out
    assert "controller: 'trot' (resources/controller.ssv)" in out and "body: 'trot' (resources/body.ssv)" in out
    assert "T_st = 0.3 (Real, s)" in out and "f = 2.6 (Real, Hz)" in out
    assert cosim_main(["inspect", str(ssp), "--contract", "quadruped-controller"]) == 2
    assert "is an SSP file" in capsys.readouterr().err


def test_damaged_ssp_files_are_named_by_validate_inspect_and_run(exported, tmp_path, capsys):
    notzip = tmp_path / "notzip.ssp"
    notzip.write_text("not a zip")
    data = bytearray((exported / "trot.ssp").read_bytes())
    z = zipfile.ZipFile(exported / "trot.ssp")
    info = z.getinfo("resources/QuadrupedBody.fmu")
    at = info.header_offset + 30 + len(info.filename) + 1000  # inside the body FMU's stored bytes
    data[at:at + 64] = bytes(64)
    damaged = tmp_path / "damaged.ssp"
    damaged.write_bytes(bytes(data))
    for f, wanted in ((notzip, "not an SSP archive"), (damaged, "damaged archive: resources/QuadrupedBody.fmu")):
        for args in (["validate", str(f)], ["inspect", str(f)], ["run", str(f), "--out", str(tmp_path / "o")]):
            assert cosim_main(args) == 2, args
            err = capsys.readouterr().err
            assert str(f) in err and wanted in err and "Traceback" not in err, (args, err)
    assert not (tmp_path / "o").exists()


def test_without_our_annotation_the_step_is_libcosims(exported, tmp_path):
    """Another tool's SSP file (no org.quadruped-cosim.run annotation): the OSP base step, else the
    FMUs' DefaultExperiment; the SSD's order, Gauss-Seidel."""
    import re
    from quadruped.ssp import ssp_run_config
    ssd = zipfile.ZipFile(exported / "trot.ssp").read("SystemStructure.ssd")
    ours = re.search(rb'<ssc:Annotation type="org.quadruped-cosim.run">.*?</ssc:Annotation>', ssd).group(0)
    plain = edited(exported / "trot.ssp", tmp_path / "plain.ssp", {"SystemStructure.ssd": [(ours, b"")]})
    cfg = ssp_run_config(plain, tmp_path / "x1")
    assert (cfg.step_size_s, cfg.steps, cfg.scheme, cfg.order) == (H, QUICK_STEPS, "gauss-seidel", ("body", "controller"))
    coarse = edited(plain, tmp_path / "coarse.ssp", {"SystemStructure.ssd": [(b'baseStepSize="0.0001"',
                                                                              b'baseStepSize="0.0002"')]})
    assert ssp_run_config(coarse, tmp_path / "x2").step_size_s == 2e-4
    bare = edited(plain, tmp_path / "bare.ssp", {"SystemStructure.ssd": [(
        b'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm><osp:FixedStepAlgorithm '
        b'baseStepSize="0.0001"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>', b"")]})
    assert ssp_run_config(bare, tmp_path / "x3").step_size_s == H  # the body FMU's DefaultExperiment stepSize
