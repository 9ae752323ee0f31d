"""The body as an FMU (quadruped.body_fmu, `cosim fmu build --name QuadrupedBody`): BodyUnit's
interface, a fixed 0.1 ms step, fmpy validate and simulate (standing, open loop from an input
file), and the closed loop through our master identical to the in-process body."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from body_exudyn.unit import BodyUnit
from quadruped.cli import main as cosim_main

ROOT = Path(__file__).resolve().parent.parent
H = 1e-4


@pytest.fixture(scope="module")
def body_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bodyfmu")
    assert cosim_main(["fmu", "build", "--name", "QuadrupedBody", "--out", str(out)]) == 0
    return out / "QuadrupedBody.fmu"


def test_the_fmu_has_the_units_interface_and_a_fixed_step(body_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(body_fmu)) == []  # fmpy validate: no problems
    root = ET.fromstring(zipfile.ZipFile(body_fmu).read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    assert cs.get("canHandleVariableCommunicationStepSize") == "false"
    assert float(root.find("DefaultExperiment").get("stepSize")) == H
    md = read_model_description(str(body_fmu))
    fmu_vars = {v.name: v for v in md.modelVariables}
    unit = BodyUnit("body").variables
    assert set(fmu_vars) == set(unit)
    for name, v in unit.items():
        f = fmu_vars[name]
        assert (f.type, f.causality, f.variability) == (v.type.value, v.causality.value, v.variability.value), name
        assert (f.unit or "") == v.unit, name
        if v.causality.value in ("parameter", "input"):
            start = float(f.start) if f.type == "Real" else f.start
            assert (math.isnan(start) and math.isnan(v.start)) or start == v.start, name


def test_fmpy_simulate_standing_still(body_fmu):
    import fmpy
    r = fmpy.simulate_fmu(str(body_fmu), stop_time=0.3, output_interval=H,
                          output=["x_3", "contact_1", "contact_2", "contact_3", "contact_4", "theta_w"])
    assert len(r) == 3001 and r["time"][-1] == pytest.approx(0.3)
    assert np.all(r["x_3"] > 0.13) and abs(r["x_3"][-1] - 0.14) < 0.002  # settles on its legs
    assert all(r[f"contact_{i}"].all() for i in range(1, 5))
    assert np.abs(r["theta_w"]).max() < 1e-6


def test_fmpy_simulate_open_loop_from_an_input_file_matches_the_unit(body_fmu, tmp_path):
    """Targets from a CSV input file (one row per step: fmpy sets each row's values at its time):
    limb 1 swings its hip; the FMU's outputs equal the in-process BodyUnit's, step for step."""
    import fmpy
    n = 1500
    t = np.arange(n + 1) * H
    stand = BodyUnit("body")
    names = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
    base = np.array([stand.variables[k].start for k in names])
    targets = np.tile(base, (n + 1, 1))
    targets[:, 0] += 0.3 * np.sin(2 * math.pi * 2.0 * t)  # limb 1 hip, 2 Hz
    targets[:, 1] -= 0.4 * np.clip(np.sin(2 * math.pi * 2.0 * t), 0, None)  # and its knee lifts the foot
    csv = tmp_path / "targets.csv"
    pd.DataFrame(np.c_[t, targets], columns=["time"] + names).to_csv(csv, index=False)
    inputs = fmpy.util.read_csv(str(csv))
    r = fmpy.simulate_fmu(str(body_fmu), stop_time=n * H, output_interval=H, input=inputs,
                          output=["theta_1_1", "tip_1_z", "x_1", "contact_1"])
    # the same inputs into the in-process unit: fmpy sets the row of time t_k before doStep(t_k)
    u = BodyUnit("body")
    u.initialize(H)
    setter, buf = u.make_setter(names)
    getter, out = u.make_getter(["theta_1_1", "tip_1_z", "x_1"])
    want = []
    for k in range(n):
        buf[:] = targets[k]
        setter()
        u.step()
        getter()
        want.append(out.copy())
    want = np.array(want)
    got = np.c_[r["theta_1_1"], r["tip_1_z"], r["x_1"]][1:]
    assert np.array_equal(got, want)  # bit for bit: the same BodyUnit inside
    swing = r["theta_1_1"] - base[0]
    assert swing.max() > 0.2 and not r["contact_1"].all()  # the hip swung forward (0.15 s of 2 Hz), the foot lifted


def test_another_step_size_is_refused_with_a_message(body_fmu):
    from cosim.fmu_unit import FmuUnit
    from cosim.unit import StepFailed
    u = FmuUnit(body_fmu, name="body")
    u.initialize(2e-4)
    with pytest.raises(StepFailed, match="QuadrupedBody steps only by 0.0001 s"):
        u.step()


def test_the_closed_loop_with_the_body_fmu_in_our_master_is_identical(body_fmu, tmp_path):
    trot = (ROOT / "studies" / "trot.toml").read_text()
    inproc = tmp_path / "trot.toml"
    inproc.write_text(trot)
    fmu = tmp_path / "trot_fmu.toml"
    fmu.write_text(trot.replace('name = "trot"', 'name = "trot_fmu"').replace(
        "[body.parameters]\n", f'[body]\nfmu = "{body_fmu}"\n\n[body.parameters]\n'))
    for p, out in ((inproc, "a"), (fmu, "b")):
        assert cosim_main(["run", str(p), "--quick", "--out", str(tmp_path / out), "--no-progress"]) == 0
    a = pd.read_parquet(tmp_path / "a" / "events.parquet").drop(columns=["run_id"])
    b = pd.read_parquet(tmp_path / "b" / "events.parquet").drop(columns=["run_id"])
    assert len(a) > 40
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # identical events
