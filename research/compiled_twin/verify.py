"""Run the compiled twin (twin.py) and the product body (body_exudyn.BodyUnit, Exudyn) side by side.

    python research/compiled_twin/verify.py [--duration 30] [--open-loop 3] [--out DIR] [--orchestrator]

1. Kernels: the twin's applied force is bit-identical to body_exudyn.kernels.joint_forces; its
   mass matrix (CRBA) against TreeData.mass_matrix (kinetic-energy polarisation); the three
   solvers against each other.
2. Open loop: 3 s of joint targets recorded from a closed-loop run of the product (trot study
   settings), replayed on a fresh product body and on the twin from the same initial state;
   max |q_twin - q_product| over time, and the first step at which a contact flag differs.
3. Closed loop: the 30 s trot of studies/trot.toml (PhaseResetCPG FMU, Gauss-Seidel: the body
   steps with the targets of t_n, then the contacts of t_{n+1} go to the CPG, which steps), once
   with the product body and once with the twin; Delta_13 = phase_1 - phase_3 (wrapped to
   [0, 2 pi)) at each landing of limb 3 (the FMU's landings_3 counter goes up), compared landing
   by landing. With --orchestrator the product run is also done by quadruped.runs.run_study (the
   product's own master) and its limb-3 landing times are compared with this script's loop.

Writes DIR/verify.json (all numbers) and DIR/*.npz (the series), DIR defaults to
research/compiled_twin/results.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import twin  # noqa: E402
from body_exudyn import BodyUnit  # noqa: E402
from body_exudyn import kernels as K  # noqa: E402
from body_exudyn.model import NQ  # noqa: E402
from cosim.fmu_unit import FmuUnit  # noqa: E402

TWO_PI = 2 * math.pi
LIMBS = (1, 2, 3, 4)
TARGETS = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]
CONTACTS = [f"contact_{i}" for i in LIMBS]
PHASES = [f"phase_{i}" for i in LIMBS]
COUNTERS = [f"landings_{i}" for i in LIMBS]
STUDY = ROOT / "studies" / "trot.toml"


def study_setup(path: Path = STUDY):
    """Body and controller parameters, FMU path and step size of the study's (single) run."""
    from quadruped.study import load_study
    r = load_study(path).runs()[0]
    units = {u.name: u for u in r.units}
    return {"h": r.step_size_s, "steps": r.steps, "body": dict(units["body"].parameters),
            "controller": dict(units["controller"].parameters), "fmu": units["controller"].fmu,
            "scheme": r.scheme, "order": list(r.order)}


def git_state() -> dict:
    def run(*a):
        try:
            return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True, timeout=30).stdout.rstrip("\n")
        except Exception:  # pragma: no cover
            return ""
    dirty = [ln[3:] for ln in run("status", "--porcelain").splitlines() if not ln[3:].startswith("research/compiled_twin")]
    return {"commit": run("rev-parse", "HEAD").strip(), "dirty_files_outside_this_folder": dirty}


# ---------------------------------------------------------------------------------------------
# 1. kernels
# ---------------------------------------------------------------------------------------------
def check_kernels(seed: int = 0) -> dict:
    u = BodyUnit("body")
    u.initialize(1e-4)
    td, S0 = u.td, u.S.copy()
    rng = np.random.default_rng(seed)
    W1, W2 = np.zeros(K.W_LEN), np.zeros(K.W_LEN)
    out1, out2 = np.zeros(NQ), np.zeros(NQ)
    q_st, _ = u.coordinates()
    n_identical, n_cases, max_force_diff = 0, 0, 0.0
    m_rel = 0.0
    for case in range(200):
        q = q_st + 0.05 * rng.standard_normal(NQ)
        q[0] += rng.uniform(-5, 5)                       # far from the world origin too
        qt = 0.5 * rng.standard_normal(NQ)
        S1 = S0.copy()
        S1[K.S_QREF + 7:K.S_QREF + 15] += 0.1 * rng.standard_normal(8)
        if case % 2:                                     # some anchors set
            S1[K.S_ASET:K.S_ASET + 4] = rng.integers(0, 2, 4)
            S1[K.S_ANCHOR:K.S_ANCHOR + 12] = rng.standard_normal(12) * 0.01
        S2 = S1.copy()
        K.joint_forces(q, qt, td.I, td.G, S1, W1, out1)
        Rs, os_, axes, pos, vel, lam, J = K.work_views(W2)
        twin.applied_forces(q, qt, td.I, td.G, S2, Rs, os_, axes, pos, vel, lam, J, out2)
        n_cases += 1
        same = np.array_equal(out1, out2) and np.array_equal(S1, S2)
        n_identical += int(same)
        max_force_diff = max(max_force_diff, float(np.abs(out1 - out2).max()))
        if case < 40:
            M_ref = td.mass_matrix(q)
            M_tw = twin.mass_matrix(td, S0, q)
            m_rel = max(m_rel, float(np.abs(M_tw - M_ref).max() / np.abs(M_ref).max()))
    # end_of_step_v (the twin's copy taking views) against kernels.end_of_step
    n_eos = 0
    for case in range(200):
        q = q_st + 0.01 * rng.standard_normal(NQ)
        qt = 0.5 * rng.standard_normal(NQ)
        S1 = S0.copy()
        S1[K.S_ASET:K.S_ASET + 4] = rng.integers(0, 2, 4)
        S1[K.S_ANCHOR:K.S_ANCHOR + 12] = rng.standard_normal(12) * 0.01
        S2 = S1.copy()
        Y1, Y2 = np.zeros(K.Y_LEN), np.zeros(K.Y_LEN)
        C1, C2 = np.zeros(4, np.int32), np.zeros(4, np.int32)
        s1 = K.end_of_step(q, qt, td.I, td.G, S1, np.zeros(K.W_LEN), Y1, C1)
        s2 = twin.end_of_step_v(q, qt, td.I, td.G, S2, *K.work_views(np.zeros(K.W_LEN)), Y2, C2)
        n_eos += int(s1 == s2 and np.array_equal(Y1, Y2) and np.array_equal(C1, C2) and np.array_equal(S1, S2))
    # solvers: qdd by the three solvers, against numpy's dense solve of the twin's own M and rhs
    q = q_st + 0.05 * rng.standard_normal(NQ)
    qt = 0.5 * rng.standard_normal(NQ)
    acc = {name: twin.acceleration(td, S0.copy(), q, qt, s) for name, s in twin.SOLVERS.items()}
    base = acc["ltl-unrolled"]
    solver_diff = {name: float(np.abs(a - base).max()) for name, a in acc.items()}
    acc_sp = twin.acceleration(td, S0.copy(), q, qt, 0, 1)
    return {"applied_force_bit_identical": f"{n_identical}/{n_cases}",
            "end_of_step_bit_identical": f"{n_eos}/200",
            "qdd_spatial_contact_vs_kernel_max_abs_diff": float(np.abs(acc_sp - base).max()), "applied_force_max_abs_diff": max_force_diff,
            "mass_matrix_max_rel_diff_vs_energy_polarisation": m_rel,
            "qdd_max_abs_diff_between_solvers": solver_diff, "qdd_max_abs": float(np.abs(base).max())}


# ---------------------------------------------------------------------------------------------
# closed loop driver (both bodies): Gauss-Seidel, body first, as cosim.master does
# ---------------------------------------------------------------------------------------------
def closed_loop(body, setup: dict, steps: int, record_targets: bool = False, every: int = 10,
                perturb: tuple | None = None) -> dict:
    """Drive ``body`` (initialised) with a fresh PhaseResetCPG FMU for ``steps`` steps.

    Per macro step n -> n+1: body setter (targets of t_n), body.step, contacts of t_{n+1} into the
    CPG, CPG step, CPG outputs (targets, phases, landing counters) of t_{n+1}.
    ``perturb`` = (step, k, dq): add dq to coordinate k of a TwinBodyUnit's state before that step."""
    ctrl = FmuUnit(setup["fmu"], name="controller")
    ctrl.set_parameters(setup["controller"])
    ctrl.initialize(setup["h"])
    set_ref, ref = body.make_setter(TARGETS)
    get_c, cbuf = body.make_getter(CONTACTS)
    set_c, cin = ctrl.make_setter(CONTACTS)
    get_ref, tout = ctrl.make_getter(TARGETS)
    get_ph, ph = ctrl.make_getter(PHASES)
    get_cnt, cnt = ctrl.make_getter(COUNTERS)
    get_q = body.make_getter(["x_1", "x_2", "x_3", "euler_3", "euler_1", "euler_2", "theta_w"]
                             + [f"theta_{i}_{j}" for i in LIMBS for j in (1, 2)])
    # initial outputs (t = 0): body contacts -> CPG inputs, CPG targets -> body inputs
    get_c()
    cin[:] = cbuf
    get_ref()
    get_ph()
    get_cnt()
    prev = cnt.copy()
    get_tz, tz = body.make_getter([f"tip_{i}_z" for i in LIMBS])
    zs = np.empty((steps, 4))            # end-of-step tip heights and contact flags, every step
    cs = np.empty((steps, 4), dtype=np.int8)
    land = {i: [] for i in LIMBS}       # (step, phases after the step)
    targets = np.empty((steps, 8)) if record_targets else None
    qs = np.empty((steps // every + 1, NQ))
    get_q[0]()
    qs[0] = get_q[1]
    status = "completed"
    t0 = time.perf_counter()
    step_b, step_c = body.step, ctrl.step
    try:
        for n in range(steps):
            if perturb is not None and n == perturb[0]:
                body.X[perturb[1]] += perturb[2]
            ref[:] = tout
            if record_targets:
                targets[n] = tout
            set_ref()
            step_b()
            get_c()
            get_tz()
            zs[n] = tz
            cs[n] = cbuf
            cin[:] = cbuf
            set_c()
            step_c()
            get_ref()
            get_cnt()
            if (cnt != prev).any():
                get_ph()
                for k in range(4):
                    if cnt[k] != prev[k]:
                        land[k + 1].append((n + 1, ph.copy()))
                prev[:] = cnt
            if (n + 1) % every == 0:
                get_q[0]()
                qs[(n + 1) // every] = get_q[1]
    except Exception as e:  # a fall or a solver failure ends the run; report it
        status = f"{type(e).__name__}: {e}"
        steps = n
    wall = time.perf_counter() - t0
    ctrl.terminate()
    return {"status": status, "steps": steps, "wall_s": wall, "landings": land, "targets": targets,
            "tip_z": zs[:steps], "contacts": cs[:steps],
            "q": qs[: steps // every + 1], "every": every}


def delta13_at_landings_3(res: dict, h: float):
    rows = res["landings"][3]
    t = np.array([n * h for n, _ in rows])
    d13 = np.array([np.mod(p[0] - p[2], TWO_PI) for _, p in rows])
    return t, d13


def wrapped_diff(a, b):
    """a - b wrapped to (-pi, pi]."""
    return np.mod(np.asarray(a) - np.asarray(b) + math.pi, TWO_PI) - math.pi


# ---------------------------------------------------------------------------------------------
# 2. open loop
# ---------------------------------------------------------------------------------------------
def open_loop(setup: dict, targets: np.ndarray, q_rec: np.ndarray | None = None, every: int = 10) -> dict:
    """Replay ``targets`` (row n = targets for step n -> n+1) on a fresh product body and the twin."""
    bodies = {"product": BodyUnit("body", **setup["body"]), "twin": twin.TwinBodyUnit("body", **setup["body"])}
    setters = {}
    for k, b in bodies.items():
        b.initialize(setup["h"])
        setters[k] = b.make_setter(TARGETS)
    steps = targets.shape[0]
    dq = np.empty(steps)
    dqt = np.empty(steps)
    contact_mismatch = []
    first_contact_mismatch = None
    qp_all = np.empty((steps, NQ))
    for n in range(steps):
        for k, b in bodies.items():
            s, buf = setters[k]
            buf[:] = targets[n]
            s()
            b.step()
        qp, qtp = bodies["product"].coordinates()
        qw, qtw = bodies["twin"].coordinates()
        qp_all[n] = qp
        dq[n] = np.abs(qw - qp).max()
        dqt[n] = np.abs(qtw - qtp).max()
        if not np.array_equal(bodies["product"].C, bodies["twin"].C):
            contact_mismatch.append(n + 1)
            if first_contact_mismatch is None:
                first_contact_mismatch = n + 1
    h = setup["h"]
    replay = None
    if q_rec is not None:   # the product's replay vs the closed-loop product run it was recorded from
        m = min(len(q_rec) - 1, steps // every)
        replay = float(np.abs(qp_all[every - 1:m * every:every] - q_rec[1:m + 1]).max()) if m else None
    marks = [int(round(t / h)) for t in (1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0, 3.0) if int(round(t / h)) <= steps]
    return {"steps": steps, "max_abs_dq": float(dq.max()), "max_abs_dqt": float(dqt.max()),
            "max_abs_dq_by_time": {f"{m * h:g} s": float(dq[:m].max()) for m in marks},
            "argmax_dq_t_s": float((int(np.argmax(dq)) + 1) * h),
            "contact_flag_mismatch_steps": len(contact_mismatch),
            "product_replay_vs_recorded_closed_loop_max_abs_dq": replay,
            "first_contact_flag_mismatch_t_s": None if first_contact_mismatch is None else first_contact_mismatch * h,
            "_dq": dq, "_dqt": dqt}


# ---------------------------------------------------------------------------------------------
# 3. closed loop comparison
# ---------------------------------------------------------------------------------------------
def compare_landings(rp: dict, rt: dict, h: float) -> dict:
    tp, dp = delta13_at_landings_3(rp, h)
    tt, dt = delta13_at_landings_3(rt, h)
    n = min(len(tp), len(tt))
    dd = wrapped_diff(dt[:n], dp[:n])
    dtl = tt[:n] - tp[:n]
    # first landing (of any limb) at which the two runs differ in step
    first_any = None
    for i in LIMBS:
        a = [s for s, _ in rp["landings"][i]]
        b = [s for s, _ in rt["landings"][i]]
        for k in range(min(len(a), len(b))):
            if a[k] != b[k]:
                t = min(a[k], b[k]) * h
                first_any = t if first_any is None else min(first_any, t)
                break
    out = {"landings_3": {"product": len(tp), "twin": len(tt)},
           "max_abs_delta13_deviation_rad": float(np.abs(dd).max()) if n else None,
           "mean_abs_delta13_deviation_rad": float(np.abs(dd).mean()) if n else None,
           "max_abs_landing_time_diff_s": float(np.abs(dtl).max()) if n else None,
           "landings_3_same_step": int(np.sum(dtl == 0)) if n else 0,
           "landing_time_diff_steps_histogram": {str(int(k)): int(v) for k, v in
                                                 zip(*np.unique(np.round(dtl / h).astype(int), return_counts=True))} if n else {},
           "first_landing_step_difference_any_limb_t_s": first_any,
           "delta13_final_product": float(dp[-1]) if len(dp) else None,
           "delta13_final_twin": float(dt[-1]) if len(dt) else None,
           "delta13_mean_last_10_product": float(np.mean(dp[-10:])) if len(dp) else None,
           "delta13_mean_last_10_twin": float(np.mean(dt[-10:])) if len(dt) else None}
    # largest deviation in each window: is it growing, or bounded?
    win = {}
    for lo, hi in ((0, 5), (5, 10), (10, 20), (20, 30)):
        sel = (tp[:n] >= lo) & (tp[:n] < hi)
        if sel.any():
            win[f"{lo}-{hi} s"] = {"max_abs_dDelta13": float(np.abs(dd[sel]).max()),
                                   "max_abs_dt_landing_s": float(np.abs(dtl[sel]).max())}
    out["by_window"] = win
    return out, {"t_product": tp, "d13_product": dp, "t_twin": tt, "d13_twin": dt}


COORD = ["x_1", "x_2", "x_3", "euler_3", "euler_1", "euler_2", "theta_w"] + \
    [f"theta_{i}_{j}" for i in LIMBS for j in (1, 2)]


def growth(qa: np.ndarray, qb: np.ndarray, every: int, h: float) -> dict:
    """How |q_a - q_b| grows: first time above each decade, and the coordinate that differs most."""
    n = min(len(qa), len(qb))
    d = np.abs(qa[:n] - qb[:n])
    m = d.max(axis=1)
    t = np.arange(n) * every * h
    first = {}
    for e in range(-15, -1):
        k = np.nonzero(m > 10.0 ** e)[0]
        first[f"1e{e}"] = float(t[k[0]]) if len(k) else None
    out = {"first_time_above_s": first}
    for T in (5.0, 10.0, 20.0):
        sel = t <= T
        if sel.any():
            j = int(np.argmax(d[sel].max(axis=0)))
            out[f"max_abs_dq_until_{T:g}s"] = {"value": float(m[sel].max()), "coordinate": COORD[j]}
    return out


def first_divergence(rp: dict, rt: dict, h: float) -> dict:
    """The first step at which a contact flag differs between the two runs, and the tip heights there."""
    n = min(len(rp["contacts"]), len(rt["contacts"]))
    diff = np.nonzero((rp["contacts"][:n] != rt["contacts"][:n]).any(axis=1))[0]
    if not len(diff):
        return {"first_contact_flag_difference_t_s": None}
    k = int(diff[0])
    limbs = [i + 1 for i in range(4) if rp["contacts"][k, i] != rt["contacts"][k, i]]
    dz = np.abs(rp["tip_z"][:k] - rt["tip_z"][:k]).max() if k else 0.0
    return {"first_contact_flag_difference_t_s": (k + 1) * h, "limbs": limbs,
            "tip_z_product_m": [float(rp["tip_z"][k, i - 1]) for i in limbs],
            "tip_z_twin_m": [float(rt["tip_z"][k, i - 1]) for i in limbs],
            "contact_product": [int(rp["contacts"][k, i - 1]) for i in limbs],
            "max_abs_tip_z_diff_before_m": float(dz),
            "steps_with_some_flag_different": int(len(diff))}


def orchestrator_check(setup: dict, rp: dict, duration: float) -> dict:
    """The product run by the product's own orchestrator (quadruped.runs.run_study on the study file
    with this duration): are its limb-3 landings (step, Delta_13) those of this script's loop?"""
    import tempfile

    from quadruped.runs import run_study
    from quadruped.study import load_study
    text = STUDY.read_text().replace("duration_s = 30.0", f"duration_s = {duration}")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "trot.toml"
        p.write_text(text.replace('fmu = "builtin:PhaseResetCPG"', f'fmu = "{setup["fmu"]}"'))
        t0 = time.perf_counter()
        store = run_study(load_study(p), Path(d) / "out", progress=False)
        wall = time.perf_counter() - t0
        ev = store.read("events")
    ev = ev[ev["limb"] == 3].sort_values("step")
    s_orch = ev["step"].to_numpy(int)
    d_orch = ev["delta_13"].to_numpy(float)
    s_loop = np.array([n for n, _ in rp["landings"][3]])
    d_loop = np.array([np.mod(ph[0] - ph[2], TWO_PI) for _, ph in rp["landings"][3]])
    n = min(len(s_orch), len(s_loop))
    return {"wall_s": wall, "landings_3_orchestrator": int(len(s_orch)), "landings_3_loop": int(len(s_loop)),
            "same_steps": bool(n and np.array_equal(s_orch[:n], s_loop[:n])),
            "max_abs_delta13_diff_rad": float(np.abs(d_orch[:n] - d_loop[:n]).max()) if n else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=None, help="closed-loop seconds (default: the study's 30 s)")
    ap.add_argument("--open-loop", type=float, default=3.0, help="open-loop seconds of recorded targets")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--orchestrator", action="store_true", help="also run the product by quadruped.runs.run_study")
    ap.add_argument("--solver", type=int, default=0, help="twin solver (twin.SOLVERS)")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    setup = study_setup()
    h = setup["h"]
    steps = setup["steps"] if a.duration is None else int(round(a.duration / h))
    report = {"setup": {k: v for k, v in setup.items()}, "git": git_state(), "closed_loop_steps": steps}
    print(f"study {STUDY.name}: h = {h}, body {setup['body']}, controller {setup['controller']}")

    print("1. kernels ...", flush=True)
    report["kernels"] = check_kernels()
    print(json.dumps(report["kernels"], indent=1))

    print(f"3a. closed loop, product body, {steps * h:g} s ...", flush=True)
    bp = BodyUnit("body", **setup["body"])
    bp.initialize(h)
    rp = closed_loop(bp, setup, steps, record_targets=True)
    print(f"   {rp['status']}, {rp['wall_s']:.1f} s wall, {len(rp['landings'][3])} landings of limb 3")
    print("3b. closed loop, twin body ...", flush=True)
    bt = twin.TwinBodyUnit("body", solver=a.solver, **setup["body"])
    bt.initialize(h)
    rt = closed_loop(bt, setup, steps)
    print(f"   {rt['status']}, {rt['wall_s']:.1f} s wall, {len(rt['landings'][3])} landings of limb 3")
    print("3b'. closed loop, twin body, spatial contact ...", flush=True)
    bs = twin.TwinBodyUnit("body", solver=a.solver, contact="spatial", **setup["body"])
    bs.initialize(h)
    rs = closed_loop(bs, setup, steps)
    print(f"   {rs['status']}, {rs['wall_s']:.1f} s wall, {len(rs['landings'][3])} landings of limb 3")
    cmp_s, _ = compare_landings(rp, rs, h)
    cmp_s["first_divergence"] = first_divergence(rp, rs, h)
    cmp, series = compare_landings(rp, rt, h)
    cmp["first_divergence"] = first_divergence(rp, rt, h)
    report["closed_loop"] = {"product": {"status": rp["status"], "wall_s": rp["wall_s"]},
                             "twin": {"status": rt["status"], "wall_s": rt["wall_s"]}, **cmp}
    report["closed_loop"]["growth"] = growth(rp["q"], rt["q"], rp["every"], h)
    n_min = min(len(rp["q"]), len(rt["q"]))
    dq_cl = np.abs(rp["q"][:n_min] - rt["q"][:n_min]).max(axis=1)
    report["closed_loop"]["max_abs_dq"] = float(dq_cl.max())
    report["closed_loop"]["dx1_final_m"] = float(rt["q"][n_min - 1, 0] - rp["q"][n_min - 1, 0])
    report["closed_loop"]["x1_final_product_m"] = float(rp["q"][n_min - 1, 0])
    print(json.dumps({k: v for k, v in report["closed_loop"].items()}, indent=1))
    print("3d. closed loop, twin vs twin with x_3 += 1e-15 m at t = 1 s ...", flush=True)
    bq = twin.TwinBodyUnit("body", solver=a.solver, **setup["body"])
    bq.initialize(h)
    rq = closed_loop(bq, setup, steps, perturb=(int(round(1.0 / h)), 2, 1e-15))
    print(f"   {rq['status']}, {rq['wall_s']:.1f} s wall, {len(rq['landings'][3])} landings of limb 3")
    cmp_q, _ = compare_landings(rt, rq, h)
    cmp_q["first_divergence"] = first_divergence(rt, rq, h)
    report["closed_loop_twin_perturbed"] = {
        "what": "twin vs the same twin with x_3 += 1e-15 m at t = 1 s: the closed loop's own sensitivity",
        "perturbed": {"status": rq["status"], "wall_s": rq["wall_s"]}, **cmp_q,
        "growth": growth(rt["q"], rq["q"], rt["every"], h)}
    print("perturbed twin:", json.dumps({k: cmp_q[k] for k in ("max_abs_delta13_deviation_rad",
                                                                "max_abs_landing_time_diff_s",
                                                                "first_landing_step_difference_any_limb_t_s")}))
    n_min_s = min(len(rp["q"]), len(rs["q"]))
    report["closed_loop_spatial_contact"] = {"twin": {"status": rs["status"], "wall_s": rs["wall_s"]}, **cmp_s,
                                             "growth": growth(rp["q"], rs["q"], rp["every"], h),
                                             "max_abs_dq": float(np.abs(rp["q"][:n_min_s] - rs["q"][:n_min_s]).max())}
    print("spatial contact:", json.dumps({k: cmp_s[k] for k in ("max_abs_delta13_deviation_rad",
                                                                 "max_abs_landing_time_diff_s",
                                                                 "first_landing_step_difference_any_limb_t_s")}))

    n_ol = min(int(round(a.open_loop / h)), rp["steps"])
    print(f"2. open loop, {n_ol * h:g} s of recorded targets ...", flush=True)
    ol = open_loop(setup, rp["targets"][:n_ol], rp["q"], rp["every"])
    # the product's replay must reproduce the closed-loop product run (determinism of the recording)
    report["open_loop"] = {k: v for k, v in ol.items() if not k.startswith("_")}
    print(json.dumps(report["open_loop"], indent=1))

    if a.orchestrator:
        print("3c. product by quadruped.runs.run_study ...", flush=True)
        report["orchestrator_check"] = orchestrator_check(setup, rp, steps * h)
        print(json.dumps(report["orchestrator_check"], indent=1))

    np.savez_compressed(a.out / "verify_series.npz", open_loop_dq=ol["_dq"], open_loop_dqt=ol["_dqt"],
                        closed_loop_dq=dq_cl, closed_loop_every=rp["every"],
                        open_loop_targets=rp["targets"][:n_ol], **series)
    (a.out / "verify.json").write_text(json.dumps(report, indent=1, default=str))
    print(f"wrote {a.out / 'verify.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
