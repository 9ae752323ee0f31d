"""The CPG's unstated structural choices (issue 23), each a fixed parameter of the FMU and its twin:
each variant does what its description says, and the FMU and the twin agree on it to 1e-12.

* ``late_foot`` — a swing past the AEP without a touchdown: 0 straight down, 1 the closed curve's
  lower arc back to the PEP, 2 held at the AEP (Sec. II B 2: the curve "continues until the limb tip
  touches the ground");
* ``landing_position`` — where the stance line starts: 0 the commanded tip at the touchdown, 1 the
  tip measured from the joint-angle inputs ("a straight line from the landing position (LP) to the
  PEP");
* the landing rule's ``debounce_time`` and ``arm_fraction``, 0 allowed (Eq. 7 resets "when the tip
  lands", at any touchdown).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.twin import LATE, STANCE, SWING, PhaseResetCPGTwin
from fmu_driver import CPGFmu
from scenarios import virtual_ground_contacts

H = 1e-4


def _free_run(twin: PhaseResetCPGTwin, seconds: float):
    """Step with every contact false; the commanded tips and modes of limb 1 at every step."""
    tips, modes, phis = [], [], []
    for _ in range(int(round(seconds / H))):
        twin.step([False] * 4)
        tips.append(twin.tip[0].copy())
        modes.append(twin.mode[0])
        phis.append(twin.phi[0])
    return np.array(tips), np.array(modes), np.array(phis)


@pytest.mark.parametrize("late_foot", [0, 1, 2])
def test_each_late_foot_moves_the_tip_as_described(late_foot):
    twin = PhaseResetCPGTwin(H, ramp_time=0.0, late_foot=late_foot)
    tips, modes, phis = _free_run(twin, 0.9)
    late = modes == LATE
    assert late.sum() > 1000  # no ground: limb 1 stays late for most of the run
    p = twin.p
    x_aep, x_pep, line = p["x_offset"] + p["D"] / 2, p["x_offset"] - p["D"] / 2, -p["hip_height"]
    x, z = tips[late, 0], tips[late, 1]
    if late_foot == 0:    # straight down from the AEP, until the leg's reach
        reach = p["reach_fraction"] * (p["l1"] + p["l2"])
        assert np.allclose(x, x_aep) and np.all(np.diff(z) <= 1e-15)
        assert z[-1] == pytest.approx(-math.sqrt(reach ** 2 - x_aep ** 2), abs=1e-12) and z[-1] < line - 0.01
    elif late_foot == 1:  # back along the lower arc: mid-way at depth swing_height, then to the PEP
        assert np.all(np.diff(x) <= 1e-15) and x[-1] == pytest.approx(x_pep, abs=1e-9)
        assert z.min() == pytest.approx(line - p["swing_height"], abs=1e-6) and z[-1] == pytest.approx(line, abs=1e-9)
    else:                 # held at the AEP, on the stance line
        assert np.allclose(x, x_aep) and np.allclose(z, line)


@pytest.mark.parametrize("params", [{"late_foot": 1}, {"late_foot": 2}, {"landing_position": 1},
                                    {"debounce_time": 0.0, "arm_fraction": 0.0}])
def test_fmu_matches_twin_for_each_variant(cpg_fmu, params):
    contacts, _ = virtual_ground_contacts(3.0, H, **params)
    twin = PhaseResetCPGTwin(H, **params)
    fmu = CPGFmu(cpg_fmu, H).init(**params)
    rng = np.random.default_rng(7)
    worst = 0.0
    try:
        for c in contacts:
            # measured joint angles: the commanded ones with a few mrad of tracking error
            theta = twin.theta_ref + rng.normal(0.0, 0.003, (4, 2))
            fmu.step(c, theta)
            twin.step(c, theta)
            worst = max(worst, float(np.max(np.abs(fmu.theta_ref - twin.theta_ref))),
                        float(np.max(np.abs(fmu.phase - twin.phase))))
        landings = [fmu.get(f"landings_{i}") for i in range(1, 5)]
    finally:
        fmu.close()
    assert landings == list(twin.landings) and sum(landings) >= 15
    assert worst <= 1e-12, worst


@pytest.mark.parametrize("landing_position", [0, 1])
def test_the_stance_line_starts_at_the_chosen_landing_position(landing_position):
    """Land limb 1 once with the measured tip 6 mm below and 4 mm ahead of the commanded one: the
    stance line starts at the commanded tip (0) or at the measured one (1)."""
    twin = PhaseResetCPGTwin(H, ramp_time=0.0, landing_position=landing_position)
    p = twin.p
    while not (twin.mode[0] == SWING and twin.phi[0] > 0.9 * twin.phi_aep()):
        twin.step([False] * 4)
    commanded = twin.tip[0].copy()
    t1, t2 = PhaseResetCPGTwin.inverse_kinematics(commanded[0] + 0.004, commanded[1] - 0.006, p["l1"], p["l2"], 1)
    theta = np.array(twin.theta_ref)
    theta[0] = (t1, t2)
    twin.step([True, False, False, False], theta)
    assert twin.mode[0] == STANCE and twin.landings[0] == 1
    lp = np.array(twin.lp[0])
    want = commanded if landing_position == 0 else commanded + (0.004, -0.006)
    # the commanded LP is the tip at the landing step (one more step of swing than `commanded`)
    assert np.allclose(lp, want, atol=3e-4 if landing_position == 0 else 1e-12), (lp, want)
    assert np.allclose(twin.tip[0], lp, atol=1e-4)  # the stance starts there


def test_a_landing_rule_of_zero_resets_at_any_touchdown():
    """debounce_time = arm_fraction = 0: a graze one step after lift-off resets the phase (Eq. 7 taken
    literally); the default rule (5 ms off the ground, past the apex) ignores it."""
    for params, expect in (({}, 0), ({"debounce_time": 0.0, "arm_fraction": 0.0}, 1)):
        twin = PhaseResetCPGTwin(H, ramp_time=0.0, **params)
        while twin.mode[0] != SWING:
            twin.step([True] * 4)
        twin.step([False, True, True, True])  # one step off the ground
        twin.step([True, True, True, True])   # the graze
        assert twin.landings[0] == expect, params
        if expect:
            assert twin.phi[0] == twin.phi_aep() and twin.phi_land[0] < 0.1 * math.pi
