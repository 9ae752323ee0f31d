"""Cost of one body step: the compiled twin against the product body (Exudyn) and Exudyn's bare tree.

    python research/compiled_twin/bench.py [--steps 20000] [--repeat 3]      # wall clock
    python research/compiled_twin/bench.py --callgrind [--cg-steps 2000]     # instructions (valgrind)

Cases, all in one process, best of --repeat, interleaved (every repeat runs every case once):

* ``twin unit.step()``: TwinBodyUnit.step() (the twin's compiled step through its entry point,
  behind the same Unit.step() as the product), standing on 4 feet, contact "kernel" (the
  product's force function semantics, J^T lambda);
* ``twin unit.step(), spatial contact``: the same with contact "spatial" (the contact law as
  spatial forces in the RNEA, no Jacobians);
* ``twin compiled loop``: the twin's steps inside one compiled call (run_targets: no Python
  per step) = the compute alone;
* ``twin step() via dispatcher``: twin.step called with arrays through numba's dispatcher (the
  plain way to call it; the difference to the unit is the dispatch of 13 arguments);
* ``product BodyUnit.step()``: body_exudyn.BodyUnit standing on 4 feet (bench/bench_body.py's
  "standing, 4 contacts");
* ``Exudyn tree alone``: the product's Exudyn tree and RK44 solver with no force user function
  (bench/bench_body.py bench_tree_alone: no PD, no contact, in the air, gravity 0);
* ``trot replay``: 3 s of joint targets recorded from the closed-loop trot (verify.py's setting,
  if results/verify_series.npz has none, a 3 s closed loop records them) replayed open loop on the
  twin and on the product: contacts come and go as in walking.

--callgrind runs this script under ``valgrind --tool=callgrind`` and counts instructions in each
case's window only (CALLGRIND_ZERO_STATS / DUMP_STATS through a 10-line C helper compiled on the
fly), main thread only: independent of the machine's load. The first run under valgrind recompiles the numba
kernels for valgrind's CPU (numba's cache is per CPU): expect ~20 min; later runs use that cache.
Writes results/bench.json or results/bench_callgrind.json.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

H = 1e-4
LIMBS = (1, 2, 3, 4)
TARGETS = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]

_CG_SRC = r"""
#include <valgrind/callgrind.h>
void cg_zero(void) { CALLGRIND_ZERO_STATS; }
void cg_dump(const char *label) { CALLGRIND_DUMP_STATS_AT(label); }
"""


class _NoCG:
    def zero(self):
        pass

    def dump(self, label):
        pass


class _CG:
    """The callgrind client requests (no-ops when not under valgrind)."""

    def __init__(self, tmp: Path):
        c = tmp / "cg.c"
        so = tmp / "libcg.so"
        c.write_text(_CG_SRC)
        subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", str(so), str(c)], check=True)
        self.lib = ctypes.CDLL(str(so))
        self.lib.cg_dump.argtypes = [ctypes.c_char_p]

    def zero(self):
        self.lib.cg_zero()

    def dump(self, label):
        self.lib.cg_dump(label.encode())


# ---- the cases: each returns a function (n) -> seconds for n steps ----------------------------
def _standing(cls, **kw):
    u = cls("body", **kw)
    u.initialize(H)
    for _ in range(2000):           # settle and warm up, as bench/bench_body.py
        u.step()
    assert all(u.get(f"contact_{i}") for i in LIMBS), "not standing on 4 feet"
    return u


def case_unit_step(cls, **kw):
    u = _standing(cls, **kw)

    def run(n):
        step = u.step
        t = time.perf_counter()
        for _ in range(n):
            step()
        return time.perf_counter() - t
    return run


def case_twin_loop(**kw):
    import twin
    u = _standing(twin.TwinBodyUnit, **kw)
    cache = {}

    def run(n):
        if n not in cache:
            cache[n] = np.tile(u.S[twin.K.S_QREF + 7:twin.K.S_QREF + 15], (n, 1))
        tg = cache[n]
        t = time.perf_counter()
        done, st = u.run_targets(tg)
        dt = time.perf_counter() - t
        assert st == 0 and done == n
        return dt
    return run


def case_twin_dispatcher():
    import twin
    u = _standing(twin.TwinBodyUnit)
    td = u.td
    args = (H, np.ascontiguousarray(td.I), np.ascontiguousarray(td.G), u.S, u.W, twin.model_array(td),
            np.zeros(twin.TW_LEN), u.Y, u.C, 0, 0)
    X = u.X
    state = {"n": u.n}

    def run(n):
        st = twin.step
        k0 = state["n"]
        t = time.perf_counter()
        for k in range(k0 + 1, k0 + n + 1):
            st(X, k, *args)
        dt = time.perf_counter() - t
        state["n"] = k0 + n
        return dt
    return run


def case_tree_alone():
    """bench/bench_body.py bench_tree_alone: the same Exudyn tree and solver, no force user function."""
    from body_exudyn import BodyUnit
    u = _standing_air(BodyUnit)
    m = u.model
    m.mbs.SetObjectParameter(m.oTree, "forceUserFunction", 0)
    m.mbs.Assemble()
    m.solver.InitializeSolver(m.mbs, m.ss)
    state = {"n": u.n}

    def run(n):
        k0 = state["n"]
        step = m.step
        t = time.perf_counter()
        for k in range(k0 + 1, k0 + n + 1):
            step(k)
        dt = time.perf_counter() - t
        state["n"] = k0 + n
        return dt
    return run


def _standing_air(cls):
    u = cls("body", contact_on=0.0, gravity=0.0, hip_height0=0.5)
    u.initialize(H)
    for _ in range(2000):
        u.step()
    return u


def recorded_targets(steps: int) -> np.ndarray:
    """Joint targets of the closed-loop trot (product body + PhaseResetCPG, studies/trot.toml)."""
    import verify
    from body_exudyn import BodyUnit
    setup = verify.study_setup()
    b = BodyUnit("body", **setup["body"])
    b.initialize(setup["h"])
    return verify.closed_loop(b, setup, steps, record_targets=True)["targets"]


def case_replay(cls, targets, **kw):
    import verify
    setup = verify.study_setup()
    state = {}

    def fresh():
        u = cls("body", **{**setup["body"], **kw})
        u.initialize(H)
        s, buf = u.make_setter(TARGETS)
        state.update(u=u, s=s, buf=buf, k=0)

    fresh()

    def run(n):
        if state["k"] + n > len(targets):
            fresh()
        u, s, buf, k0 = state["u"], state["s"], state["buf"], state["k"]
        step = u.step
        t = time.perf_counter()
        for k in range(k0, k0 + n):
            buf[:] = targets[k]
            s()
            step()
        dt = time.perf_counter() - t
        state["k"] = k0 + n
        return dt
    return run


def build_cases(replay_steps: int):
    import twin
    from body_exudyn import BodyUnit
    cases = {
        "twin unit.step()": case_unit_step(twin.TwinBodyUnit),
        "twin unit.step(), spatial contact": case_unit_step(twin.TwinBodyUnit, contact="spatial"),
        "twin compiled loop": case_twin_loop(),
        "twin compiled loop, spatial contact": case_twin_loop(contact="spatial"),
        "twin step() via dispatcher": case_twin_dispatcher(),
        "product BodyUnit.step()": case_unit_step(BodyUnit),
        "Exudyn tree alone": case_tree_alone(),
    }
    series = HERE / "results" / "verify_series.npz"
    targets = None
    if series.is_file():
        with np.load(series) as z:
            if "open_loop_targets" in z and len(z["open_loop_targets"]) >= replay_steps:
                targets = z["open_loop_targets"][:replay_steps]
    if targets is None:
        targets = recorded_targets(replay_steps)
    cases["trot replay: twin"] = case_replay(twin.TwinBodyUnit, targets)
    cases["trot replay: product"] = case_replay(BodyUnit, targets)
    return cases


def git_state() -> dict:
    import verify
    return verify.git_state()


def wall(a) -> dict:
    cases = build_cases(a.replay_steps)
    res = {k: [] for k in cases}
    for run in cases.values():
        run(100)                          # warm: compiled paths (the dispatcher compiles on first call)
    for _ in range(a.repeat):
        for k, run in cases.items():
            n = min(a.steps, a.replay_steps) if k.startswith("trot replay") else a.steps
            res[k].append(run(n) / n * 1e6)
    best = {k: min(v) for k, v in res.items()}
    try:
        load = os.getloadavg()
    except OSError:  # pragma: no cover
        load = None
    return {"unit": "us/step (wall, best of repeats)", "best": best, "all": res, "loadavg": load,
            "steps": a.steps, "repeat": a.repeat, "cpus": os.cpu_count()}


def inside_callgrind(a) -> None:
    """Runs under valgrind: each case's window alone is counted (zero, run, dump)."""
    with tempfile.TemporaryDirectory() as d:
        cg = _CG(Path(d))
        cases = build_cases(a.replay_steps)
        for k, run in cases.items():
            run(50)                      # warm: compiled paths, caches
            cg.zero()
            run(a.cg_steps)
            cg.dump(k)


def callgrind(a) -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "callgrind.out"
        # --separate-threads: other threads (numpy's OpenBLAS pool, ...) run while a window is open
        # and would be counted in it; only the main thread's counts (files *-01) are read
        cmd = ["valgrind", "--tool=callgrind", "--separate-threads=yes", f"--callgrind-out-file={out}",
               sys.executable, __file__,
               "--inside-callgrind", "--cg-steps", str(a.cg_steps), "--replay-steps", str(a.replay_steps)]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"valgrind failed ({p.returncode}):\n{p.stderr[-3000:]}")
        ir = {}
        for f in sorted(Path(d).glob("callgrind.out*-01")):
            label, total = None, None
            for line in f.read_text(errors="replace").splitlines():
                if line.startswith("desc: Trigger: Client Request: "):
                    label = line.split("Client Request: ", 1)[1].strip()
                elif line.startswith("summary:"):
                    total = int(line.split()[1])
            if label is not None and total is not None:
                ir[label] = total / a.cg_steps
        return {"unit": "instructions/step (callgrind Ir)", "best": ir, "cg_steps": a.cg_steps,
                "valgrind_wall_s": time.perf_counter() - t0}


def table(res: dict, fmt: str) -> str:
    best = res["best"]
    tree = best.get("Exudyn tree alone")
    prod = best.get("product BodyUnit.step()")
    lines = [f"{'case':38s} {res['unit'].split(' ')[0]:>12s} {'/ tree alone':>13s} {'/ product':>10s}"]
    for k, v in best.items():
        lines.append(f"{k:38s} {fmt.format(v):>12s} {v / tree if tree else float('nan'):13.3f} "
                     f"{v / prod if prod else float('nan'):10.3f}")
    rt, rp = best.get("trot replay: twin"), best.get("trot replay: product")
    if rt and rp:
        lines.append(f"trot replay twin / product: {rt / rp:.3f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--replay-steps", type=int, default=30000)
    ap.add_argument("--callgrind", action="store_true", help="count instructions under valgrind")
    ap.add_argument("--cg-steps", type=int, default=2000)
    ap.add_argument("--inside-callgrind", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=HERE / "results")
    a = ap.parse_args(argv)
    if a.inside_callgrind:
        inside_callgrind(a)
        return 0
    a.out.mkdir(parents=True, exist_ok=True)
    if a.callgrind:
        res = callgrind(a)
        name, fmt = "bench_callgrind.json", "{:.0f}"
    else:
        res = wall(a)
        name, fmt = "bench.json", "{:.2f}"
    res["git"] = git_state()
    res["exudyn_module"] = os.environ.get("EXUDYN_MODULE", "")
    print(table(res, fmt))
    (a.out / name).write_text(json.dumps(res, indent=1))
    print(f"wrote {a.out / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
