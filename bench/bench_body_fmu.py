"""The body as an FMU against the in-process body unit, in the same run (issue 17).

Cases (one invocation; only ratios are compared):

* **step**: one body step as the master does it (set the 8 targets, step, read the 4 contacts and
  the recorded outputs), in-process ``BodyUnit`` against ``FmuUnit(QuadrupedBody.fmu)``, both
  replaying the same recorded trot targets, interleaved in blocks (so that load drifts hit both):
  CPU µs per step and the ratio.
* **run**: the quick trot study (`studies/trot.toml --quick`, 6 s) run by `cosim run --serial`,
  in-process body against the body FMU (wall and CPU per simulated step).

Usage: python bench/bench_body_fmu.py [--blocks N]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
H = 1e-4
TARGETS = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
CONTACTS = [f"contact_{i}" for i in range(1, 5)]
READ = ["x_1", "x_3", "euler_1", "euler_2", "theta_w", "hip_1_z", "hip_2_z", "hip_3_z", "hip_4_z"]


def recorded_targets(tmp: Path) -> np.ndarray:
    """The targets of a 2 s closed-loop trot, every step (from the CPG FMU driven by the body)."""
    from quadruped.runs import run_study
    from quadruped.study import load_study
    text = (ROOT / "studies" / "trot.toml").read_text()
    text = text.replace("duration_s = 30.0", "duration_s = 2.0").replace(
        "every_steps = 50", "every_steps = 1\ntimeseries = [" + ", ".join(f'"controller.{t}"' for t in TARGETS) + "]")
    p = tmp / "rec.toml"
    p.write_text(text.split("[quick.study]")[0])
    store = run_study(load_study(p), tmp / "rec", progress=False)
    ts = store.read("timeseries")
    return ts[[f"controller.{t}" for t in TARGETS]].to_numpy()


def _driver(unit):
    unit.initialize(H)
    st, buf = unit.make_setter(TARGETS)
    gc, _ = unit.make_getter(CONTACTS)
    gr, _ = unit.make_getter(READ)

    def step(row):
        buf[:] = row
        st()
        unit.step()
        gc()
        gr()
    return step


def step_bench(targets: np.ndarray, fmu: Path, blocks: int) -> dict:
    from body_exudyn.unit import BodyUnit
    from cosim.fmu_unit import FmuUnit
    a, b = _driver(BodyUnit("body")), _driver(FmuUnit(fmu, name="body"))
    n = len(targets) // blocks
    ta = tb = 0.0
    for k in range(blocks):
        rows = targets[k * n:(k + 1) * n]
        t = time.process_time()
        for r in rows:
            a(r)
        ta += time.process_time() - t
        t = time.process_time()
        for r in rows:
            b(r)
        tb += time.process_time() - t
    steps = n * blocks
    return {"in_process_us": ta / steps * 1e6, "fmu_us": tb / steps * 1e6, "ratio": tb / ta, "steps": steps}


def run_bench(fmu: Path, tmp: Path) -> dict:
    import pandas as pd
    from quadruped.cli import main as cosim_main
    text = (ROOT / "studies" / "trot.toml").read_text()
    (tmp / "a.toml").write_text(text)
    (tmp / "b.toml").write_text(text.replace('name = "trot"', 'name = "trot_fmu"').replace(
        "[body.parameters]\n", f'[body]\nfmu = "{fmu}"\n\n[body.parameters]\n'))
    out = {}
    for key in ("a", "b"):
        t = time.perf_counter()
        assert cosim_main(["run", str(tmp / f"{key}.toml"), "--quick", "--serial", "--no-progress",
                           "--out", str(tmp / f"o{key}")]) == 0
        wall = time.perf_counter() - t
        runs = pd.read_parquet(tmp / f"o{key}" / "runs.parquet")
        out[key] = {"wall_s": wall, "cpu_us_per_step": float(runs["cpu_time_s"].iloc[0] / runs["steps"].iloc[0] * 1e6)}
    return {"in_process": out["a"], "fmu": out["b"], "cpu_ratio": out["b"]["cpu_us_per_step"] / out["a"]["cpu_us_per_step"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=10)
    a = ap.parse_args()
    from quadruped.builtins import resolve_builtin
    fmu = resolve_builtin("QuadrupedBody")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        targets = recorded_targets(tmp)
        s = step_bench(targets, fmu, a.blocks)
        print(f"step  ({s['steps']} steps of a recorded trot): in-process {s['in_process_us']:.1f} µs, "
              f"body FMU {s['fmu_us']:.1f} µs per step: ratio {s['ratio']:.2f}")
        r = run_bench(fmu, tmp)
        print(f"run   (quick trot, 6 s, cosim run --serial): in-process {r['in_process']['cpu_us_per_step']:.1f} "
              f"µs/step ({r['in_process']['wall_s']:.1f} s wall), body FMU {r['fmu']['cpu_us_per_step']:.1f} µs/step "
              f"({r['fmu']['wall_s']:.1f} s wall): CPU ratio {r['cpu_ratio']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
