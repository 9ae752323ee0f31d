"""The C CPG FMU: its build time and its step cost through cosim's FmuUnit, in one run.

Reports seconds for `build_fmu` (what `cosim fmu build` does) and µs per macro step of the CPG alone
(set 4 contacts, fmi2DoStep, get 8 targets: the exchange of a real run), beside the cost of one
raw ctypes call into the same library (fmi2GetVersion) measured in the same process.
Usage: python bench/bench_cpg.py [--steps N] [--repeat R]
"""
from __future__ import annotations

import argparse
import ctypes
import tempfile
import time

from controllers.build import build_fmu
from cosim.fmu_unit import FmuUnit

TARGETS = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
CONTACTS = [f"contact_{i}" for i in range(1, 5)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=200000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    builds, steps, calls = [], [], []
    for _ in range(a.repeat):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            fmu = build_fmu(d)
            builds.append(time.perf_counter() - t0)
            u = FmuUnit(fmu)
            u.initialize(1e-4)
            sc, c = u.make_setter(CONTACTS)
            gt, _ = u.make_getter(TARGETS)
            step = u.step
            t0 = time.perf_counter()
            for k in range(a.steps):
                c[0] = (k // 2000) % 2
                sc()
                step()
                gt()
            steps.append((time.perf_counter() - t0) / a.steps * 1e6)
            ver = ctypes.CFUNCTYPE(ctypes.c_char_p)(("fmi2GetVersion", u._fmu.dll))
            t0 = time.perf_counter()
            for _ in range(a.steps):
                ver()
            calls.append((time.perf_counter() - t0) / a.steps * 1e6)
            u.terminate()
    b, s, c = min(builds), min(steps), min(calls)
    print(f"C CPG FMU: build {b:.2f} s (best of {a.repeat}); macro step (set contacts, doStep, get targets) "
          f"{s:.2f} us = {s / c:.1f} x one raw ctypes call ({c:.3f} us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
