"""The FMU and the Python twin agree to 1e-12 over 5 s of scripted contacts."""
import numpy as np
import pytest

from fmu_driver import CPGFmu
from scenarios import virtual_ground_contacts
from controllers.twin import PhaseResetCPGTwin

H = 1e-4


@pytest.fixture(scope="module")
def scripted():
    return virtual_ground_contacts(5.0, H)


def test_script_exercises_landings_late_feet_and_chatter(scripted):
    contacts, twin = scripted
    assert np.all(twin.landings >= 8)                       # every limb keeps landing
    rises = (np.diff(contacts.astype(int), axis=0) == 1).sum(axis=0)
    assert np.all(rises > 2 * twin.landings)                # many more rising edges than resets
    # limb 2's ground is below the stance line: it lands late, after phi_AEP
    assert twin.phi_land[1] > twin.phi_aep()
    # limb 1's ground is above: it lands early
    assert twin.phi_land[0] < twin.phi_aep()


def test_fmu_matches_twin_to_1e12(cpg_fmu, scripted):
    contacts, _ = scripted
    twin = PhaseResetCPGTwin(H)
    fmu = CPGFmu(cpg_fmu, H).init()
    worst_phase = worst_theta = worst_tip = 0.0
    try:
        for c in contacts:
            fmu.step(c)
            twin.step(c)
            worst_phase = max(worst_phase, np.max(np.abs(fmu.phase - twin.phase)))
            worst_theta = max(worst_theta, np.max(np.abs(fmu.theta_ref - twin.theta_ref)))
            worst_tip = max(worst_tip, np.max(np.abs(fmu.tip - twin.tip)))
        landings = [fmu.get(f"landings_{i}") for i in range(1, 5)]
    finally:
        fmu.close()
    assert landings == list(twin.landings)
    assert worst_phase <= 1e-12 and worst_theta <= 1e-12 and worst_tip <= 1e-12, (worst_phase, worst_theta, worst_tip)


def test_tunable_change_mid_run_matches(cpg_fmu):
    """A study changing T_st and D between steps gets the same response from FMU and twin."""
    contacts, _ = virtual_ground_contacts(1.0, H)
    twin = PhaseResetCPGTwin(H)
    fmu = CPGFmu(cpg_fmu, H).init()
    try:
        for n, c in enumerate(contacts):
            if n == 4000:
                twin.set_parameter("T_st", 0.25)
                fmu.set(T_st=0.25)
                twin.set_parameter("D", 0.04)
                fmu.set(D=0.04)
            fmu.step(c)
            twin.step(c)
        assert np.max(np.abs(fmu.phase - twin.phase)) <= 1e-12
        assert np.max(np.abs(fmu.theta_ref - twin.theta_ref)) <= 1e-12
    finally:
        fmu.close()
