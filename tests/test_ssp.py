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
    assert len(ssd.system.connections) == 12  # 8 joint targets, 4 contacts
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
