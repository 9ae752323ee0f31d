"""Tests of the Exudyn body unit (issue 3). Each asserts a property that could fail."""
from __future__ import annotations

import math

import numpy as np
import pytest

from body_exudyn import BodyUnit
from cosim.unit import StepFailed, UnitError, UnitState

H = 1e-4
G = 9.81
LIMBS = (1, 2, 3, 4)
REF_NAMES = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]
KNEE = {1: 1.0, 2: 1.0, 3: -1.0, 4: -1.0}   # default posture: fore knees forward, hind backward


def ik(x: float, z: float, l1: float = 0.08, l2: float = 0.08, knee: float = 1.0) -> tuple[float, float]:
    """2-link IK in the contract convention (knee forward, theta2 > 0, if knee = +1)."""
    c2 = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    t2 = math.copysign(math.acos(max(-1.0, min(1.0, c2))), knee)
    a = math.atan2(-x, -z)
    b = math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    return a - b, t2


def run(u: BodyUnit, n: int, names: list[str]) -> np.ndarray:
    g, out = u.make_getter(names)
    rec = np.empty((n + 1, len(names)))
    g()
    rec[0] = out
    for k in range(n):
        u.step()
        g()
        rec[k + 1] = out
    return rec


# ---------------------------------------------------------------- standing
def test_standing_contact_forces_carry_the_weight():
    u = BodyUnit()
    u.initialize(H)
    assert abs(u.get("total_mass") - 2.8) < 1e-12
    rec = run(u, 5000, [f"grf_{i}_z" for i in LIMBS] + ["x_3"])
    fz = rec[-500:, :4].sum(axis=1)
    assert np.all(np.abs(fz / (2.8 * G) - 1.0) < 0.005), fz[[0, -1]]
    assert all(u.get(f"contact_{i}") for i in LIMBS)
    # mirrored knees (fore forward, hind backward, as the CPG): each leg carries a quarter
    assert u.get("theta_ref_1_2") > 0 > u.get("theta_ref_3_2")
    assert np.all(np.abs(rec[-1, :4] / (2.8 * G / 4) - 1) < 0.01), rec[-1, :4]
    # standing: hips stay near the nominal 0.14 m
    assert 0.13 < rec[-1, 4] < 0.145


# ---------------------------------------------------------------- free fall
def test_free_fall_follows_g_t2_over_2():
    u = BodyUnit(hip_height0=0.30)
    u.initialize(H)
    rec = run(u, 3000, ["x_3", "tip_1_z"])
    t = np.arange(rec.shape[0]) * H
    tip0 = rec[0, 1]
    t_td = math.sqrt(2 * tip0 / G)
    before = t < t_td - 0.002
    assert before.sum() > 1000
    z_pred = 0.30 - 0.5 * G * t[before] ** 2
    assert np.max(np.abs(rec[before, 0] - z_pred)) < 1e-10
    # and it does land: after touchdown the fall is stopped
    assert rec[-1, 0] > 0.30 - 0.5 * G * t[-1] ** 2 + 0.01


# ---------------------------------------------------------------- waist
@pytest.mark.parametrize("f", [2.0, 5.0])
def test_waist_free_oscillation_frequency_and_damping(f):
    zeta = 0.1
    # kappa0_mode = 0: kappa0 is the free-free roll-mode inertia, so f is this oscillation's frequency
    u = BodyUnit(gravity=0.0, contact_on=0.0, hip_height0=0.5, theta_w0=0.01, f=f, zeta0=zeta, kappa0_mode=0.0)
    u.initialize(H)
    n = int(3.0 / f / H)
    th = run(u, n, ["theta_w"])[:, 0]
    t = np.arange(th.size) * H
    i = np.where((th[:-1] > 0) & (th[1:] <= 0))[0]
    tc = t[i] + th[i] / (th[i] - th[i + 1]) * H
    fd = 1.0 / np.mean(np.diff(tc))
    assert abs(fd / (f * math.sqrt(1 - zeta ** 2)) - 1) < 0.02
    pk = [k for k in range(1, th.size - 1) if th[k] > th[k - 1] and th[k] >= th[k + 1] and th[k] > 0]
    decay = -np.polyfit(t[pk], np.log(th[pk]), 1)[0]
    assert abs(decay / (zeta * 2 * math.pi * f) - 1) < 0.02
    # Eq. (8) as reported
    k0 = u.get("kappa0")
    assert abs(u.get("kappa_w") - k0 * (2 * math.pi * f) ** 2) < 1e-12
    assert abs(u.get("sigma_w") - 2 * k0 * zeta * 2 * math.pi * f) < 1e-12


def test_kappa0_ground_is_the_reduced_roll_inertia_about_the_ground_line():
    """Independent check from Table I geometry: box bodies and cylinder links in the IK standing posture."""
    u = BodyUnit(kappa0_mode=1.0)
    p = u.p
    hz = p.hip_height0  # body COM plane height (hip_z = 0)

    def half(limbs):
        I = p.m_body * (p.body_width ** 2 + p.body_height ** 2) / 12 + p.m_body * hz ** 2
        for i in limbs:
            t1, t2 = p.standing_angles(i)
            y = -p.body_width / 2 if i in (1, 3) else p.body_width / 2
            for m, L, a, z_top in ((p.m_upper, p.l_upper, t1, hz),
                                   (p.m_lower, p.l_lower, t1 + t2, hz - p.l_upper * math.cos(t1))):
                r = p.link_radius
                Ixx = m * (3 * r * r + L * L) / 12 * math.cos(a) ** 2 + m * r * r / 2 * math.sin(a) ** 2
                zc = z_top - L / 2 * math.cos(a)
                I += Ixx + m * (y * y + zc * zc)
        return I
    If, Ir = half((1, 2)), half((3, 4))
    assert abs(u.get("kappa0_ground") / (If * Ir / (If + Ir)) - 1) < 1e-9
    assert u.get("kappa0") == u.get("kappa0_ground")
    assert BodyUnit(kappa0_set=0.02).get("kappa0") == 0.02
    with pytest.raises(UnitError, match="kappa0_mode"):
        BodyUnit(kappa0_mode=4.0)


def test_kappa0_is_reported_and_f_is_tunable_between_steps():
    u = BodyUnit(kappa0_mode=0.0)
    k0 = u.get("kappa0")
    assert 1e-3 < k0 < 3e-3
    u.initialize(H)
    u.step()
    u.set_parameters({"f": 7.0})
    assert abs(u.get("kappa_w") - k0 * (2 * math.pi * 7.0) ** 2) < 1e-12
    u.step()
    with pytest.raises(UnitError, match="m_body"):
        u.set_parameters({"m_body": 2.0})   # fixed after initialize


# ---------------------------------------------------------------- energy
def test_energy_conserved_without_damping_and_contact():
    p = dict(gravity=0.0, contact_on=0.0, hip_height0=1.0, theta_w0=0.15, zeta0=0.0, f=4.0,
             sigma_leg=0.0, kappa_leg=20.0, knee_dir_hind=1.0, kappa0_mode=0.0)
    for i in LIMBS:
        p[f"theta0_{i}_1"] = -0.3 + 0.1 * i
    u = BodyUnit(**p)
    s, buf = u.make_setter(REF_NAMES)     # targets: the knee-forward IK posture, away from theta0
    buf[:] = [v for _ in LIMBS for v in ik(0.0, -0.14)]
    s()
    u.initialize(H)
    E0 = u.energy()
    E = [E0]
    for k in range(10000):
        u.step()
        if k % 100 == 99:
            E.append(u.energy())
    E = np.array(E)
    # the motion must be non-trivial: the springs exchange energy with the links
    q, qt = u.coordinates()
    assert np.max(np.abs(qt[7:])) > 0.1
    assert np.max(np.abs(E - E0)) / abs(E0) < 1e-6, np.max(np.abs(E - E0)) / abs(E0)


# ---------------------------------------------------------------- determinism
def _trajectory():
    u = BodyUnit()
    u.initialize(H)
    s, buf = u.make_setter(REF_NAMES)
    names = [v for v, var in u.variables.items() if var.causality.value == "output" and var.type.value == "Real"]
    g, out = u.make_getter(names)
    rec = []
    for n in range(2000):
        t = n * H
        for k, i in enumerate(LIMBS):
            z = -0.14 + 0.02 * max(0.0, math.sin(2 * math.pi * t / 0.2 + math.pi * (i in (2, 3))))
            buf[2 * k], buf[2 * k + 1] = ik(0.01 * math.sin(7 * t), z, knee=KNEE[i])
        s()
        u.step()
        g()
        rec.append(out.copy())
    return np.array(rec)


def test_determinism_bit_identical():
    a, b = _trajectory(), _trajectory()
    assert a.tobytes() == b.tobytes()


# ---------------------------------------------------------------- stepping in place
def test_trot_in_place_10s_without_falling():
    u = BodyUnit()
    u.initialize(H)
    s, buf = u.make_setter(REF_NAMES)
    g, out = u.make_getter(["x_3", "euler_1", "euler_2"] + [f"slip_{i}" for i in LIMBS])
    gc, oc = u.make_getter([f"contact_{i}" for i in LIMBS])
    T, Hs = 0.4, 0.02
    phase0 = {1: 0.0, 4: 0.0, 2: 0.5, 3: 0.5}
    max_slip = np.zeros(4)
    n_air = np.zeros(4)
    min_z = 1.0
    for n in range(100000):
        t = n * H
        ramp = min(1.0, t)
        for k, i in enumerate(LIMBS):
            ph = (t / T + phase0[i]) % 1.0
            z = -0.14 + (ramp * Hs * math.sin(math.pi * ph / 0.5) if ph < 0.5 else 0.0)
            buf[2 * k], buf[2 * k + 1] = ik(0.0, z, knee=KNEE[i])
        s()
        u.step()           # raises StepFailed on a fall
        g()
        gc()
        if t > 2.0:
            np.maximum(max_slip, out[3:7], out=max_slip)
            n_air += 1 - oc
            min_z = min(min_z, out[0])
    assert u.state is UnitState.INITIALIZED
    assert min_z > 0.12
    assert np.all(n_air > 0.3 * 80000)       # every leg really swings
    assert np.all(max_slip < 1e-3), max_slip  # tips rarely slip (< 1 mm per stance)


# ---------------------------------------------------------------- bad input and faults
@pytest.mark.parametrize("name,value", [("m_body", -1.0), ("f", 0.0), ("f", -2.0), ("l_upper", 0.0),
                                        ("body_length", 0.0), ("K_TL_z", -1.0), ("m_lower", float("nan"))])
def test_bad_parameters_are_named(name, value):
    u = BodyUnit()
    with pytest.raises(UnitError, match=name):
        u.set_parameters({name: value})


def test_unknown_parameter_is_named():
    with pytest.raises(UnitError, match="no_such_param"):
        BodyUnit(no_such_param=1.0)


def test_huge_gains_diverge_as_step_failed():
    u = BodyUnit(kappa_leg=1e7, sigma_leg=0.0)
    u.initialize(H)
    s, buf = u.make_setter(REF_NAMES)
    buf[:] = 1.0
    s()
    with pytest.raises(StepFailed) as e:
        for _ in range(20000):
            u.step()
    assert e.value.reason in ("nan", "diverged")
    assert u.state is UnitState.FAILED


def test_nan_target_is_step_failed_nan():
    u = BodyUnit()
    u.initialize(H)
    s, buf = u.make_setter(["theta_ref_2_1"])
    buf[0] = float("nan")
    s()
    with pytest.raises(StepFailed) as e:
        u.step()
    assert e.value.reason == "nan"


def test_fall_is_step_failed_fall():
    u = BodyUnit(kappa_leg=0.2, sigma_leg=0.05)   # legs too weak to stand
    u.initialize(H)
    with pytest.raises(StepFailed) as e:
        for _ in range(20000):
            u.step()
    assert e.value.reason == "fall"


def test_getter_setter_buffers_and_types():
    u = BodyUnit()
    u.initialize(H)
    gc, oc = u.make_getter([f"contact_{i}" for i in LIMBS])
    assert oc.dtype == np.int32
    g, out = u.make_getter(["x_3", "hip_1_z", "theta_1_1", "theta_ref_1_1"])
    s, buf = u.make_setter(["theta_ref_1_1"])
    ref = u.get("theta_ref_1_1") + 1e-3
    buf[0] = ref
    s()
    u.step()
    g()
    gc()
    assert out.dtype == np.float64 and out[3] == ref
    assert abs(out[1] - (out[0] + u.get("hip_z"))) < 1e-3
    assert list(oc) == [1, 1, 1, 1]


# ---------------------------------------------------------------- stepping mechanics
def test_stage_mode_contact_function_runs_at_every_rk_stage_and_time_is_step_count():
    """contact_mode 'stage': Exudyn calls the contact user function at each of the 4 RK stages, and
    it carries the contact only (Eq. A8): zero in the air, although the PD torques are not."""
    u = BodyUnit(contact_mode="stage", hip_height0=0.3)
    u.initialize(H)
    m = u.model
    calls, nonzero = [0], [0]
    orig = m._uf

    def counting(*a):
        calls[0] += 1
        out = orig(*a)
        nonzero[0] += any(x != 0.0 for x in out)
        return out

    m.mbs.SetObjectParameter(m.oTree, "forceUserFunction", counting)
    m.mbs.Assemble()
    m.solver.InitializeSolver(m.mbs, m.ss)
    s, buf = u.make_setter(REF_NAMES)
    buf[:] = 0.3                       # far from the posture: large PD torques
    s()
    calls[0] = 0
    for _ in range(500):               # 50 ms of free fall: tips from 0.16 m fall 1.2 cm
        u.step()
    assert calls[0] == 4 * 500 and nonzero[0] == 0
    assert abs(u.get("dtheta_1_1")) > 1.0          # the built-in PD moved the joints
    for _ in range(2500):              # lands: the contact force appears in the callback's output
        u.step()
    assert calls[0] == 4 * 3000 and nonzero[0] > 0
    assert u.time == 3000 * H
    assert m.solver.it.currentTime == 3000 * H


@pytest.mark.parametrize("mode", ["stage", "step"])
def test_pd_and_waist_are_the_trees_built_in_control(mode):
    """Eq. (4) and Eqs. (A6), (8) are the tree's jointPControlVector/jointDControlVector about the
    targets in jointPositionOffsetVector (velocity offset 0); tunable gains reach the tree."""
    from body_exudyn import kernels as K
    from body_exudyn.model import IDX_WAIST, LIMB_JOINT
    u = BodyUnit(contact_mode=mode, f=2.6)
    u.initialize(H)
    m = u.model
    get = lambda name: np.asarray(m.mbs.GetObjectParameter(m.oTree, name))  # noqa: E731
    s, buf = u.make_setter(REF_NAMES)
    buf[:] = np.linspace(-0.5, 0.5, 8)
    s()
    u.step()
    off = get("jointPositionOffsetVector")
    assert [off[LIMB_JOINT[(i, j)]] for i in LIMBS for j in (1, 2)] == list(buf)
    assert np.all(get("jointVelocityOffsetVector") == 0.0)
    P, D = get("jointPControlVector"), get("jointDControlVector")
    assert P[LIMB_JOINT[(2, 1)]] == u.get("kappa_2_1") and D[LIMB_JOINT[(4, 2)]] == u.get("sigma_4_2")
    assert P[IDX_WAIST] == u.get("kappa_w") > 0 and D[IDX_WAIST] == u.get("sigma_w") > 0
    assert np.all(P[:6] == 0.0) and np.all(D[:6] == 0.0)
    u.set_parameters({"f": 3.1, "kappa_leg": 12.0})
    u.step()
    P = get("jointPControlVector")
    assert P[IDX_WAIST] == u.get("kappa_w") and P[LIMB_JOINT[(1, 1)]] == 12.0
    assert u.S[K.S_KP + IDX_WAIST] == P[IDX_WAIST]


def test_step_mode_has_no_user_function_and_holds_the_start_states_contact_force():
    """contact_mode 'step': no Python callback; the tree's jointForceVector during step n+1 is
    J^T lambda of the state at the start of that step (Eqs. A8, A9), anchors as the kernel sets them."""
    from body_exudyn import kernels as K
    u = BodyUnit(contact_mode="step")
    u.initialize(H)
    m = u.model
    assert m._uf == 0 and m.mbs.GetObjectParameter(m.oTree, "forceUserFunction") == 0
    for _ in range(300):
        u.step()
    q, qt = u.coordinates()
    fz = sum(u.get(f"grf_{i}_z") for i in LIMBS)   # lambda at the end of step n = the start of n+1
    S = u.S.copy()
    expect = np.zeros(15)
    assert K.contact_generalized_force_w(q, qt, u.td.I, u.td.G, S, np.zeros(K.W_LEN), expect) == 1
    u.step()
    held = np.asarray(m.mbs.GetObjectParameter(m.oTree, "jointForceVector"))
    assert np.array_equal(held, expect)
    # coordinate 2 is the prismatic z of the root: its generalized force is the sum of lambda_z
    assert held[2] > 0.5 * u.td.total_mass * G and abs(held[2] - fz) < 1e-12 * fz


def test_getters_and_setters_allocate_nothing():
    import tracemalloc
    u = BodyUnit()
    u.initialize(H)
    outs = [v.name for v in u.variables.values() if v.causality.value == "output" and v.type.value == "Real"]
    g, out = u.make_getter(outs)
    gc, oc = u.make_getter([f"contact_{i}" for i in LIMBS])
    s, buf = u.make_setter(REF_NAMES)
    buf[:] = [u.variable(n).start for n in REF_NAMES]
    for _ in range(10):
        g(); gc(); s()  # noqa: E702
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(2000):
        g(); gc(); s()  # noqa: E702
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(st.size_diff for st in after.compare_to(before, "filename") if st.size_diff > 0)
    assert grown < 2000   # 2000 calls of each: would be >= 100 kB if each call allocated


def test_per_joint_gain_overrides_and_shared_gains():
    u = BodyUnit()
    from body_exudyn.params import BodyParams
    u.set_parameters({"kappa_leg": 80.0, "kappa_2_1": 50.0, "sigma_3_2": 0.25})
    assert u.get("kappa_1_1") == 80.0 and u.get("kappa_2_1") == 50.0
    assert u.get("sigma_3_2") == 0.25 and u.get("sigma_1_1") == BodyParams().sigma_leg
    u.initialize(H)
    from body_exudyn import kernels as K
    from body_exudyn.model import LIMB_JOINT
    assert u.S[K.S_KP + LIMB_JOINT[(2, 1)]] == 50.0 and u.S[K.S_KP + LIMB_JOINT[(4, 2)]] == 80.0
    u.set_parameters({"sigma_leg": 0.5})      # tunable between steps
    assert u.S[K.S_KD + LIMB_JOINT[(1, 1)]] == 0.5 and u.S[K.S_KD + LIMB_JOINT[(3, 2)]] == 0.25


def test_kappa0_about_the_waist_axis_is_the_halves_reduced_inertia():
    """kappa0_mode 2: I_f I_r / (I_f + I_r) of the halves (with their legs) about the waist axis."""
    u = BodyUnit("body", kappa0_mode=2.0)
    wi = u.waist_info
    assert u.kappa0 == pytest.approx(wi["I_front_axis"] * wi["I_rear_axis"] / (wi["I_front_axis"] + wi["I_rear_axis"]),
                                     rel=1e-12)
    assert wi["kappa0"] < u.kappa0 < wi["kappa0_ground"]  # between the free-free mode and the feet's


def test_the_waist_mode_on_a_diagonal_pair_of_feet():
    """kappa0_mode 3 (body_exudyn.waist_mode): standing on the right fore and left hind feet, the waist
    mode's ω² grows linearly with κ_w at the slope 1/κ0 over the paper's f range, from a gravity
    rocking mode; on all four feet the waist is locked by the legs."""
    from body_exudyn.waist_mode import AnchoredWaist
    u = BodyUnit("body", kappa0_mode=3.0)
    q0, K_TL = u._q_standing(), (u.p.K_TL_x, u.p.K_TL_y, u.p.K_TL_z)
    diag = AnchoredWaist(u.td, q0, u.S, K_TL)
    assert u.kappa0 == pytest.approx(diag.inertia(), rel=1e-12)
    w_g = 2 * math.pi * diag.gravity_frequency()
    assert 1.0 < diag.gravity_frequency() < 2.0   # below the paper's f range
    for f in (2.0, 2.3, 2.6, 2.9, 3.2):
        k_w = u.kappa0 * (2 * math.pi * f) ** 2   # Eq. 8 with this kappa0
        w = diag.waist_mode(k_w)[0]
        assert w ** 2 == pytest.approx(w_g ** 2 + k_w / u.kappa0, rel=0.02), f
    # near the ground-line inertia of the halves rocking on their feet (kappa0_mode 1)
    assert u.kappa0 == pytest.approx(u.waist_info["kappa0_ground"], rel=0.15)
    four = AnchoredWaist(u.td, q0, u.S, K_TL, feet=(0, 1, 2, 3))
    lo, hi = four.waist_mode(0.0)[0], four.waist_mode(u.kappa0 * (2 * math.pi * 3.2) ** 2)[0]
    assert lo / (2 * math.pi) > 5.0 and hi / lo < 1.1   # on four feet the waist spring hardly matters


@pytest.mark.parametrize("mode, fore, hind", [(0.0, 0.05, -0.15), (1.0, 0.0, -0.10)])
def test_hip_x_mode_places_the_hips(mode, fore, hind):
    """hip_x_mode 0: hips at the bodies' outer ends (front body's front, rear body's back, Table I's
    10 cm bodies); 1: beside each half's COM. Read off the standing tips (under the hips)."""
    u = BodyUnit("body", hip_x_mode=mode)
    u.initialize(1e-4)
    x = [u.get(f"tip_{i}_x") for i in (1, 2, 3, 4)]
    assert x[0] == pytest.approx(fore, abs=1e-12) and x[1] == pytest.approx(fore, abs=1e-12)
    assert x[2] == pytest.approx(hind, abs=1e-12) and x[3] == pytest.approx(hind, abs=1e-12)
    assert u.get("hip_x_mode") == mode
