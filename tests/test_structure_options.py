"""The unstated structural choices as study options (issue 23), end to end: each composite sets what it
says on the units, the measured landing position gets the body's joint angles, and a study that asks
for it without them is refused."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadruped.cli import main as cosim_main
from quadruped.runs import run_study
from quadruped.study import load_study

ROOT = Path(__file__).resolve().parent.parent
GRID = """
[study]
name = "structure"
kind = "grid"
duration_s = 2.0
[controller.parameters]
ramp_time = 0.5
[grid]
parameters = {{ "{name}" = {values} }}
initial_delta_13 = [3.1]
[record]
every_steps = 10
timeseries = ["body.theta_1_1", "controller.theta_1_1"]
"""


@pytest.mark.parametrize("name, values, unit, expect", [
    ("controller.late_foot", '["vertical", "closed-curve", "hold"]', "controller", [{"late_foot": 0}, {"late_foot": 1},
                                                                                  {"late_foot": 2}]),
    ("controller.landing_rule", '["debounced", "any"]', "controller",
     [{"debounce_time": 0.005, "arm_fraction": 0.5}, {"debounce_time": 0.0, "arm_fraction": 0.0}]),
    ("system.landing_position", '["commanded", "measured"]', "controller", [{"landing_position": 0},
                                                                          {"landing_position": 1}]),
    ("body.hip_position", '["ends", "com"]', "body", [{"hip_x_mode": 0.0}, {"hip_x_mode": 1.0}]),
    ("body.kappa0_convention", '["feet", "diagonal", "axis"]', "body", [{"kappa0_mode": 1.0}, {"kappa0_mode": 3.0},
                                                                      {"kappa0_mode": 2.0}]),
])
def test_each_structural_option_sets_its_parameters(tmp_path, name, values, unit, expect):
    p = tmp_path / "s.toml"
    p.write_text(GRID.format(name=name, values=values))
    runs = load_study(p).runs()
    assert len(runs) == len(expect)
    for cfg, want in zip(runs, expect):
        params = next(u.parameters for u in cfg.units if u.name == unit)
        assert {k: params[k] for k in want} == want


def test_the_measured_landing_position_reads_the_bodys_angles(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(GRID.format(name="system.landing_position", values='["commanded", "measured"]'))
    out = tmp_path / "out"
    run_study(load_study(p), out, progress=False, serial=False, workers=2)
    runs = pd.read_parquet(out / "runs.parquet").set_index("sweep.system.landing_position")
    assert (runs["status"] == "ok").all()
    ts = pd.read_parquet(out / "timeseries.parquet")
    ev = pd.read_parquet(out / "events.parquet")
    # the controller's inputs are the body's angles (the optional connections are made)
    assert np.array_equal(ts["body.theta_1_1"].to_numpy(), ts["controller.theta_1_1"].to_numpy())
    # and the option changes the closed loop: the two runs land differently
    a, b = (ev[ev["run_id"] == runs.loc[k, "run_id"]] for k in ("commanded", "measured"))
    assert len(a) > 5 and len(b) > 5
    n = min(len(a), len(b))
    assert not np.array_equal(a["step"].to_numpy()[:n], b["step"].to_numpy()[:n])


def test_a_measured_landing_position_without_the_angles_is_refused(tmp_path, capsys):
    system = (ROOT / "quadruped" / "system.toml").read_text()
    system = re.sub(r"\[\[connections\]\]\nfrom = \"body\.theta_\{i\}_\{j\}\".*?optional = true\n", "", system,
                    flags=re.S)
    assert "optional = true" not in system
    (tmp_path / "system.toml").write_text(system)
    p = tmp_path / "s.toml"
    p.write_text('[study]\nname = "lp"\nkind = "single"\nduration_s = 1.0\nsystem = "system.toml"\n'
                 '[controller.parameters]\nlanding_position = 1\n')
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "controller.landing_position" in err and "controller.theta_1_1" in err and "Traceback" not in err
