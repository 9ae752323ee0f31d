"""Benchmark of the body units alone: microseconds per step, one step per call, against Exudyn's
bare tree, in one process.

CPU time per step. Cases (each a unit of its own, stepped in blocks; the blocks of all cases interleaved, round after
round, and each case's best block reported, so that a shared machine's load inflates the numbers
as little as possible; the load average is printed):

* ``tree alone``: the body's Exudyn ObjectKinematicTree and solver with no forces at all (no user
  function, empty control/offset/force vectors, no contact): Exudyn's own cost of one RK4 step;
* for each body — the Exudyn body with contact_mode "stage" and "step", the compiled twin
  (body_numba) with both — two cases:
  * ``standing``: 4 tips in contact, constant targets (nothing is sent to the tree);
  * ``trot replay``: open-loop trot-in-place targets that change every step (setter + step),
    tips landing and lifting: what a co-simulation asks of the body.

Run: ``python bench/bench_body.py [--block N] [--rounds R]``.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

H = 1e-4
LIMBS = (1, 2, 3, 4)
REF = [f"theta_ref_{i}_{j}" for i in LIMBS for j in (1, 2)]
BODIES = {"exudyn stage": ("body_exudyn", "stage"), "exudyn step": ("body_exudyn", "step"),
          "twin stage": ("body_numba", "stage"), "twin step": ("body_numba", "step")}


def _ik(x, z, knee, l1=0.08, l2=0.08):
    c2 = (x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    t2 = math.copysign(math.acos(max(-1.0, min(1.0, c2))), knee)
    return math.atan2(-x, -z) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2)), t2


def trot_targets(n: int) -> np.ndarray:
    """n steps of open-loop trot-in-place targets (2 cm swing, 0.4 s period), REF order."""
    knee = {1: 1.0, 2: 1.0, 3: -1.0, 4: -1.0}
    phase0 = {1: 0.0, 4: 0.0, 2: 0.5, 3: 0.5}
    out = np.empty((n, 8))
    for s in range(n):
        t = s * H
        for k, i in enumerate(LIMBS):
            ph = (t / 0.4 + phase0[i]) % 1.0
            z = -0.14 + (0.02 * math.sin(2 * math.pi * ph) if ph < 0.5 else 0.0)
            out[s, 2 * k:2 * k + 2] = _ik(0.0, z, knee[i])
    return out


def _unit(pkg: str, **p):
    import importlib
    u = importlib.import_module(pkg).BodyUnit(**p)
    u.initialize(H)
    return u


class Case:
    """A unit and how to advance it by a block of steps; ``us`` collects µs/step per block."""

    def __init__(self, name, advance):
        self.name, self.advance, self.us = name, advance, []

    def run(self, n: int) -> None:
        t = time.process_time()         # CPU time: a shared machine's preemption left out
        self.advance(n)
        self.us.append((time.process_time() - t) / n * 1e6)


def tree_alone() -> Case:
    u = _unit("body_exudyn", contact_on=0.0, gravity=0.0, hip_height0=0.5)
    m = u.model
    m.mbs.SetObjectParameter(m.oTree, "forceUserFunction", 0)
    for v in ("jointForceVector", "jointPositionOffsetVector", "jointVelocityOffsetVector", "jointPControlVector",
              "jointDControlVector"):
        m.mbs.SetObjectParameter(m.oTree, v, [])
    k = [u.n]

    def advance(n):
        k0 = k[0]
        for j in range(k0 + 1, k0 + n + 1):
            m.step(j)
        k[0] = k0 + n
    return Case("tree alone", advance)


def standing(label: str, pkg: str, mode: str) -> Case:
    u = _unit(pkg, contact_mode=mode)
    step = u.step

    def advance(n):
        for _ in range(n):
            step()
    for _ in range(2000):   # settle on 4 feet, warm up
        step()
    assert all(u.get(f"contact_{i}") for i in LIMBS), "not standing on 4 feet"
    return Case(f"{label}, standing", advance)


def replay(label: str, pkg: str, mode: str, targets: np.ndarray) -> Case:
    u = _unit(pkg, contact_mode=mode)
    set_t, buf = u.make_setter(REF)
    step = u.step
    pos = [0]
    m_targets = len(targets)

    def advance(n):
        p = pos[0]
        for _ in range(n):
            buf[:] = targets[p]
            set_t()
            step()
            p = (p + 1) % m_targets
        pos[0] = p
    return Case(f"{label}, trot replay", advance)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--block", type=int, default=2000, help="steps per block")
    ap.add_argument("--rounds", type=int, default=10, help="blocks per case (best reported)")
    a = ap.parse_args(argv)
    targets = trot_targets(4000)
    cases = [tree_alone()]
    for label, (pkg, mode) in BODIES.items():
        cases += [standing(label, pkg, mode), replay(label, pkg, mode, targets)]
    for c in cases:              # warm every path once
        c.run(a.block)
        c.us.clear()
    load0 = os.getloadavg()
    for _ in range(a.rounds):
        for c in cases:
            c.run(a.block)
    load1 = os.getloadavg()
    tree = min(cases[0].us)
    print(f"body units: h = {H} s, best of {a.rounds} interleaved blocks of {a.block} steps; "
          f"EXUDYN_MODULE={os.environ.get('EXUDYN_MODULE', '')}; load average {load0[0]:.2f} -> {load1[0]:.2f}")
    print(f"{'case':30s} {'us/step':>9s} {'/ tree alone':>13s} {'median':>9s}")
    for c in cases:
        print(f"{c.name:30s} {min(c.us):9.1f} {min(c.us) / tree:13.2f} {float(np.median(c.us)):9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
