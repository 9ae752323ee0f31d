"""Benchmark of the body unit (issue 3): microseconds per step, one step per call.

Rows (all measured in the same run, best of --repeat runs each, interleaved):

* ``standing, 4 contacts``: BodyUnit.step() with the quadruped standing (4 tips in contact);
* ``in the air, contact off``: BodyUnit.step() with contact_on = 0 and gravity 0 (the compiled
  force function still runs the PD of Eq. 4 and the waist of Eq. A6, no tip kinematics);
* ``tree alone``: the same Exudyn ObjectKinematicTree and solver with no force user function
  at all (no PD, no contact): Exudyn's own cost of one RK4 step;
* ``co-sim loop, 4 contacts``: setter (8 targets) + step + getters (4 contacts, all real
  outputs), the macro step an orchestrator does around the body.

Run: ``python bench/bench_body.py [--steps N] [--repeat R]``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from body_exudyn import BodyUnit  # noqa: E402

H = 1e-4
LIMBS = (1, 2, 3, 4)


def _unit(**p) -> BodyUnit:
    u = BodyUnit(**p)
    u.initialize(H)
    for _ in range(2000):      # settle / warm up (numba, caches)
        u.step()
    return u


def bench_step(u: BodyUnit, n: int) -> float:
    step = u.step
    t = time.perf_counter()
    for _ in range(n):
        step()
    return (time.perf_counter() - t) / n * 1e6


def bench_tree_alone(n: int) -> float:
    u = _unit(contact_on=0.0, gravity=0.0, hip_height0=0.5)
    m = u.model
    m.mbs.SetObjectParameter(m.oTree, "forceUserFunction", 0)
    m.mbs.Assemble()
    m.solver.InitializeSolver(m.mbs, m.ss)
    k0 = u.n
    t = time.perf_counter()
    for k in range(k0 + 1, k0 + n + 1):
        m.step(k)
    return (time.perf_counter() - t) / n * 1e6


def bench_loop(u: BodyUnit, n: int) -> float:
    names_ref = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]
    s, buf = u.make_setter(names_ref)
    buf[:] = [u.get(x) for x in names_ref]
    gc, oc = u.make_getter([f"contact_{i}" for i in LIMBS])
    outs = [v.name for v in u.variables.values() if v.causality.value == "output" and v.type.value == "Real"]
    g, out = u.make_getter(outs)
    step = u.step
    t = time.perf_counter()
    for _ in range(n):
        s()
        step()
        gc()
        g()
    return (time.perf_counter() - t) / n * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    res = {"standing, 4 contacts": [], "in the air, contact off": [], "tree alone": [],
           "co-sim loop, 4 contacts": []}
    for _ in range(a.repeat):
        u = _unit()
        assert all(u.get(f"contact_{i}") for i in LIMBS), "not standing on 4 feet"
        res["standing, 4 contacts"].append(bench_step(u, a.steps))
        assert all(u.get(f"contact_{i}") for i in LIMBS)
        res["co-sim loop, 4 contacts"].append(bench_loop(u, a.steps))
        res["in the air, contact off"].append(bench_step(_unit(contact_on=0.0, gravity=0.0, hip_height0=0.5),
                                                         a.steps))
        res["tree alone"].append(bench_tree_alone(a.steps))
    best = {k: min(v) for k, v in res.items()}
    tree = best["tree alone"]
    print(f"body unit benchmark: h = {H} s, {a.steps} steps x {a.repeat} repeats (best), "
          f"EXUDYN_MODULE={os.environ.get('EXUDYN_MODULE', '')}")
    print(f"{'case':28s} {'us/step':>9s} {'ratio to tree':>14s}")
    for k, v in best.items():
        print(f"{k:28s} {v:9.1f} {v / tree:14.2f}")
    st = best["standing, 4 contacts"]
    print(f"co-sim loop overhead over step(): {100 * (best['co-sim loop, 4 contacts'] / st - 1):.1f} %")
    print(f"goal <= 60 us/step with 4 contacts: {'met' if st <= 60 else 'NOT met'} ({st:.1f} us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
