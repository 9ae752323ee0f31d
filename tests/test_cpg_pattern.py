"""Pattern formation (Sec. II B 2, Fig. 3) and inverse kinematics of the CPG."""
import math

import numpy as np
import pytest

from fmu_driver import CPGFmu
from scenarios import virtual_ground_contacts
from controllers.twin import LATE, STANCE, SWING, PhaseResetCPGTwin

H = 1e-4


def fk(t1, t2, l1=0.08, l2=0.08):
    return -l1 * np.sin(t1) - l2 * np.sin(t1 + t2), -l1 * np.cos(t1) - l2 * np.cos(t1 + t2)


def test_forward_kinematics_of_fmu_targets_reproduces_the_tip(cpg_fmu):
    contacts, _ = virtual_ground_contacts(2.0, H)
    fmu = CPGFmu(cpg_fmu, H).init()
    worst = 0.0
    knee = []
    try:
        for c in contacts:
            fmu.step(c)
            th, tip = fmu.theta_ref, fmu.tip
            x, z = fk(th[:, 0], th[:, 1])
            worst = max(worst, np.max(np.abs(x - tip[:, 0])), np.max(np.abs(z - tip[:, 1])))
            knee.append(th[:, 1].copy())
    finally:
        fmu.close()
    assert worst < 1e-9
    knee = np.array(knee)
    assert np.all(knee[:, :2] > 0) and np.all(knee[:, 2:] < 0)  # fore knees forward, hind backward


def test_knee_direction_parameter_flips_the_knee():
    tw = PhaseResetCPGTwin(H, knee_dir_fore=-1, knee_dir_hind=1)
    assert np.all(tw.theta_ref[:2, 1] < 0) and np.all(tw.theta_ref[2:, 1] > 0)
    x, z = fk(tw.theta_ref[:, 0], tw.theta_ref[:, 1])
    assert np.allclose(np.c_[x, z], tw.tip, atol=1e-12)


def tip_in(tw, i, mode, phi, D_eff, phi_start=None, lp=None):
    tw.mode[i], tw.phi[i] = mode, phi
    if phi_start is not None:
        tw.phi_start[i] = phi_start
    if lp is not None:
        tw.lp[i] = lp
    return np.array(tw.tip_target(i, D_eff, tw.phi_aep()))


@pytest.mark.parametrize("T_st,D,x_offset", [(0.3, 0.056, 0.0), (0.5, 0.04, 0.01)])
def test_trajectory_is_continuous_at_pep_and_aep(T_st, D, x_offset):
    tw = PhaseResetCPGTwin(H, T_st=T_st, D=D, x_offset=x_offset, ramp_time=0.0)
    a, two_pi, eps = tw.phi_aep(), 2 * math.pi, 1e-9
    pep = np.array([x_offset - D / 2, -0.14])
    aep = np.array([x_offset + D / 2, -0.14])
    # PEP: end of stance (phi -> 2pi, LP = AEP) == start of swing (phi = 0)
    end_stance = tip_in(tw, 0, STANCE, two_pi, D, phi_start=a, lp=tuple(aep))
    start_swing = tip_in(tw, 0, SWING, 0.0, D)
    assert np.allclose(end_stance, pep, atol=1e-15) and np.allclose(start_swing, pep, atol=1e-15)
    assert np.linalg.norm(tip_in(tw, 0, SWING, eps, D) - pep) < 1e-9
    # AEP: swing end == late descent start == stance start with LP = AEP
    end_swing = tip_in(tw, 0, SWING, a, D)
    start_late = tip_in(tw, 0, LATE, a, D)
    start_stance = tip_in(tw, 0, STANCE, a, D, phi_start=a, lp=tuple(aep))
    for p in (end_swing, start_late, start_stance):
        assert np.allclose(p, aep, atol=1e-15)
    assert np.linalg.norm(tip_in(tw, 0, SWING, a - eps, D) - aep) < 1e-9
    assert np.linalg.norm(tip_in(tw, 0, LATE, a + eps, D) - aep) < 1e-9
    # the swing rises to swing_height at mid-swing and stays between PEP and AEP
    mid = tip_in(tw, 0, SWING, a / 2, D)
    assert mid == pytest.approx([x_offset, -0.14 + 0.015], abs=1e-15)


def test_default_descent_rate_continues_the_swing_velocity():
    """dz/dphi at the end of the swing equals the late descent's: pi h_sw / phi_AEP = descent_rate / omega."""
    tw = PhaseResetCPGTwin(H, ramp_time=0.0)
    a, d = tw.phi_aep(), 1e-6
    swing_slope = (tip_in(tw, 0, SWING, a, 0.056)[1] - tip_in(tw, 0, SWING, a - d, 0.056)[1]) / d
    late_slope = (tip_in(tw, 0, LATE, a + d, 0.056)[1] - tip_in(tw, 0, LATE, a, 0.056)[1]) / d
    assert late_slope == pytest.approx(swing_slope, rel=1e-5)
    assert late_slope < 0


def test_commanded_tip_has_no_jumps_in_a_scripted_run():
    """Step-to-step tip motion stays below the fastest swing speed times h (no jumps at PEP, AEP, LP)."""
    contacts, _ = virtual_ground_contacts(4.0, H)
    tw = PhaseResetCPGTwin(H)
    prev = tw.tip.copy()
    worst = 0.0
    for c in contacts:
        tw.step(c)
        worst = max(worst, np.max(np.linalg.norm(tw.tip - prev, axis=1)))
        prev = tw.tip.copy()
    v_max = math.pi / 2 * 0.056 / 0.1 * 1.7 + 0.5  # swing x speed, with coupling margin, + descent (m/s)
    assert worst < v_max * H
    assert worst > 1e-5  # it did move


def test_stride_ramp_grows_d_smoothly():
    tw = PhaseResetCPGTwin(H, ramp_time=2.0)
    ts = np.linspace(0, 2.5, 2501)
    d = np.array([tw.stride(t) for t in ts])
    assert d[0] == 0.0 and d[-1] == 0.056 and np.all(np.diff(d) >= 0)
    slope = np.diff(d) / np.diff(ts)
    assert slope[0] < 1e-4 and abs(slope[1999]) < 1e-4  # C1: zero slope at both ends
    assert d[1000] == pytest.approx(0.028, rel=1e-12)
