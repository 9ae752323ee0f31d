"""Right under both stepping schemes (issue 20): the same study stepped Gauss-Seidel (body, then
controller) and Jacobi (both from the outputs of t_n) records the same landings, each on the step
the controller reports it, shifted by the scheme's delay only.

What the schemes change and what they must not:

* the controller sees a contact 0 steps after the body (Gauss-Seidel, body first) or 1 step after
  (Jacobi). Every landing is recorded on the step the controller's counter moved, so the step of
  a landing minus the step of that limb's rising contact (``touchdown_step``) is exactly the
  scheme's delay, for every landing of every run;
* until the first landing the two runs are the same run (the controller ignores its contacts in
  stance), so the first touchdown happens on the same step and is reported one step later under
  Jacobi;
* after that the closed loop differs by that 0.1 ms of sensor delay and the two runs part slowly:
  the first second's landings come 1-5 steps later under Jacobi, and over a quick study's 6-13 s
  the touchdowns drift apart by up to 10 ms (measured: the Fig. 5 ramp at f = 3.2), inside a
  sixteenth of a stride (25 ms), while the number of landings of each limb stays the same;
* what a study concludes (the gait at each level, the scorecard's verdicts) is the same.

Every quick study of studies/ (single, ramp over f and over β, return map, nested) and a small
grid, sensitivity and calibrate study run under both schemes.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import scheme_variant
from quadruped.cli import main as cosim_main
from quadruped.report import tables

DELAY = {"gauss-seidel": 0, "jacobi": 1}   # steps from the body's contact to the controller's input
# a sixteenth of the 0.4 s stride: the same landing of the same stride (a limb's next landing is a
# stride later, another limb's a quarter stride or more away)
DRIFT_MAX_S = 0.025


def _events_by_run(folder: Path) -> dict[int, pd.DataFrame]:
    """Each run's events keyed by the run's index in the study (run ids differ: the scheme is part
    of a run's identity)."""
    runs = pd.read_parquet(folder / "runs.parquet")
    ev = pd.read_parquet(folder / "events.parquet")
    index = dict(zip(runs["run_id"], runs["index"]))
    assert (runs["status"] == "ok").all(), runs[["status", "reason"]]
    return {int(index[r]): e.sort_values(["step", "limb"]) for r, e in ev.groupby("run_id")}


def check_schemes_agree(gs: Path, jac: Path) -> None:
    a, b = _events_by_run(gs), _events_by_run(jac)
    assert a.keys() == b.keys() and a
    for scheme, by_run in (("gauss-seidel", a), ("jacobi", b)):
        for e in by_run.values():
            first = e["touchdown_step"] >= 0
            assert first.all(), "a landing without a touchdown before it"
            # recorded on the step the controller reports it: exactly the scheme's delay after the contact
            assert (e["step"] - e["touchdown_step"] == DELAY[scheme]).all(), \
                (scheme, (e["step"] - e["touchdown_step"]).value_counts().to_dict())
    for k in a:
        x, y = a[k], b[k]
        h = float(x["t"].iloc[-1] / x["step"].iloc[-1])
        # the first landing: the same touchdown, reported with each scheme's delay
        fx, fy = x.iloc[0], y.iloc[0]
        assert (fx["limb"], fx["touchdown_step"]) == (fy["limb"], fy["touchdown_step"]), (k, fx, fy)
        assert fy["step"] - fx["step"] == DELAY["jacobi"] - DELAY["gauss-seidel"]
        for limb in (1, 2, 3, 4):
            sx = x.loc[x["limb"] == limb, "touchdown_step"].to_numpy()
            sy = y.loc[y["limb"] == limb, "touchdown_step"].to_numpy()
            assert len(sx) == len(sy) > 0, (k, limb, len(sx), len(sy))
            drift = np.abs(sy - sx) * h
            assert drift.max() <= DRIFT_MAX_S, (k, limb, drift.max())


def _verdicts(folder: Path) -> list[str]:
    return tables(folder)["paper_vs_ours"]["verdict"].tolist()


@pytest.mark.parametrize("name", ["trot", "fig5_waist_stiffness", "fig6_duty_factor", "fig7_return_maps",
                                  "fig8_body_parameters"])
def test_quick_studies_agree_under_both_schemes(name, quick_results):
    gs, jac = quick_results(name, "gauss-seidel"), quick_results(name, "jacobi")
    check_schemes_agree(gs, jac)
    assert _verdicts(gs) == _verdicts(jac)
    tg, tj = tables(gs), tables(jac)
    if "levels" in tg:  # the gait of every level of every ramp
        key = ["direction", "initial_delta_13", "level"]
        lg, lj = tg["levels"].set_index(key), tj["levels"].set_index(key)
        assert lg.index.equals(lj.index)
        assert (lg["gait"] == lj["gait"]).all(), pd.concat([lg["gait"], lj["gait"]], axis=1)


GRID = """
[study]
name = "grid-{scheme}"
kind = "grid"
duration_s = 2.0
scheme = "{scheme}"
[controller.parameters]
ramp_time = 0.5
[grid]
parameters = {{ "body.f" = [2.3, 3.0] }}
initial_delta_13 = [3.1]
[record]
timeseries = []
"""

SENSITIVITY = """
[study]
name = "sens-{scheme}"
kind = "sensitivity"
scheme = "{scheme}"
[controller.parameters]
ramp_time = 0.5
[record]
timeseries = []
[sensitivity]
trajectories = 2
levels = 4
seed = 1
parameters = {{ "body.f" = [2.2, 3.0], "body.kappa_leg" = [8.0, 12.0] }}
# min_s = duration_s: both schemes run the whole 2 s (a run that stops once settled ends where its own
# landings say, so its length would differ by a stride); after_s < duration_s, or nothing is read
metrics = {{ trot = {{ metric = "attractor", duration_s = 2.0, min_s = 2.0, after_s = 0.8, delta_13 = 3.1, n_strides = 2 }} }}
"""

CALIBRATE = """
[study]
name = "cal-{scheme}"
kind = "calibrate"
scheme = "{scheme}"
[controller.parameters]
ramp_time = 0.5
[record]
timeseries = []
[calibrate]
sampler = "random"
trials = 2
batch = 2
seed = 3
parameters = {{ "body.f" = [2.2, 3.0] }}
# min_s = duration_s: both schemes run the whole 2 s (a run that stops once settled ends where its own
# landings say, so its length would differ by a stride); after_s < duration_s, or nothing is read
targets = {{ trot = {{ metric = "attractor", duration_s = 2.0, min_s = 2.0, after_s = 0.8, delta_13 = 3.1, n_strides = 2, value = 3.1, tol = 0.15 }} }}
"""


def _study(tmp_path: Path, text: str, scheme: str) -> Path:
    f = tmp_path / scheme / "study.toml"
    f.parent.mkdir()
    f.write_text(text.format(scheme=scheme))
    return f


@pytest.mark.parametrize("kind", ["grid", "sensitivity", "calibrate"])
def test_small_studies_of_the_other_kinds_agree_under_both_schemes(kind, tmp_path):
    text = {"grid": GRID, "sensitivity": SENSITIVITY, "calibrate": CALIBRATE}[kind]
    out = {}
    for scheme in DELAY:
        f = _study(tmp_path, text, scheme)
        out[scheme] = tmp_path / scheme / "out"
        assert cosim_main(["run", str(f), "--out", str(out[scheme]), "--workers", "2"]) == 0
    if kind == "grid":
        check_schemes_agree(out["gauss-seidel"], out["jacobi"])
        return
    # the identification kinds: every evaluation's runs, and the metric they measured
    folders = {s: sorted(p.parent for p in out[s].rglob("runs.parquet") if "parts" not in p.parts) for s in DELAY}
    assert len(folders["gauss-seidel"]) == len(folders["jacobi"]) >= 1
    for fg, fj in zip(folders["gauss-seidel"], folders["jacobi"]):
        check_schemes_agree(fg, fj)
    if kind == "sensitivity":
        va, vb = (pd.read_parquet(out[s] / "samples.parquet") for s in DELAY)
    else:
        va, vb = (pd.read_parquet(out[s] / "calibration.parquet") for s in DELAY)
    col = next(c for c in va.columns if c.endswith("trot"))
    x, y = va[col].to_numpy(float), vb[col].to_numpy(float)
    assert np.isfinite(x).all() and np.isfinite(y).all()
    # the settled Δ13 of the same short runs: the 0.1 ms of delay moves it by far less than a gait
    assert np.max(np.abs((x - y + math.pi) % (2 * math.pi) - math.pi)) < 0.1, (x, y)

