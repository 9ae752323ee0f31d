"""Microseconds per macro step: the body alone replaying recorded targets vs the full co-simulation.

Both cases run the same closed-loop trajectory in the same process, so the ratio
(full / body alone) measures what the controller FMU, the exchange and the
observers add. Goal: ratio <= 1.10. Usage: python bench/bench_cosim.py [seconds]
"""
from __future__ import annotations

import sys
import time

import numpy as np

from body_exudyn import BodyUnit
from cosim.fmu_unit import FmuUnit
from cosim.master import Master
from cosim.observers import TimeseriesRecorder
from quadruped.recorders import LandingRecorder
from quadruped.paths import fmus_dir
from quadruped.study import initial_phases
from cosim.system import System
from quadruped.study import quadruped_connections

TARGETS = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
CONTACTS = [f"contact_{i}" for i in range(1, 5)]


def system(fmu):
    body = BodyUnit("body")
    ctrl = FmuUnit(fmu, "controller")
    ctrl.set_parameters(initial_phases(3.1))
    return System({"body": body, "controller": ctrl}, quadruped_connections(), order=["body", "controller"])


def full(fmu, n, warm, observers_on=True):
    s = system(fmu)
    obs = [LandingRecorder()] if observers_on else []
    m = Master(s, 1e-4, "gauss-seidel", obs)
    m.initialize()
    m.run(warm)
    t0 = time.perf_counter()
    m.run(n)
    dt = time.perf_counter() - t0
    m.terminate()
    return dt / n * 1e6


def record_targets(fmu, n):
    s = system(fmu)
    rec = TimeseriesRecorder([f"controller.{t}" for t in TARGETS], 1, n)
    m = Master(s, 1e-4, "gauss-seidel", [rec])
    m.initialize()
    m.run(n)
    m.terminate()
    return rec.data[:, 1:].copy()


def body_alone(targets, n, warm):
    body = BodyUnit("body")
    body.initialize(1e-4)
    set_t, tbuf = body.make_setter(TARGETS)
    get_c, _ = body.make_getter(CONTACTS)
    for k in range(warm):
        tbuf[:] = targets[k]
        set_t(); body.step(); get_c()
    t0 = time.perf_counter()
    for k in range(warm, warm + n):
        tbuf[:] = targets[k]
        set_t(); body.step(); get_c()
    dt = time.perf_counter() - t0
    return dt / n * 1e6


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 4.0
    fmu = fmus_dir() / "PhaseResetCPG.fmu"
    warm, n = 5000, int(seconds / 1e-4)
    targets = record_targets(fmu, warm + n + 1)
    rows = []
    for rep in range(3):  # interleave to share the machine's noise
        rows.append((body_alone(targets, n, warm), full(fmu, n, warm, False), full(fmu, n, warm, True)))
    a = np.array(rows)
    best = a.min(axis=0)
    print(f"{'case':<42} {'us/step (best of 3)':>20}")
    print(f"{'body alone, replaying recorded targets':<42} {best[0]:>20.1f}")
    print(f"{'full co-simulation (no observers)':<42} {best[1]:>20.1f}")
    print(f"{'full co-simulation + landing recorder':<42} {best[2]:>20.1f}")
    print(f"ratio full/body = {best[1] / best[0]:.3f}; with recorder = {best[2] / best[0]:.3f} (goal <= 1.10)")


if __name__ == "__main__":
    main()
