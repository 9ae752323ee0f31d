"""Phase resetting (Eq. 7) and the landing rule of the PhaseResetCPG FMU."""
import math

import numpy as np
import pytest

from fmu_driver import CPGFmu

H = 1e-4
PHI_AEP = 2 * math.pi * (1 - 0.3 / 0.4)  # defaults T_sw = 0.1 s, T_st = 0.3 s
SWING, LATE, STANCE = 1, 2, 0
# limb 1 starts just before its PEP; the others are consistent with Delta12 = Delta34 = pi
START = dict(phi0_1=2 * math.pi - 0.02, phi0_2=math.pi - 0.02, phi0_3=1.0, phi0_4=1.0 + math.pi, ramp_time=0.0)


@pytest.fixture
def make_cpg(cpg_fmu):
    made = []

    def _make(**params):
        c = CPGFmu(cpg_fmu, H).init(**{**START, **params})
        made.append(c)
        return c

    yield _make
    for c in made:
        c.close()


def run_until(c, pred, contacts=(False,) * 4, max_steps=20000):
    for _ in range(max_steps):
        c.step(contacts)
        if pred(c):
            return
    raise AssertionError("condition not reached")


def test_reset_sets_phase_to_phi_aep_on_the_landing_step(make_cpg):
    c = make_cpg()
    # limb 1: lift off, swing past the apex (armed), then touch down before the AEP
    run_until(c, lambda c: c.get("mode_1") == SWING and c.phase[0] > 0.8 * PHI_AEP)
    phi_before = c.phase[0]
    assert c.get("landings_1") == 0
    c.step([True, False, False, False])
    assert c.phase[0] == PHI_AEP  # exactly, on this step's output
    assert c.get("landings_1") == 1
    assert c.get("stance_1") and c.get("mode_1") == STANCE
    assert phi_before < c.get("phi_land_1") < phi_before + 0.01  # phase just before the reset
    # the next step continues from phi_AEP at ~omega
    c.step([True, False, False, False])
    assert 0 < c.phase[0] - PHI_AEP < 2 * 2 * math.pi / 0.4 * H


def chatter_script(c, debounce_ok=True):
    """Drive limb 1 through lift-off chatter, an early graze and a bouncing real landing; count resets."""
    entry = None
    resets_at = []
    for n in range(3500):  # 0.35 s: ends inside the stance after the real landing
        mode = c.get("mode_1")
        if entry is None and mode == SWING:
            entry = n
        if entry is None:
            contact = n % 3 != 0  # chatter in stance before lift-off
        else:
            k = n - entry  # steps since swing entry
            if k < 40:
                contact = (k // 2) % 2 == 0          # 4 ms lift-off chatter
            elif 200 <= k < 205:
                contact = True                        # 0.5 ms graze at 20 % of the swing
            elif k >= 900:
                contact = ((k - 900) // 3) % 2 == 0 or k > 960  # real landing at 90 %, bouncing
            else:
                contact = False
        before = c.get("landings_1")
        c.step([contact, False, False, False])
        if c.get("landings_1") != before:
            resets_at.append((n, entry))
    return resets_at


def test_chattering_contact_gives_exactly_one_reset(make_cpg):
    c = make_cpg()
    resets = chatter_script(c)
    assert len(resets) == 1
    n, entry = resets[0]
    assert n - entry == 900  # the first touch of the real landing
    assert c.get("mode_1") == STANCE


def test_without_debounce_chatter_would_reset_repeatedly(make_cpg):
    """Control: with the landing rule disabled the lift-off chatter itself resets the phase."""
    c = make_cpg(debounce_time=0.0, arm_fraction=0.0)
    resets = chatter_script(c)
    n, entry = resets[0]
    assert n - entry < 40


def test_late_foot_descends_at_descent_rate_and_lands(make_cpg):
    c = make_cpg(descent_rate=0.2)
    run_until(c, lambda c: c.get("mode_1") == LATE)
    z0, p0 = c.get("tip_ref_1_z"), c.phase[0]
    assert z0 <= -0.14 + 1e-12
    steps = 100
    for _ in range(steps):
        c.step([False] * 4)
    dphi = (c.phase[0] - p0) % (2 * math.pi)
    omega = 2 * math.pi / 0.4
    # depth grows as descent_rate * (phi - phi_AEP) / omega
    assert c.get("tip_ref_1_z") - z0 == pytest.approx(-0.2 * dphi / omega, rel=1e-9)
    assert c.get("tip_ref_1_x") == pytest.approx(0.028, abs=1e-15)  # straight down from the AEP
    # clamp at the reach
    for _ in range(3000):
        c.step([False] * 4)
    x, z = c.get("tip_ref_1_x"), c.get("tip_ref_1_z")
    assert math.hypot(x, z) == pytest.approx(0.99 * 0.16, rel=1e-12)
    # landing: LP is the tip at that instant, phase -> phi_AEP
    c.step([True, False, False, False])
    assert c.get("landings_1") == 1 and c.phase[0] == PHI_AEP
    assert (c.get("tip_ref_1_x"), c.get("tip_ref_1_z")) == pytest.approx((x, z), abs=1e-15)


def test_contact_in_stance_does_not_reset(make_cpg):
    c = make_cpg(phi0_1=PHI_AEP + 0.1, phi0_2=PHI_AEP + 0.1 + math.pi)
    for n in range(2000):  # 0.2 s, still in stance
        c.step([n % 2 == 0, True, False, False])
        assert c.get("mode_1") == STANCE
    assert c.get("landings_1") == 0 and c.get("landings_2") == 0
