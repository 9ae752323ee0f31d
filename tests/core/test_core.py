"""The core alone: typed configurations, runs and batches of mock units, observer roles.

These tests (like everything in tests/core) import nothing of the quadruped application, the
body, the controllers or Exudyn; test_core_is_independent_of_the_application runs them with
those imports blocked.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from cosim.batch import Batch, plan_runs, run_batch
from cosim.config import ObserverSpec, Ramp, Record, RunConfig, ScheduleEvent, UnitSpec
from cosim.master import Manipulator, ManipulatorView, Master, Observer, RunView, Stopper, StopRun
from cosim.observers import ParameterSchedule
from cosim.run import execute
from cosim.system import Connection, System
from mock import Gain, MockUnit, Ramp as RampUnit
from cosim.unit import VarType

ROOT = Path(__file__).resolve().parents[2]


def chain(steps=100, k=3.0, schedule=(), ramps=(), observers=(), timeseries=("gain.y",)) -> RunConfig:
    """ramp.y = slope t -> gain.u; gain.y = k u."""
    return RunConfig("core", 0, steps, 1e-3, "gauss-seidel",
                     (UnitSpec("ramp", type="mock:Ramp", parameters={"slope": 2.0}),
                      UnitSpec("gain", type="mock:Gain", parameters={"k": k})),
                     (Connection("ramp.y", "gain.u"),), ("ramp", "gain"), tuple(schedule), tuple(ramps),
                     Record(tuple(timeseries), 1), tuple(observers), {"label": "chain"})


def test_config_round_trips_through_dicts():
    cfg = chain(schedule=[ScheduleEvent(7, "gain", {"k": 5.0}, {"gain.k": 5.0})],
                ramps=[Ramp("ramp", "slope", 10, 50, 1.0, 3.0, 5, "ramp.slope")],
                observers=[ObserverSpec("mock_observers:Nothing", {"a": 1})])
    again = RunConfig.from_dict(cfg.to_dict())
    assert again == cfg and again.to_dict() == cfg.to_dict()
    assert cfg.tunable() == {"gain": {"k"}, "ramp": {"slope"}}
    with pytest.raises(ValueError, match="exactly one"):
        UnitSpec("x", type="a:B", fmu="c.fmu")


def test_a_run_of_mock_units_by_import_path():
    out = execute(chain(steps=50, k=3.0), "rid")
    assert out.row["status"] == "ok" and out.row["steps"] == 50 and out.row["label"] == "chain"
    ts = out.tables["timeseries"]
    assert out.row["gain.k"] == 3.0 and out.row["ramp.slope"] == 2.0
    # Gauss-Seidel: gain sees ramp's output of the same step: y = k * slope * t
    assert ts["gain.y"].iloc[-1] == pytest.approx(3.0 * 2.0 * 0.05, rel=1e-12)


def test_schedule_events_apply_at_their_exact_step_and_ramps_are_linear():
    ev = [ScheduleEvent(7, "gain", {"k": 5.0})]
    rp = [Ramp("ramp", "slope", 20, 60, 1.0, 5.0, 1, "ramp.slope")]
    ts = execute(chain(steps=80, k=1.0, schedule=ev, ramps=rp), "r").tables["timeseries"]
    t = ts["t"].to_numpy()
    y = ts["gain.y"].to_numpy()
    n = [int(round(x / 1e-3)) for x in t]
    k_at = {m: (5.0 if m >= 7 else 1.0) for m in n}
    # before the ramp: slope 2 (the parameter), k changes exactly after step 7
    assert y[n.index(6)] == pytest.approx(1.0 * 2.0 * 0.006) and y[n.index(8)] == pytest.approx(5.0 * 2.0 * 0.008)
    # on the ramp, slope(n) = 1 + 4 (n - 20)/40 set at step n is used by step n+1
    for m in (30, 45, 59):
        slope = 1.0 + 4.0 * (m - 1 - 20) / 40
        assert y[n.index(m)] == pytest.approx(k_at[m] * slope * m * 1e-3, rel=1e-12)


class _Watch(Observer):
    period = 10

    def on_start(self, view: RunView):
        self.view = view
        self.seen = []

    def on_period(self, view: RunView):
        self.seen.append((view.n, dict(view.annotations)))


class _Set(Manipulator):
    period = 10

    def on_period(self, view: ManipulatorView):
        view.set_parameters("gain", {"k": float(view.n)})
        view.annotate("k_now", view.n)


class _Stop(Stopper):
    period = 10

    def check(self, view: RunView):
        return StopRun("enough") if view.n >= 40 else None


def test_observers_read_manipulators_write_stoppers_stop():
    ramp, gain = RampUnit("ramp"), Gain("gain")
    s = System({"ramp": ramp, "gain": gain}, [Connection("ramp.y", "gain.u")], order=["ramp", "gain"])
    watch, setter, stop = _Watch(), _Set(), _Stop()
    m = Master(s, 1e-3, "gauss-seidel", [watch, stop, setter])
    res = m.run(1000)
    assert res.reason == "enough" and res.steps == 40
    assert not hasattr(watch.view, "set_parameters") and not hasattr(watch.view, "annotate")
    with pytest.raises(TypeError):
        watch.view.annotations["x"] = 1.0  # read-only
    # manipulators run before observers at the same step: the observer sees this step's annotation
    assert watch.seen[:3] == [(10, {"k_now": 10.0}), (20, {"k_now": 20.0}), (30, {"k_now": 30.0})]
    assert gain.params["k"] == 40.0


def test_a_non_finite_output_fails_the_run_naming_unit_variable_and_time():
    cfg = chain(steps=30)
    bad = RunConfig.from_dict({**cfg.to_dict(), "schedule": [ScheduleEvent(12, "ramp", {"slope": math.nan})
                                                               .to_dict()]})
    out = execute(bad, "r")
    assert out.row["status"] == "failed" and out.row["reason"].startswith("nan:")
    assert "'ramp'" in out.row["reason"] and "'y'" in out.row["reason"] and "t = 0.0130" in out.row["reason"]


def test_a_batch_of_mock_runs_resumes_and_isolates_a_crash(tmp_path):
    good = [chain(steps=40, k=float(k)) for k in (1, 2, 3)]
    crash = RunConfig("core", 3, 40, 1e-3, "gauss-seidel", (UnitSpec("c", type="mock:Crasher",
                                                                      parameters={"at": 10.0}),), (), ("c",))
    cfgs = [RunConfig.from_dict({**c.to_dict(), "index": i}) for i, c in enumerate(good)] + [crash]
    batch = Batch("core", plan_runs(cfgs), {"what": "mock"})
    res = run_batch(batch, tmp_path / "o", progress=False)
    assert (res.ok, res.failed) == (3, 1)
    runs = pd.read_parquet(tmp_path / "o" / "runs.parquet")
    assert runs.loc[3, "reason"] == "crash: signal 11 (SIGSEGV)"
    assert runs.loc[:2, "gain.k"].tolist() == [1.0, 2.0, 3.0]
    # identity: the same configurations give the same ids; rerunning computes nothing new
    assert [r.run_id for r in plan_runs(cfgs)] == [r.run_id for r in batch.runs]
    t0 = (tmp_path / "o" / "parts" / batch.runs[0].run_id / "run.json").stat().st_mtime_ns
    run_batch(batch, tmp_path / "o", progress=False)
    assert (tmp_path / "o" / "parts" / batch.runs[0].run_id / "run.json").stat().st_mtime_ns == t0


def test_core_is_independent_of_the_application(tmp_path):
    """No core module imports the application, the body, the controllers or Exudyn (statically), and
    the core's tests pass with those imports blocked."""
    import ast
    banned = {"quadruped", "body_exudyn", "controllers", "exudyn"}
    for f in (ROOT / "cosim").glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            assert not {n.split(".")[0] for n in names} & banned, (f.name, names)
    (tmp_path / "sitecustomize.py").write_text(
        "import sys\n"
        "class _Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] in {sorted(banned)!r}:\n"
        "            raise ImportError(f'blocked in the core tests: {name}')\n"
        "sys.meta_path.insert(0, _Block())\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT / "tests" / "helpers")]))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(ROOT / "tests" / "core"),
                        "-k", "not independent"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert " passed" in r.stdout and "error" not in r.stdout.lower().split("passed")[-1]


class _Tty:
    """A stream that says it is a terminal (tqdm's bar is drawn on it)."""

    def __init__(self):
        self.parts: list[str] = []

    def isatty(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.parts.append(s)
        return len(s)

    def flush(self) -> None:
        pass


def test_progress_is_one_line_per_finished_run_off_a_terminal_and_a_bar_on_one(tmp_path):
    import io
    import re
    runs = plan_runs([replace_index(chain(steps=20, k=float(k)), k) for k in range(20)])
    log = io.StringIO()
    run_batch(Batch("lines", runs), tmp_path / "a", progress=True, stream=log, serial=True)
    lines = [l for l in log.getvalue().splitlines() if l.startswith("runs: ")]
    # every run sends progress messages while it runs: still one line per change of the finished count
    assert [int(re.match(r"runs: (\d+)/20 done", l).group(1)) for l in lines] == list(range(1, 21))
    assert lines[-1].startswith("runs: 20/20 done (100%), 0 failed")
    tty = _Tty()
    run_batch(Batch("bar", runs), tmp_path / "b", progress=True, stream=tty, serial=True)
    text = "".join(tty.parts)
    assert "20/20 runs" in text and "failed 0" in text and "\r" in text  # tqdm redraws one line
    assert not any(l.startswith("runs: ") for l in text.splitlines())


def test_progress_counts_failures_and_writes_nothing_between_finishes():
    import io
    from cosim.batch.progress import Progress
    log = io.StringIO()
    bar = Progress(3, log, enabled=True)
    bar.started("a")
    for k in range(50):
        bar.advanced("a", k / 50)
    bar.update(force=True)
    assert log.getvalue() == ""  # nothing finished yet
    bar.finished("a", ok=True)
    bar.started("b")
    bar.advanced("b", 0.5)
    bar.update(force=True)
    bar.finished("b", ok=False)
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("runs: 1/3 done (33%), 0 failed") and lines[1].startswith("runs: 2/3 done (67%), 1 failed")
    assert bar.running == {} and (bar.done, bar.failed) == (1, 1)


def replace_index(cfg: RunConfig, index: int) -> RunConfig:
    from dataclasses import replace
    return replace(cfg, index=index)


def test_an_observers_code_is_part_of_the_run_identity(tmp_path, monkeypatch):
    """Observers write results (e.g. landing events): editing one's module changes every run id that
    uses it, so a cached result of the old code is never reused."""
    from cosim.identity import identify, observer_identity, source_hash
    mod = tmp_path / "my_observer.py"
    mod.write_text("from cosim.master import Observer\nclass Count(Observer):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = chain(observers=[ObserverSpec("my_observer:Count", {})])
    _, idn1, rid1 = identify(cfg)
    mod.write_text("from cosim.master import Observer\nclass Count(Observer):\n    pass  # changed\n")
    observer_identity.cache_clear()
    source_hash.cache_clear()  # a process hashes a source once (the code it runs does not change under it)
    _, idn2, rid2 = identify(cfg)
    assert rid1 != rid2 and idn1["observers"] != idn2["observers"]
    _, _, rid3 = identify(chain())
    assert rid3 not in (rid1, rid2)
