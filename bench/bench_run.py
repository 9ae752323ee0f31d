"""What users pay: real runs through the same code as `cosim run`, against Exudyn's bare tree step.

Cases (all in one invocation, so that only ratios are compared):

* **quick trot** (`studies/trot.toml --quick`, one 6 s run) and **quick Fig. 5**
  (`studies/fig5_waist_stiffness.toml --quick`), run by `quadruped.runs.run_study` exactly as
  `cosim run --serial` runs them (a warm child process). Reported: CPU µs per simulated step of
  the runs (`cpu_time_s` / steps from runs.parquet, set-up included), the start-up seconds of the
  study (wall time of the study minus the runs' own wall time) and the fixed cost per run.
  Each with the body variants (BODIES): the Exudyn body with contact_mode "stage" and "step", and
  the compiled twin (body_numba, the default contact mode), chosen in the study file's text as a
  user would (`[body] type = ...`, `[body.parameters] contact_mode = ...`); FMU exchange, master
  and observers included. The twin's speed-up over the Exudyn default is printed too.
* **interleaved**: the quick trot with each body (from 2 s on, the study's observers) and the bare
  tree, prepared side by side in the run process and stepped in turn in blocks of 2000 steps: the
  median block of each, and from them the ratios, steady where single runs are not (this VM's
  speed drifts by up to 2x from one second to the next).
* **bare tree**: the same Exudyn tree, RK4 at 0.1 ms, with no force user function, stepped in the
  *same child process* right before and after the runs (CPU µs per step). The headline is the
  ratio real run / bare tree.
* **body alone**: the body stepping the recorded targets of a co-simulation, in the same child
  process, against the co-simulation of the same run (co-simulation / body alone).
* **workers**: the quick Fig. 5 study on the local pool of warm child processes with 1 and with 2
  workers (wall, start-up included): the speed-up, once with the second worker started within the
  clock (a first `cosim run --workers 2`) and once with both started and warmed before it (a
  session's later studies: the pool is kept across the studies of one process).
* **many short runs**: 100 runs of 0.05 s, serial against 2 workers (wall).
* **the master's two loops**: the twin's quick trot through the master's Python loop and through its
  compiled loop (cosim.native), in the same child process.
* **motion recording**: the quick trot (Exudyn default body) with `[record] motion` on, the default
  for runs up to 150 s that the report's animation needs, against off (CPU per step, best of 2 each).

Usage: python bench/bench_run.py [--skip-workers] [--skip-short] [--full]  (--full adds the full Fig. 5)
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# the run process imports this module by name (for the bare-tree step measured inside it)
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p)

H = 1e-4
#: the body variants measured: label -> (unit type or "" for the system's default, extra body parameters)
BODIES = {"exudyn stage": ("", "contact_mode = 0"), "exudyn step": ("", "contact_mode = 1"),
          "twin (body_numba)": ("body_numba:BodyUnit", "")}


# ---------------------------------------------------------------- measured inside the run process

def bare_tree():
    """The body unit whose Exudyn tree has no forces: no user function, no built-in PD (empty
    control and offset vectors), no contact (``.model.step(k)`` advances it to k h)."""
    from body_exudyn import BodyUnit
    u = BodyUnit(contact_on=0.0, gravity=0.0, hip_height0=0.5)
    u.initialize(H)
    m = u.model
    m.mbs.SetObjectParameter(m.oTree, "forceUserFunction", 0)
    for v in ("jointForceVector", "jointPositionOffsetVector", "jointVelocityOffsetVector", "jointPControlVector",
              "jointDControlVector"):
        m.mbs.SetObjectParameter(m.oTree, v, [])
    m.mbs.Assemble()
    m.solver.InitializeSolver(m.mbs, m.ss)
    return u


def bare_tree_us(steps: int = 20000, emit=None) -> float:
    """CPU µs per step of the bare tree (:func:`bare_tree`)."""
    u = bare_tree()
    m = u.model
    for k in range(1, 2001):  # warm
        m.step(k)
    t = time.process_time()
    for k in range(2001, 2001 + steps):
        m.step(k)
    return (time.process_time() - t) / steps * 1e6


def body_alone_vs_cosim_us(seconds: float = 3.0, emit=None) -> tuple[float, float]:
    """(body alone, full co-simulation with the landing recorder) CPU µs per step, for the same trot:
    the body replays the targets the co-simulation produced."""
    import numpy as np
    from cosim.master import Master
    from cosim.observers import TimeseriesRecorder
    from cosim.run import build_system
    from quadruped.recorders import LandingRecorder
    from quadruped.study import load_study
    cfg = load_study(ROOT / "studies" / "trot.toml", quick=True).runs()[0]
    n = int(round(seconds / H))
    targets = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]

    def cosim(record: bool):
        system = build_system(cfg)
        obs = [LandingRecorder()]
        rec = TimeseriesRecorder([f"controller.{t}" for t in targets], 1, n) if record else None
        m = Master(system, H, cfg.scheme, obs + ([rec] if rec else []))
        m.initialize()
        t = time.process_time()
        m.run(n)
        dt = time.process_time() - t
        m.terminate()
        return dt / n * 1e6, (rec.data[:, 1:].copy() if rec else None)

    _, tg = cosim(True)
    from body_exudyn import BodyUnit
    best_body, best_cosim = float("inf"), float("inf")
    for _ in range(3):
        body = BodyUnit("body", **cfg.unit("body").parameters)
        body.initialize(H)
        set_t, tbuf = body.make_setter(targets)
        get_c, _ = body.make_getter([f"contact_{i}" for i in range(1, 5)])
        t = time.process_time()
        for k in range(n):
            tbuf[:] = tg[k]
            set_t()
            body.step()
            get_c()
        best_body = min(best_body, (time.process_time() - t) / n * 1e6)
        best_cosim = min(best_cosim, cosim(False)[0])
    return best_body, best_cosim


def loops_us(seconds: float = 3.0, emit=None) -> tuple[float, float]:
    """(Python loop, compiled loop) CPU µs per step of the quick trot with the twin, the master's
    two loops (cosim.native) on the same run, best of 2 each."""
    from cosim.master import Master
    from cosim.run import build_system
    from quadruped.recorders import LandingRecorder
    from quadruped.study import load_study
    path = ROOT / "studies" / "trot.toml"
    cfg = load_study(path, quick=True, text=study_text(path, "body_numba:BodyUnit")).runs()[0]
    n = int(round(seconds / H))
    best = {False: float("inf"), True: float("inf")}
    for compiled in (False, True) * 2:
        m = Master(build_system(cfg), H, cfg.scheme, [LandingRecorder()], compiled=compiled)
        m.initialize()
        t = time.process_time()
        m.run(n)
        best[compiled] = min(best[compiled], (time.process_time() - t) / n * 1e6)
        assert m.ran_compiled == compiled
        m.terminate()
    return best[False], best[True]


def interleaved_us(blocks: int = 40, block_steps: int = 2000, emit=None) -> dict[str, float]:
    """CPU µs per step of the quick trot for every body of BODIES and the bare tree, each a run
    prepared in this process (the study's own observers, 2 s in first), stepped in turn for
    ``blocks`` blocks of ``block_steps`` steps: the median block of each. This VM's speed drifts by
    up to 2x between seconds, so only blocks measured side by side give steady ratios."""
    from cosim.master import Master
    from cosim.run import build_observers, build_system
    from quadruped.study import load_study
    path = ROOT / "studies" / "trot.toml"
    steppers = {}
    for label, body in BODIES.items():
        cfg = load_study(path, quick=True, text=study_text(path, *body)).runs()[0]
        m = Master(build_system(cfg), H, cfg.scheme, build_observers(cfg))
        m.initialize()
        m.run(20000)
        steppers[label] = (lambda m=m: m.run(block_steps))
    unit = bare_tree()
    tree = unit.model
    k = [0]

    def bare():
        for _ in range(block_steps):
            k[0] += 1
            tree.step(k[0])
    steppers["bare tree"] = bare
    times = {label: [] for label in steppers}
    for _ in range(blocks):
        for label, step in steppers.items():
            t = time.process_time()
            step()
            times[label].append((time.process_time() - t) / block_steps * 1e6)
    return {label: statistics.median(v) for label, v in times.items()}


# ---------------------------------------------------------------- the cases

def study_text(path: Path, body_type: str = "", body_params: str = "") -> str:
    """The study file's text with the body's unit type and extra parameters, as a user writes them."""
    text = path.read_text()
    if body_params:
        text = text.replace("[body.parameters]\n", "[body.parameters]\n" + body_params + "\n", 1)
    if body_type:
        text = text.replace("[body.parameters]\n", f'[body]\ntype = "{body_type}"\n\n[body.parameters]\n', 1)
    return text


def _study_runs(path: Path, quick: bool, out: Path, body=("", ""), record: str = "", duration_s: float | None = None,
                **kw):
    import pandas as pd
    from quadruped.runs import run_study
    from quadruped.study import load_study
    from quadruped.study.overrides import from_options
    text = study_text(path, *body)
    if record:  # a line of the study's [record] table, as a user writes it
        text = text.replace("[record]\n", f"[record]\n{record}\n", 1)
    study = load_study(path, quick=quick, text=text, overrides=from_options(duration_s=duration_s))
    t0 = time.perf_counter()
    store = run_study(study, out, progress=False, **kw)
    wall = time.perf_counter() - t0
    runs = pd.read_parquet(out / "runs.parquet")
    assert (runs["status"] == "ok").all(), runs[["status", "reason"]]
    return wall, runs


def warm_up(body=("", "")) -> None:
    """A 0.2 s quick trot with the body in the shared run process first: what a user's second run finds there
    (numba's kernels compiled or loaded from their cache, modules imported), so that the measured
    runs compare steps, not one-off start-up."""
    with tempfile.TemporaryDirectory() as d:
        _study_runs(ROOT / "studies" / "trot.toml", True, Path(d) / "o", body=body, serial=True, duration_s=0.2)


def real_runs(path: Path, quick: bool, body=("", ""), record: str = "") -> dict:
    from cosim.child import shared_child
    child = shared_child()
    warm_up(body)
    bare0 = child.call("bench_run:bare_tree_us")
    with tempfile.TemporaryDirectory() as d:
        wall, runs = _study_runs(path, quick, Path(d) / "o", body=body, serial=True, record=record)
    bare1 = child.call("bench_run:bare_tree_us")
    steps = int(runs["steps"].sum())
    cpu_us = float(runs["cpu_time_s"].sum()) / steps * 1e6
    return {"runs": len(runs), "steps": steps, "cpu_us_per_step": cpu_us, "bare_us": min(bare0, bare1),
            "startup_s": wall - float(runs["wall_time_s"].sum()), "wall_s": wall}


def short_runs_study(tmp: Path, n: int = 100, seconds: float = 0.05) -> Path:
    import tomli_w
    fs = [round(2.0 + 1.2 * k / (n - 1), 6) for k in range(n)]
    p = tmp / "short.toml"
    p.write_text(tomli_w.dumps({"study": {"name": "short", "kind": "grid", "duration_s": seconds},
                                "controller": {"parameters": {"ramp_time": 0.02}},
                                "grid": {"parameters": {"body.f": fs}, "initial_delta_13": [3.1]},
                                "record": {"timeseries": []}}))
    return p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skip-workers", action="store_true")
    ap.add_argument("--skip-short", action="store_true")
    ap.add_argument("--full", action="store_true", help="also the full Fig. 5 study on 1 and 2 workers")
    a = ap.parse_args(argv)
    from cosim.child import shared_child
    studies = ROOT / "studies"
    print(f"bench_run: CPU µs per simulated step (h = {H} s), ratios within this run; machine {os.cpu_count()} cores, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    from body_exudyn.params import BodyParams
    default = "exudyn step" if BodyParams().contact_mode == 1 else "exudyn stage"
    for name, path in (("quick trot", studies / "trot.toml"), ("quick Fig. 5", studies / "fig5_waist_stiffness.toml")):
        cost = {}
        for label, body in BODIES.items():
            r = real_runs(path, True, body)
            cost[label] = r["cpu_us_per_step"]
            print(f"  {name:12s} {label:18s} {r['runs']:2d} run(s) {r['steps']:7d} steps: real run "
                  f"{r['cpu_us_per_step']:7.1f} us/step, bare tree {r['bare_us']:6.1f} us/step -> ratio "
                  f"{r['cpu_us_per_step'] / r['bare_us']:.2f}; start-up {r['startup_s']:.2f} s")
        print(f"  {name:12s} the twin is {cost[default] / cost['twin (body_numba)']:.2f}x faster than the Exudyn default "
              f"({default}), {cost['exudyn step'] / cost['twin (body_numba)']:.2f}x than 'exudyn step'")
    med = shared_child().call("bench_run:interleaved_us")
    print("  quick trot from 2 s on, the bodies and the bare tree stepped in turn (median of 40 blocks of 2000 "
          "steps, CPU us/step): " + ", ".join(f"{k} {v:.1f} ({v / med['bare tree']:.2f})" for k, v in med.items()))
    print(f"  interleaved: the twin is {med[default] / med['twin (body_numba)']:.2f}x faster than the Exudyn default "
          f"({default}), {med['exudyn step'] / med['twin (body_numba)']:.2f}x than 'exudyn step'")
    motion = {}
    for label in ("motion = false", "motion = true") * 2:
        r = real_runs(studies / "trot.toml", True, record=label)
        motion[label] = min(motion.get(label, float("inf")), r["cpu_us_per_step"])
    print(f"  quick trot with the motion recorded / without: {motion['motion = true']:.1f} / "
          f"{motion['motion = false']:.1f} us/step = {motion['motion = true'] / motion['motion = false']:.3f}")
    print(f"  load average now {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    body, cosim = shared_child().call("bench_run:body_alone_vs_cosim_us")
    print(f"  co-simulation (with landing recorder) / body alone on the same trot: {cosim:.1f} / {body:.1f} us/step "
          f"= {cosim / body:.3f}")
    py_loop, c_loop = shared_child().call("bench_run:loops_us")
    print(f"  twin quick trot, the master's Python loop / its compiled loop: {py_loop:.1f} / {c_loop:.1f} us/step "
          f"= {py_loop / c_loop:.2f}")
    if not a.skip_workers:
        for label, quick in (("quick Fig. 5", True),) + ((("full Fig. 5", False),) if a.full else ()):
            for warm in (False, True):
                if warm:  # both workers of the pool started and warmed before the clock
                    with tempfile.TemporaryDirectory() as d:
                        _study_runs(short_runs_study(Path(d), n=2), False, Path(d) / "w", serial=False, workers=2)
                walls, busy = {1: [], 2: []}, []
                for w in (1, 2) * (3 if warm else 1):  # warm: 3 pairs, interleaved (this VM's speed drifts)
                    with tempfile.TemporaryDirectory() as d:
                        wall, runs = _study_runs(studies / "fig5_waist_stiffness.toml", quick, Path(d) / "o",
                                                 serial=False, workers=w)
                    walls[w].append(wall)
                    if w == 2:
                        busy.append(float(runs["wall_time_s"].sum()) / wall)
                med = {w: statistics.median(v) for w, v in walls.items()}
                pairs = [a / b for a, b in zip(walls[1], walls[2])]
                state = "both workers warm, 3 interleaved pairs" if warm else "the second worker started within the clock"
                print(f"  {label} on the local pool ({state}): 1 worker {med[1]:.1f} s, 2 workers {med[2]:.1f} s "
                      f"(medians) -> speed-up {med[1] / med[2]:.2f}x (pairs: {', '.join(f'{x:.2f}' for x in pairs)}); "
                      f"on 2 workers the runs' walls sum to {statistics.median(busy):.2f}x the study's wall")
    if not a.skip_short:
        with tempfile.TemporaryDirectory() as d:
            p = short_runs_study(Path(d))
            ws, runs = _study_runs(p, False, Path(d) / "s", serial=True)
            per_run = (ws - float(runs["wall_time_s"].sum())) / len(runs)
            setup = float((runs["wall_time_s"] - runs["steps"] * 0).mean())
            w2, _ = _study_runs(p, False, Path(d) / "w", serial=False, workers=2)
        print(f"  100 runs of 0.05 s: serial {ws:.1f} s, 2 workers {w2:.1f} s -> {ws / w2:.2f}x; mean wall per run "
              f"{1000 * setup:.0f} ms in the run process, {1000 * per_run:.0f} ms around it")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    raise SystemExit(main())
