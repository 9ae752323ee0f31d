"""Gait analysis on synthetic event tables whose answers are known."""
import math

import numpy as np
import pandas as pd
import pytest

from quadruped import analysis
from quadruped.recorders import count_changes, track_contacts


def synthetic_events(delta13_seq, period=0.4, beta=0.75, run_id="r"):
    """Limb-3 landings every `period` s with the given Δ13 sequence, plus the other limbs."""
    rows = []
    for k, d in enumerate(delta13_seq):
        t = 1.0 + k * period
        for limb, off in ((1, 0.0), (2, 0.5), (3, 0.0), (4, 0.5)):
            tl = t + off * period
            rows.append({"run_id": run_id, "t": tl, "limb": limb, "delta_13": d, "delta_12": math.pi,
                         "delta_34": math.pi, "t_prev_land": tl - period,
                         "t_prev_liftoff": tl - period + beta * period})
    return pd.DataFrame(rows)


def test_convergence_detects_settled_and_drifting():
    settled = np.r_[np.linspace(2.0, 3.1, 10), np.full(12, 3.1) + 0.01 * np.sin(np.arange(12))]
    c = analysis.convergence(settled, n_strides=10, tol=0.05)
    assert c.converged and abs(c.value - 3.1) < 0.02
    drifting = np.linspace(3.1, 2.0, 30)
    assert not analysis.convergence(drifting, 10, 0.05).converged
    assert not analysis.convergence(settled[:5], 10, 0.05).converged  # too few strides


def test_convergence_is_circular_near_zero():
    x = np.array([6.25, 0.02, 6.27, 0.01] * 4)
    c = analysis.convergence(x, 10, 0.1)
    assert c.converged and (c.value < 0.05 or c.value > 2 * math.pi - 0.05)


@pytest.mark.parametrize("d,label", [(3.1, "trot"), (3.14, "trot"), (2.7, "walk"), (0.6, "pace"),
                                     (1.9, "other"), (5.0, "other"), (3.1 + 2 * math.pi, "trot")])
def test_gait_labels_follow_the_papers_values(d, label):
    assert analysis.gait_label(d) == label


def test_gait_label_thresholds_are_configurable():
    assert analysis.gait_label(1.57, {"walk": (1.2, 2.0)}) == "walk"


def test_duty_factor_and_stride_frequency_from_contacts():
    ev = synthetic_events([3.1] * 20, period=0.4, beta=0.75)
    st = analysis.stride_table(ev)
    assert np.allclose(st["duty_factor"], 0.75) and np.allclose(st["stride_frequency_hz"], 2.5)
    s = analysis.gait_summary(ev)
    assert s.loc[0, "gait"] == "trot" and abs(s.loc[0, "duty_factor"] - 0.75) < 1e-9


def test_footprint_intervals_are_stances():
    ev = synthetic_events([3.1] * 5, period=0.4, beta=0.75)
    iv = analysis.footprint_intervals(ev)
    assert np.allclose(iv["end"] - iv["start"], 0.3)


def test_landing_detector_ignores_chatter_and_grazing():
    """Lift-off chatter and a graze 5 ms into swing give no landing; the real touchdown gives one."""
    min_off = 200  # 20 ms at h = 0.1 ms
    seq = [1] * 50 + [0, 1, 0, 1, 1, 0] + [0] * 50 + [1] * 3 + [0] * 400 + [1] * 100
    prev = np.ones(1, np.int64); off = np.zeros(1, np.int64); fall = np.full(1, -1, np.int64)
    rise = np.full(1, -1, np.int64)
    hits, falls, rises = [], [], []
    for n, c in enumerate(seq):
        m = track_contacts(np.array([c], np.int32), prev, off, fall, rise, n, min_off)
        if m:
            hits.append(n)
            falls.append(int(fall[0]))
            rises.append(int(rise[0]))
    land = len(seq) - 100
    assert hits == [land] and rises == [land]  # the touchdown's own step
    assert falls == [50 + 6 + 50 + 3]  # the last falling edge before the landing is the lift-off
    assert int(rise[0]) == land


def test_landing_counters_are_seen_on_the_step_they_move():
    """The recorder's counter scan: each limb whose counter moved since the last step, once."""
    prev = np.array([0, 2, 5, 7], np.int64)
    assert count_changes(np.array([0, 2, 5, 7], np.int32), prev) == 0
    assert count_changes(np.array([1, 2, 6, 7], np.int32), prev) == 0b0101
    assert prev.tolist() == [1, 2, 6, 7]
    assert count_changes(np.array([1, 2, 6, 7], np.int32), prev) == 0  # not again


def test_a_pair_is_in_antiphase_only_in_touchdown_and_lift_off():
    assert analysis.in_antiphase(math.pi, 0.75, 0.75)
    assert analysis.in_antiphase(math.pi - 0.3, 0.75, 0.75)           # inside 5 % of a stride (0.314 rad)
    assert not analysis.in_antiphase(math.pi - 0.35, 0.75, 0.75)      # touchdowns too close
    # touchdowns half a stride apart but the left stance far shorter: lift-offs are not (issue 23's pace)
    assert not analysis.in_antiphase(3.01, 0.72, 0.40)
    assert analysis.in_antiphase(math.pi, 0.75, 0.72)                  # 3 % of a stride apart in lift-off
    assert not analysis.in_antiphase(float("nan"), 0.75, 0.75)


def test_a_settled_lopsided_state_is_no_gait():
    """Δ13 settled at 0.25 rad (a pace's window) with the left legs' stances half the right legs':
    classed asymmetric, with the duty factors, Δ12 and Δ34 that show it."""
    ev = synthetic_events([0.25] * 14, period=0.4, beta=0.72)
    left = ev["limb"].isin([2, 4])
    ev.loc[left, "t_prev_liftoff"] = ev.loc[left, "t_prev_land"] + 0.4 * 0.40
    ev["euler_1"] = math.radians(9.4)
    s = analysis.gait_summary(ev).iloc[0]
    assert s["converged"] and s["gait"] == analysis.ASYMMETRIC and not s["antiphase"]
    assert s["duty_factor_1"] == pytest.approx(0.72) and s["duty_factor_2"] == pytest.approx(0.40)
    assert s["delta_12"] == pytest.approx(math.pi) and s["roll_deg"] == pytest.approx(9.4)
    sym = analysis.gait_summary(synthetic_events([0.25] * 14, period=0.4, beta=0.72)).iloc[0]
    assert sym["gait"] == "pace" and sym["antiphase"]


def test_a_slow_drift_has_not_settled():
    """Issue 23: near the walk branch Δ13 drifts 0.003-0.009 rad a stride; within 0.05 of its mean over
    10 strides at 0.004 a stride, it is still no attractor reached."""
    drifting = 2.8 + 0.004 * np.arange(30)
    c = analysis.convergence(drifting, n_strides=10, tol=0.05)
    assert c.spread < 0.05 and not c.converged and c.drift == pytest.approx(0.004)
    flat = 2.8 + 0.01 * np.sin(np.arange(30) * 2.1)
    assert analysis.convergence(flat, 10, 0.05).converged
