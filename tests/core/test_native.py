"""The master's compiled loop (cosim.native) against its Python loop: the same ops on the same
buffers, so the same bits, the same step counts at every handler and the same failures."""
import numpy as np
import pytest

from compiled_mock import CompiledMock, every_op
from cosim.master import Master, Observer, RunStatus
from cosim.system import Connection, System
from mock import MockUnit
from cosim.unit import UnitState, VarType


class EveryK(Observer):
    """A step hook with a compiled form: every k-th step it records (n, value, y of unit a) in Python."""

    def __init__(self, k: int, period: int = 0):
        self.k, self.period, self.rows, self.periods = k, period, [], []

    def on_start(self, view):
        self._get, self._y = view.getter("a", ["y"])

    def step_hook(self, view):
        k, rows, get, y = self.k, self.rows, self._get, self._y

        def record(value):
            get()
            rows.append((view.n, value, float(y[0])))

        def hook():
            n = view.n
            if n % k == 0:
                record(1 + n // k)
        hook.native = lambda: (every_op(k, record),)
        return hook

    def on_period(self, view):
        self.periods.append((view.n, view.get("b", "y")))


def loop(compiled: bool, scheme: str, fail_at: int = -1, nan_at: int = -1, steps: int = 200, mock=False,
         a_in_python=False):
    a = CompiledMock("a", fail_at=fail_at, nan_at=nan_at, compiled=not a_in_python)
    b = MockUnit("b", inputs={"u": VarType.REAL}, outputs={"y": VarType.REAL},
                 step_fn=lambda i, o, p, n: o.__setitem__("y", i["u"] - 3.0)) if mock else CompiledMock("b")
    s = System({"a": a, "b": b}, [Connection("a.y", "b.u"), Connection("b.y", "a.u")])
    obs = EveryK(7, period=50)
    m = Master(s, 1e-4, scheme, [obs], compiled=compiled)
    res = m.run(steps)
    return m, res, obs


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_compiled_loop_gives_the_python_loops_bits_and_counts(scheme):
    (mp, rp, op), (mc, rc, oc) = loop(False, scheme), loop(True, scheme)
    assert not mp.ran_compiled and mc.ran_compiled
    assert rp.status is rc.status is RunStatus.OK and rp.steps == rc.steps == 200
    assert [u.n for u in mp.units.values()] == [u.n for u in mc.units.values()] == [200, 200]
    assert np.array_equal(mp.units["a"].X, mc.units["a"].X) and np.array_equal(mp.units["b"].X, mc.units["b"].X)
    assert op.rows == oc.rows and len(oc.rows) == 200 // 7  # the hook's handler saw the same n and values
    assert op.periods == oc.periods and len(oc.periods) == 4


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_a_failed_compiled_step_fails_the_run_as_the_python_step_does(scheme):
    (mp, rp, _), (mc, rc, _) = loop(False, scheme, fail_at=37), loop(True, scheme, fail_at=37)
    assert rc.status is RunStatus.FAILED and rc.reason == rp.reason and "status 7 at step 38" in rc.reason
    assert rc.steps == rp.steps == 37
    assert mc.units["a"].state is UnitState.FAILED and mc.units["a"].n == 37
    assert mc.units["b"].n == mp.units["b"].n


def test_a_non_finite_output_is_named_by_both_loops():
    (_, rp, _), (_, rc, _) = loop(False, "gauss-seidel", nan_at=55), loop(True, "gauss-seidel", nan_at=55)
    assert rc.status is RunStatus.FAILED and rc.reason == rp.reason
    assert "output 'y'" in rc.reason and "t = 0.0056 s" in rc.reason


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_one_step_in_python_runs_from_the_compiled_loop(scheme):
    """Unit a's step has no compiled form (as the Exudyn body's): the loop hands it to Python each
    step, the exchange around it stays compiled, and nothing changes, a failure of it included."""
    (mp, rp, op), (mc, rc, oc) = (loop(c, scheme, a_in_python=True) for c in (False, True))
    assert mc.ran_compiled and rc.steps == rp.steps == 200
    assert np.array_equal(mp.units["a"].X, mc.units["a"].X) and np.array_equal(mp.units["b"].X, mc.units["b"].X)
    assert op.rows == oc.rows and op.periods == oc.periods
    (_, rp, _), (mc, rc, _) = (loop(c, scheme, fail_at=37, a_in_python=True) for c in (False, True))
    assert rc.status is RunStatus.FAILED and rc.reason == rp.reason and rc.steps == rp.steps == 37
    assert mc.units["a"].state is UnitState.FAILED and mc.units["a"].n == 37


def test_more_ops_without_a_compiled_form_keep_the_python_loop():
    (mp, rp, op), (mc, rc, oc) = loop(False, "gauss-seidel", mock=True), loop(True, "gauss-seidel", mock=True)
    assert not mc.ran_compiled
    assert np.array_equal(mp.units["a"].X, mc.units["a"].X) and op.rows == oc.rows
