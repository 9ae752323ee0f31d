"""Issue 8: each built-in controller in closed loop with the Exudyn body, through the study path.

One short study (4 s, T_sw = 0.1 s, T_st = 0.3 s, initial Delta_13 = 2.6 rad) per controller and
waist-stiffness parameter f (Eq. 8). The paper's point (Sec. II D, IV): without phase resetting
Delta_13 is set by the coupling (KuramotoCPG: its Delta*_13) or the initial state
(PyOpenLoopGait), not by the body; with resetting (PhaseResetCPG) the body moves it.
"""
import math

import numpy as np
import pytest

import tomli_w

from controllers.build import build_builtin
from quadruped.analysis import circ_diff, circ_mean
from quadruped.cli import main as cosim_main
from quadruped.runs import run_study
from quadruped.study import StudyError, load_study


def study_toml(fmu, f: float, delta0: float, duration: float, ramp_time: float = 1.0, extra: dict | None = None,
               name: str = "compare") -> str:
    """A single run: T_sw = 0.1 s, T_st = 0.3 s, D = 5.6 cm, waist f (Eq. 8) and initial Delta_13 (rad)."""
    return tomli_w.dumps({
        "study": {"name": name, "kind": "single", "duration_s": float(duration)},
        "controller": {"fmu": str(fmu), "parameters": {"T_sw": 0.1, "T_st": 0.3, "D": 0.056,
                                                       "ramp_time": float(ramp_time), **(extra or {})}},
        "body": {"parameters": {"f": float(f)}}, "initial": {"delta_13": float(delta0)},
        "record": {"every_steps": 100}})


def circ_dist(a: float, b: float) -> float:
    """|a - b| on the circle, in [0, pi]."""
    return abs(float(circ_diff(a, b)))


def delta13_end(events, t_end: float, last_s: float) -> float:
    """Circular mean of Delta_13 at limb-1 landings over the last ``last_s`` seconds."""
    ev = events[(events["limb"] == 1) & (events["t"] >= t_end - last_s)]
    return circ_mean(ev["delta_13"])

DELTA0 = 2.6           # rad, initial Delta_13 (between the trot and pace basins)
DURATION = 4.0         # s
WALK_D13 = math.pi / 2  # KuramotoCPG's default gait (walk): Delta*_13
RUNS = [("KuramotoCPG", 2.0), ("KuramotoCPG", 3.2), ("PhaseResetCPG", 2.0), ("PhaseResetCPG", 3.2),
        ("PyOpenLoopGait", 2.6)]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("closed_loop")
    fmus = {c: build_builtin(c, d / "fmus") for c in dict.fromkeys(c for c, _ in RUNS)}
    out = {}
    for c, f in RUNS:
        p = d / f"{c}-{f}.toml"
        p.write_text(study_toml(fmus[c], f, DELTA0, DURATION, name=f"{c}-{f}"))
        store = run_study(load_study(p), d / f"out-{c}-{f}", progress=False)
        ev, runs = store.read("events"), store.read("runs")
        assert runs.loc[0, "status"] == "ok", (c, f, runs.loc[0, "reason"])
        out[(c, f)] = (ev, runs, {"delta13_end": delta13_end(ev, DURATION, 1.5)})
    return out


def _limb1_after(ev, t0):
    e = ev[(ev["limb"] == 1) & (ev["t"] >= t0)]
    assert len(e) >= 5
    return e


@pytest.mark.parametrize("f", [2.0, 3.2])
def test_kuramoto_delta13_stays_at_the_coupling_value_whatever_f(results, f):
    ev, runs, s = results[("KuramotoCPG", f)]
    e = _limb1_after(ev, 1.0)
    assert max(circ_dist(x, WALK_D13) for x in e["delta_13"]) < 0.05
    assert runs.loc[0, "distance_m"] > 0.3  # it walks


def test_kuramoto_delta13_does_not_depend_on_f(results):
    a = results[("KuramotoCPG", 2.0)][2]["delta13_end"]
    b = results[("KuramotoCPG", 3.2)][2]["delta13_end"]
    assert circ_dist(a, b) < 0.02


def test_kuramoto_touchdowns_do_not_reset_the_phase(results):
    ev = results[("KuramotoCPG", 2.0)][0]
    landed = ev.apply(lambda r: r[f"phase_{int(r['limb'])}"], axis=1).to_numpy()
    omega_h = 2 * math.pi / 0.4 * 1e-4
    # the phase right after the touchdown is the touchdown phase plus at most one step's advance
    assert np.all(np.abs(landed - ev["phi_land"].to_numpy()) <= omega_h * 1.5 + 1e-9)
    assert np.std(landed) > 0.01  # landings happen at varying phases, not at phi_AEP


@pytest.mark.parametrize("f", [2.0, 3.2])
def test_phase_reset_cpg_lets_the_body_move_delta13(results, f):
    ev, _, s = results[("PhaseResetCPG", f)]
    landed = ev.apply(lambda r: r[f"phase_{int(r['limb'])}"], axis=1)
    assert np.allclose(landed, math.pi / 2, atol=1e-9)  # Eq. 7: reset to phi_AEP
    assert circ_dist(s["delta13_end"], DELTA0) > 0.3  # the body moved it away from the initial value


def test_open_loop_python_controller_keeps_the_initial_delta13(results):
    ev, runs, _ = results[("PyOpenLoopGait", 2.6)]
    assert len(ev) >= 20  # landings detected from body contacts (no landing counters)
    assert np.allclose(ev["delta_13"], DELTA0, atol=1e-6)
    assert runs.loc[0, "distance_m"] > 0.1  # open loop on the soft calibrated legs still moves forward


def test_unknown_parameter_for_a_swapped_controller_lists_its_parameters(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path / "fmus"))  # builtin: is built here by ensure_fmu
    p = tmp_path / "bad.toml"
    p.write_text(study_toml("builtin:KuramotoCPG", 2.0, DELTA0, 0.01, extra={"K_1_2": 10.0}))
    assert cosim_main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "has no parameter 'K_1_2'" in err and str(p) in err and "controller.parameters.K_1_2" in err
    # a short list of the FMU's parameters (cosim.suggest), not all 44 of them on one line
    line = next(line for line in err.splitlines() if "K_1_2" in line)
    assert "its parameters are:" in line and "more)" in line and len(line) < 400, line
    assert (tmp_path / "fmus" / "KuramotoCPG.fmu").is_file()
    # refused when the study is loaded, before anything runs (a run is never started with it)
    with pytest.raises(StudyError, match="has no parameter 'K_1_2'"):
        load_study(p)


@pytest.mark.parametrize("controller", ["KuramotoCPG", "PyOpenLoopGait", "PhaseResetCPG"])
def test_quick_fig5_study_runs_with_each_controller(controller, tmp_path):
    """The one-line swap in studies/fig5_waist_stiffness.toml, and the paper's point in the events:
    without resetting, Δ13 is set by the coupling (or the initial state), not by f."""
    import math
    from pathlib import Path
    from quadruped.analysis import circ_diff
    from quadruped.runs import run_study
    from quadruped.study import StudyError, load_study
    src = Path(__file__).resolve().parent.parent / "studies" / "fig5_waist_stiffness.toml"
    text = src.read_text()
    assert 'fmu = "builtin:PhaseResetCPG"' in text
    p = tmp_path / src.name
    p.write_text(text.replace('fmu = "builtin:PhaseResetCPG"', f'fmu = "builtin:{controller}"'))
    store = run_study(load_study(p, quick=True), tmp_path / "o", progress=False, serial=False, workers=2)
    runs = store.read("runs")
    if controller == "PyOpenLoopGait":  # open loop has no feedback: it may fall, but only by falling
        assert runs["reason"].str.startswith(("completed", "fall")).all(), runs["reason"].tolist()
    else:
        assert (runs["status"] == "ok").all(), runs["reason"].tolist()
    ev = store.read("events")
    late = ev[(ev["limb"] == 3) & (ev["t"] > 6.0)]  # after the stride ramp and the first level
    assert late["body.f"].nunique() >= 2  # the staircase of f went on during these landings
    dev = {
        "KuramotoCPG": circ_diff(late["delta_13"], math.pi / 2),   # the coupling's walk Δ*13
        "PyOpenLoopGait": circ_diff(late["delta_13"], 3.1),        # the study's initial Δ13
        "PhaseResetCPG": circ_diff(late["delta_13"], 3.1),
    }[controller]
    if controller == "PhaseResetCPG":
        assert abs(dev).max() > 0.15  # the body moved it (to the fit's trot branch near 3.3)
    else:
        assert abs(dev).max() < 0.05
