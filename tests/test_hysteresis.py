"""Transition detection and fixed-point extraction on data whose answers are known."""
import math

import numpy as np
import pandas as pd
import pytest

from quadruped import hysteresis

TWO_PI = 2 * math.pi


def known_map(x):
    """P(x) = x + 0.2 sin(2(x − 1)): fixed points at 1 (P' = 1.4, unstable), 1 + π/2 (P' = 0.6, stable),
    1 + π (unstable) and 1 + 3π/2 (stable)."""
    return x + 0.2 * np.sin(2 * (x - 1))


def test_fixed_points_and_stability_of_a_known_map():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, TWO_PI, 600)
    y = known_map(x) + rng.normal(0, 0.005, x.size)
    fps = hysteresis.fixed_points(x, y, bandwidth=0.15)
    want = [(1.0, 1.4, False), (1 + math.pi / 2, 0.6, True), (1 + math.pi, 1.4, False),
            (1 + 3 * math.pi / 2, 0.6, True)]
    assert len(fps) == 4, fps
    for fp, (x0, slope, stable) in zip(sorted(fps, key=lambda f: f.x), want):
        assert abs(fp.x - x0) < 0.03
        assert abs(fp.slope - slope) < 0.05 and fp.slope_se < 0.05
        assert fp.stable is stable


def test_fixed_point_across_zero_wraps():
    rng = np.random.default_rng(2)
    x = np.mod(rng.normal(0.0, 0.3, 300), TWO_PI)
    y = np.mod(x - 0.5 * ((x + math.pi) % TWO_PI - math.pi), TWO_PI)  # contracts to 0 with slope 0.5
    fps = hysteresis.fixed_points(x, y, bandwidth=0.15)
    assert len(fps) == 1 and fps[0].stable and abs(fps[0].slope - 0.5) < 0.05
    assert min(fps[0].x, TWO_PI - fps[0].x) < 0.02


def test_no_fixed_point_when_the_map_drifts_one_way():
    x = np.linspace(2.0, 3.0, 80)
    assert hysteresis.fixed_points(x, x - 0.1) == []


def levels_frame(values, deltas, direction="up", rid="r"):
    return pd.DataFrame({"run_id": rid, "direction": direction, "initial_delta_13": 3.1,
                         "level": range(len(values)), "settle": False, "value": values, "t_end": 0.0,
                         "delta_13": deltas, "spread": 0.01, "settled": True,
                         "gait": ["x"] * len(values)})


def test_transition_detection_finds_the_jump_not_the_drift():
    f = np.round(np.arange(2.0, 3.25, 0.1), 2)
    d = np.where(f < 2.95, 3.1 - 0.02 * (f - 2.0), 2.7)  # slow drift, then a jump between 2.9 and 3.0
    tr = hysteresis.detect_transitions(levels_frame(f, d))
    assert len(tr) == 1
    assert tr.iloc[0]["at"] == pytest.approx(2.95) and tr.iloc[0]["gait_before"] == "trot" \
        and tr.iloc[0]["gait_after"] == "walk"


def test_unsettled_levels_do_not_make_transitions():
    f = np.array([2.0, 2.1, 2.2])
    lv = levels_frame(f, [3.1, 2.0, 2.0])
    lv.loc[1, "settled"] = False
    assert len(hysteresis.detect_transitions(lv)) == 0


def test_return_map_pairs_start_at_release():
    ev = pd.DataFrame({"run_id": "a", "limb": 3, "t": [1.0, 1.4, 1.8, 2.2, 2.6],
                       "delta_13": [2.0, 2.4, 2.5, 2.55, 2.6]})
    runs = pd.DataFrame([{"run_id": "a", "release_t": 1.5, "clamp_target_delta_13": 2.45, "sweep.body.f": 2.6}])
    p = hysteresis.return_map_pairs(ev, runs, "body.f")
    assert p["x"].tolist() == [2.5, 2.55] and p["y"].tolist() == [2.55, 2.6] and (p["value"] == 2.6).all()


def test_transition_detection_on_real_closed_loop_data(tmp_path, cpg_fmu):
    """A staircase of the desired Δ*13 under a strong K13 coupling (Eq. 6) forces known jumps in the
    closed loop; the detector must find them between the right levels and nowhere else."""
    from quadruped.runs import run_study
    from quadruped.report import study_tables
    from quadruped.study import load_study
    p = tmp_path / "forced.toml"
    p.write_text(f"""
[study]
name = "forced"
kind = "ramp"
[controller]
fmu = "{cpg_fmu}"
[controller.parameters]
ramp_time = 1.0
K_1_3 = 200.0
K_2_4 = 200.0
Delta_2_4 = 3.1
[ramp]
parameter = "controller.Delta_1_3"
down = [3.1, 2.5]
step = 0.3
dwell_s = 2.4
settle_s = 2.5
initial_delta_13 = [3.1]
[record]
timeseries = []
""")
    store = run_study(load_study(p), tmp_path / "o", progress=False, serial=True)
    import json
    man = json.loads((tmp_path / "o" / "manifest.json").read_text())
    levels = {r["run_id"]: r["config"]["info"]["levels"] for r in man["runs"]}
    # resets still make Δ13 alternate by up to ±0.3 rad around the clamp at each RH landing
    lv = hysteresis.level_table(store.read("events"), store.read("runs"), levels, 1e-4, n_last=6, tol=0.35)
    assert lv[~lv["settle"]]["settled"].all(), lv
    # every level change here is a jump, so the run-relative threshold has no drift to compare
    # with: use the fixed floor alone (factor = 0)
    # (the ramp ends at the jump: stay_levels = 1 asks only for the jump here; the rule's stay is
    # tested on made-up series below)
    tr = hysteresis.detect_transitions(lv, min_jump=0.2, factor=0.0, stay_levels=1).sort_values("at", ascending=False)
    # two consecutive falling jumps are one transition, from its onset between 3.1 and 2.8 down to 2.5
    assert tr["at"].round(6).tolist() == [2.95]
    r = tr.iloc[0]
    assert (r["from_value"], round(r["to_value"], 6)) == (3.1, 2.5) and r["sense"] == "falls" and r["jump"] < -0.4


def test_branches_either_side_of_a_transition():
    f = np.round(np.arange(2.0, 3.25, 0.1), 2)
    up = levels_frame(f, np.where(f < 2.95, 3.25, 2.95), "up", "u")  # a jump that stays 3 levels
    down = levels_frame(f[::-1], np.where(f[::-1] > 2.25, 2.95 + 0.1 * (3.2 - f[::-1]) / 1.2, 3.25), "down", "d")
    lv = pd.concat([up, down], ignore_index=True)
    tr = hysteresis.detect_transitions(lv)
    assert sorted(tr["at"].round(6)) == [2.25, 2.95]
    assert set(tr.set_index("direction")["sense"].items()) == {("up", "falls"), ("down", "rises")}
    br = hysteresis.branch_values(lv, tr)
    assert min(br["upper"]) == 3.25 and max(br["lower"]) < 3.1 and min(br["lower"]) == 2.95


def test_a_dip_that_recovers_is_no_transition():
    """Issue 23's up ramp: 3.03 (f = 2.6), 2.88 (2.7), 3.00, 3.02, 2.97, 2.99, 2.91: a one-level dip."""
    f = np.round(np.arange(2.6, 3.25, 0.1), 2)
    d = [3.03, 2.88, 3.00, 3.02, 2.97, 2.99, 2.91]
    assert len(hysteresis.detect_transitions(levels_frame(f, d), factor=0.0)) == 0
    # a deeper dip (0.4 rad) that recovers after two levels: still none
    d2 = [3.1, 3.1, 2.7, 2.7, 3.1, 3.1, 3.1]
    assert len(hysteresis.detect_transitions(levels_frame(f, d2), factor=0.0)) == 0
    # the same jump staying for three levels is one, at its onset
    d3 = [3.1, 3.1, 2.7, 2.7, 2.72, 2.7, 2.69]
    tr = hysteresis.detect_transitions(levels_frame(f, d3), factor=0.0)
    assert len(tr) == 1 and tr.iloc[0]["at"] == pytest.approx(2.75) and tr.iloc[0]["stayed_levels"] == 5


def test_a_small_or_late_jump_is_no_transition():
    f = np.round(np.arange(2.0, 2.65, 0.1), 2)
    assert len(hysteresis.detect_transitions(levels_frame(f, [3.1] * 3 + [2.95] * 4), factor=0.0)) == 0  # 0.15 rad
    assert len(hysteresis.detect_transitions(levels_frame(f, [3.1] * 5 + [2.7] * 2), factor=0.0)) == 0  # 2 levels
    assert len(hysteresis.detect_transitions(levels_frame(f, [3.1] * 4 + [2.7] * 3), factor=0.0)) == 1


def test_the_previous_fits_up_jump_is_a_transition():
    """3.28 -> 2.94 at f = 3.05, staying (docs/calibration.md's previous fit, 3 runs of 3)."""
    f = np.round(np.arange(2.6, 3.45, 0.1), 2)
    d = [3.27, 3.28, 3.29, 3.28, 3.28, 2.94, 2.93, 2.95, 2.94]
    tr = hysteresis.detect_transitions(levels_frame(f, d))
    assert len(tr) == 1 and tr.iloc[0]["at"] == pytest.approx(3.05) and tr.iloc[0]["sense"] == "falls"
