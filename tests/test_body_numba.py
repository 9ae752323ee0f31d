"""The compiled twin (body_numba.BodyUnit) against the Exudyn body (body_exudyn.BodyUnit): same
contract, round-off agreement step by step, no processes or Exudyn at import, its own identity.
The closed-loop comparisons (30 s trot, quick studies) are in tests/test_body_contact_modes.py."""
from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from body_exudyn import BodyUnit as ExudynBody
from body_exudyn import kernels as K
from body_exudyn.model import LIMB_JOINT, NQ
from body_numba import BodyUnit as TwinBody

H = 1e-4
LIMBS = (1, 2, 3, 4)
REF_NAMES = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]
ROOT = Path(__file__).resolve().parent.parent
MODES = ("stage", "step")


def test_unrolled_solver_is_the_generators_output_for_the_bodys_tree():
    from body_numba import gen_ltl
    committed = (ROOT / "body_numba" / "_ltl_tree.py").read_text()
    assert committed == gen_ltl.generate(gen_ltl.tree_parents())
    # and the generator depends on the parents: another tree would give other code
    other = list(gen_ltl.tree_parents())
    other[14] = 12
    assert gen_ltl.generate(other) != committed


def test_import_starts_no_process_and_does_not_import_exudyn():
    code = textwrap.dedent("""
        import sys
        events = []
        def hook(name, args):
            if name.startswith(("subprocess.", "os.system", "os.posix_spawn", "os.exec", "os.fork", "os.spawn")):
                events.append(name)
        sys.addaudithook(hook)
        import body_numba
        u = body_numba.BodyUnit()
        print(repr((events, "exudyn" in sys.modules)))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    events, exudyn_loaded = eval(r.stdout.strip().splitlines()[-1])
    assert events == [] and exudyn_loaded is False


def test_same_contract_different_identity():
    a, b = ExudynBody(), TwinBody()
    va, vb = a.variables, b.variables
    assert list(va) == list(vb)
    for n in va:
        x, y = va[n], vb[n]
        assert (x.vr, x.type, x.causality, x.variability, x.unit, x.description) == \
               (y.vr, y.type, y.causality, y.variability, y.unit, y.description), n
        assert x.start == y.start or (isinstance(x.start, float) and math.isnan(x.start) and math.isnan(y.start)), n
    ia, ib = a.identity(), b.identity()
    assert repr(ia["parameters"]) == repr(ib["parameters"])     # NaN defaults included
    assert ia != ib and ia["class"] != ib["class"] and ia["source"] != ib["source"]
    assert "exudyn" in ia and "exudyn" not in ib


def _ik(x, z, knee, l1=0.08, l2=0.08):
    c2 = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    t2 = math.copysign(math.acos(max(-1.0, min(1.0, c2))), knee)
    return math.atan2(-x, -z) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2)), t2


def trot_targets(n: int) -> np.ndarray:
    """n steps of open-loop trot-in-place targets (swing height 2 cm, period 0.4 s, 0.5 s ramp), the
    order of REF_NAMES: contacts come and go at every stride."""
    knee = {1: 1.0, 2: 1.0, 3: -1.0, 4: -1.0}
    phase0 = {1: 0.0, 4: 0.0, 2: 0.5, 3: 0.5}
    out = np.empty((n, 8))
    for s in range(n):
        t = s * H
        for k, i in enumerate(LIMBS):
            ph = (t / 0.4 + phase0[i]) % 1.0
            z = -0.14 + (min(1.0, 2 * t) * 0.02 * math.sin(2 * math.pi * ph) if ph < 0.5 else 0.0)
            out[s, 2 * k:2 * k + 2] = _ik(0.01 * math.sin(2 * math.pi * t / 0.4), z, knee[i])
    return out


@pytest.mark.parametrize("mode", MODES)
def test_open_loop_agrees_with_exudyn_to_1e_12(mode):
    n = 8000                                   # 0.8 s: two strides, every tip lands and lifts twice
    tg = trot_targets(n)
    units = [ExudynBody(contact_mode=mode), TwinBody(contact_mode=mode)]
    io = []
    for u in units:
        u.initialize(H)
        io.append((u.make_setter(REF_NAMES), u.make_getter([f"contact_{i}" for i in LIMBS])))
    worst, lands, diff_c = 0.0, 0, 0
    prev = np.ones(4, dtype=np.int32)
    for s in range(n):
        for (set_t, buf), _ in io:
            buf[:] = tg[s]
            set_t()
        for u in units:
            u.step()
        (qa, va), (qb, vb) = units[0].coordinates(), units[1].coordinates()
        worst = max(worst, float(np.abs(qa - qb).max()), float(np.abs(va - vb).max()) * H)
        ca, cb = units[0].C.copy(), units[1].C.copy()
        diff_c += int((ca != cb).any())
        lands += int(((ca == 1) & (prev == 0)).sum())
        prev = ca
    assert lands >= 8                          # contacts really came and went
    assert diff_c == 0
    assert worst < 1e-12, worst
    ya, yb = units[0].Y, units[1].Y
    np.testing.assert_allclose(yb, ya, rtol=0, atol=1e-10)   # every output, forces in N included


def _random_state(rng, td):
    """A state near the standing posture with random rates, some tips below the ground."""
    from body_exudyn.params import BodyParams
    p = BodyParams()
    q = np.zeros(NQ)
    for (i, j), k in LIMB_JOINT.items():
        q[k] = p.standing_angles(i)[j - 1] + rng.normal(0, 0.15)
    q[0:2] = rng.normal(0, 0.5, 2)             # far from the world origin too
    q[2] = 0.139 + rng.normal(0, 0.004)
    q[3:7] = rng.normal(0, 0.05, 4)
    qt = rng.normal(0, 0.5, NQ)
    return q, qt


@pytest.mark.parametrize("mode", MODES)
def test_one_step_from_random_states_agrees_with_exudyn(mode):
    """Fails when one body changes and not the other: the applied forces (PD, waist, contact with its
    anchors) and the RK step from the same random states, Exudyn's built-in control and user
    function against the twin's, to round-off (1e-13 relative to the state's scale)."""
    rng = np.random.default_rng(7)
    ex, tw = ExudynBody(contact_mode=mode), TwinBody(contact_mode=mode)
    ex.initialize(H)
    tw.initialize(H)
    sd = ex.model.mbs.systemData
    import exudyn as exu
    set_ta, buf_a = ex.make_setter(REF_NAMES)
    set_tb, buf_b = tw.make_setter(REF_NAMES)
    cases = 0
    for trial in range(60):
        q, qt = _random_state(rng, ex.td)
        targets = rng.normal(0, 0.8, 8)
        # anchors near the tips (1 mm), set for about half of them
        W = np.zeros(K.W_LEN)
        Rs, os_, axes, pos, vel, lam, J = K.work_views(W)
        K.tip_kinematics(q, qt, ex.td.I, ex.td.G, Rs, os_, axes, pos, vel, J)
        anchors = (pos + rng.normal(0, 1e-3, (4, 3))).ravel()
        aset = (rng.random(4) < 0.5).astype(float)
        for u in (ex, tw):
            u.S[K.S_ANCHOR:K.S_ANCHOR + 12] = anchors
            u.S[K.S_ASET:K.S_ASET + 4] = aset
            u._bq[:] = q
            u._bqt[:] = qt
        buf_a[:] = targets
        buf_b[:] = targets
        set_ta()
        set_tb()
        sd.SetODE2Coordinates(list(q), configuration=exu.ConfigurationType.Current)
        sd.SetODE2Coordinates_t(list(qt), configuration=exu.ConfigurationType.Current)
        tw.X[:NQ], tw.X[NQ:] = q, qt
        ex.step()
        tw.step()
        (qa, va), (qb, vb) = ex.coordinates(), tw.coordinates()
        assert not np.array_equal(qa, q)
        scale = 1.0 + float(np.abs(va).max())
        assert np.abs(qa - qb).max() < 1e-13 * scale and np.abs(va - vb).max() < 1e-13 * scale * 1e2, trial
        np.testing.assert_array_equal(ex.S[K.S_ASET:K.S_ASET + 4], tw.S[K.S_ASET:K.S_ASET + 4])
        np.testing.assert_allclose(ex.S[K.S_ANCHOR:K.S_ANCHOR + 12], tw.S[K.S_ANCHOR:K.S_ANCHOR + 12],
                                   rtol=0, atol=1e-15)
        cases += int(ex.Y[K.Y_CONTACT:K.Y_CONTACT + 4].sum() > 0)
    assert cases >= 20                          # the contact force was really part of many steps


def test_twin_refuses_a_changed_tree_and_runs_many_steps_in_one_call(monkeypatch):
    from body_numba import dynamics as D
    from cosim.unit import UnitError
    with monkeypatch.context() as mp:
        mp.setattr(D, "LTL_PARENT", D.LTL_PARENT[:-1] + (12,))
        with pytest.raises(UnitError, match="gen_ltl"):
            TwinBody().initialize(H)
    tw = TwinBody()
    tw.initialize(H)
    tg = np.tile([tw.get(n) for n in REF_NAMES], (5000, 1))
    done, st = tw.run_targets(tg)
    assert (done, st) == (5000, 0) and tw.n == 5000
    fz = sum(tw.get(f"grf_{i}_z") for i in LIMBS)
    assert abs(fz / (tw.td.total_mass * 9.81) - 1) < 0.01
    M = D.mass_matrix(tw.td, tw.coordinates()[0])
    np.testing.assert_allclose(M, tw.td.mass_matrix(tw.coordinates()[0]), rtol=0, atol=1e-14)


def _closed_loop(compiled: bool, scheme: str = "gauss-seidel", steps: int = 15000, extra: str = "",
                 body: str = "body_numba:BodyUnit"):
    """The quick trot with the twin (or ``body``) through the master, in its compiled loop or its
    Python loop."""
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_run import study_text
    from cosim.master import Master
    from cosim.run import build_system
    from quadruped.recorders import LandingRecorder
    from quadruped.study import load_study
    path = ROOT / "studies" / "trot.toml"
    cfg = load_study(path, quick=True, text=study_text(path, body, extra)).runs()[0]
    rec = LandingRecorder()
    m = Master(build_system(cfg), H, scheme, [rec], compiled=compiled)
    res = m.run(steps)
    return m, res, rec.tables()["events"]


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("body", ["body_numba:BodyUnit", "body_exudyn:BodyUnit"])
def test_the_masters_compiled_loop_gives_the_python_loops_bits(body, scheme):
    """cosim.native runs the same ops on the same buffers: the state, the landing rows (recorded in
    Python at the steps the compiled loop hands back) and the step counts are identical; the Exudyn
    body's step runs in Python from the compiled loop, the exchange around it compiled."""
    (mp, rp, ep), (mc, rc, ec) = (_closed_loop(c, scheme, body=body) for c in (False, True))
    assert not mp.ran_compiled and mc.ran_compiled
    assert rp.status == rc.status and rp.steps == rc.steps == 15000
    for a, b in zip(mp.units["body"].coordinates(), mc.units["body"].coordinates()):
        assert np.array_equal(a, b)
    assert len(ec) >= 8 and ep.equals(ec)
    assert mc.units["controller"].n == mc.units["body"].n == 15000


def test_a_fall_in_the_compiled_loop_is_the_python_loops_fall():
    (_, rp, ep), (mc, rc, ec) = (_closed_loop(c, extra="fall_height = 0.135") for c in (False, True))
    assert rc.status.value == "failed" and rc.reason == rp.reason and rc.reason.startswith("fall:")
    assert rc.steps == rp.steps < 15000 and ep.equals(ec)
    assert mc.units["body"].state.value == "failed"
