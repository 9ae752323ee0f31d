"""Rhythm generator (Eqs. 2, 3, 6, 9) of the PhaseResetCPG FMU, no resetting (contacts false)."""
import math

import numpy as np
import pytest

from fmu_driver import CPGFmu
from controllers.twin import PhaseResetCPGTwin

H = 1e-4
NO_CONTACT = [False] * 4


@pytest.fixture
def make_cpg(cpg_fmu):
    made = []

    def _make(**params):
        c = CPGFmu(cpg_fmu, H).init(**params)
        made.append(c)
        return c

    yield _make
    for c in made:
        c.close()


def wrap(x):
    return np.mod(x, 2 * np.pi)


def test_delta12_locks_to_pi_at_the_two_oscillator_rate(make_cpg):
    """d(D12)/dt = -2K sin(D12 - pi) => tan((D-pi)/2) = tan((D0-pi)/2) exp(-2Kt), decay rate 2K."""
    K = 10.0
    x0 = 1.2  # initial D12 - pi (rad)
    phi0 = {"phi0_1": 2.0 + x0, "phi0_2": 2.0 - math.pi, "phi0_3": 1.0, "phi0_4": 1.0 + math.pi}
    phi0["phi0_2"] %= 2 * math.pi
    c = make_cpg(K_1_2=K, K_2_1=K, **phi0)
    worst = 0.0
    x_at = {}
    for n in range(1, 3001):
        c.step(NO_CONTACT)
        if n % 100 == 0:
            p = c.phase
            x = (wrap(p[0] - p[1]) - math.pi + math.pi) % (2 * math.pi) - math.pi
            x_exact = 2 * math.atan(math.tan(x0 / 2) * math.exp(-2 * K * n * H))
            worst = max(worst, abs(x - x_exact))
            x_at[n] = x
    assert worst < 1e-9
    # the FMU's D12 decays at 2K, not at K (one oscillator's rate): after 0.1 s it is far from the K-rate law
    x_k_rate = 2 * math.atan(math.tan(x0 / 2) * math.exp(-K * 0.1))
    assert abs(x_at[1000] - x_k_rate) > 1e-2 and abs(x_at[1000]) < abs(x_k_rate)


def test_delta13_is_neutral_without_resetting(make_cpg):
    """K13 = K31 = 0, D12 = D34 = pi at start: nothing moves D13 (paper, Sec. II D)."""
    d13 = 0.7
    c = make_cpg(phi0_1=1.0 + d13, phi0_2=1.0 + d13 + math.pi, phi0_3=1.0, phi0_4=1.0 + math.pi)
    start = wrap(c.phase[0] - c.phase[2])
    for _ in range(50000):  # 5 s
        c.step(NO_CONTACT)
    assert c.get("landings_1") == 0
    assert abs(wrap(c.phase[0] - c.phase[2]) - start) < 1e-10
    assert abs(wrap(c.phase[0] - c.phase[1]) - math.pi) < 1e-10


def test_delta13_moves_by_half_the_locking_transient(make_cpg):
    """From D12 = pi + x0 the mean of phi1, phi2 is conserved, so phi1 moves by -x0/2 and D13 with it."""
    x0 = 0.8
    c = make_cpg(phi0_1=1.0 + x0 + math.pi, phi0_2=1.0, phi0_3=1.0 + math.pi, phi0_4=1.0)
    start = wrap(c.phase[0] - c.phase[2])
    for _ in range(20000):  # 2 s: 40 time constants of 1/(2K)
        c.step(NO_CONTACT)
    moved = (wrap(c.phase[0] - c.phase[2]) - start + math.pi) % (2 * math.pi) - math.pi
    assert abs(moved - (-x0 / 2)) < 1e-8
    assert abs(moved) > 0.3


def test_free_running_frequency_is_omega(make_cpg):
    """Eq. 3: omega = 2 pi / (T_sw + T_st); locked phases run at omega."""
    c = make_cpg(T_st=0.5)
    p0 = c.phase.copy()
    for _ in range(1000):
        c.step(NO_CONTACT)
    omega = 2 * math.pi / (0.1 + 0.5)
    assert np.allclose(wrap(c.phase - p0 - omega * 0.1 + 1) - 1, 0.0, atol=1e-12)


def test_phases_stay_in_range_and_twin_substeps(make_cpg):
    """internal_step < h splits the step into RK4 substeps; phases are reported in [0, 2pi)."""
    tw1 = PhaseResetCPGTwin(1e-2, phi0_1=5.0, phi0_2=0.3)
    tw10 = PhaseResetCPGTwin(1e-2, phi0_1=5.0, phi0_2=0.3, internal_step=1e-3)
    ref = PhaseResetCPGTwin(1e-4, phi0_1=5.0, phi0_2=0.3)
    for _ in range(50):
        tw1.step(NO_CONTACT)
        tw10.step(NO_CONTACT)
        for _ in range(100):
            ref.step(NO_CONTACT)
        assert np.all((tw10.phase >= 0) & (tw10.phase < 2 * np.pi))
    e1 = np.max(np.abs(wrap(tw1.phase - ref.phase + 1) - 1))
    e10 = np.max(np.abs(wrap(tw10.phase - ref.phase + 1) - 1))
    assert e10 < e1 / 1000  # RK4: a 10x smaller step gives a ~1e4 smaller error
