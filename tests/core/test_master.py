"""The master with mock units: exchange, delay semantics, failure handling, validation."""
import numpy as np
import pytest

from cosim.master import Master, Observer, RunStatus, Scheme, StopRun
from mock import MockUnit
from cosim.system import Connection, System, ValidationError
from cosim.unit import UnitStateError, VarType

R, B, I = VarType.REAL, VarType.BOOLEAN, VarType.INTEGER


def counter(name="a"):
    """Output y = number of steps taken (y(t_n) = n)."""
    def f(i, o, p, n):
        o["y"] = float(n + 1)
    return MockUnit(name, outputs={"y": R}, step_fn=f)


def passthrough(name="b"):
    """Output y = the input u it stepped with."""
    def f(i, o, p, n):
        o["y"] = i["u"]
    return MockUnit(name, inputs={"u": R}, outputs={"y": R}, step_fn=f)


def adder(name, k):
    def f(i, o, p, n):
        o["y"] = i["u"] + p["k"]
    return MockUnit(name, inputs={"u": R}, outputs={"y": R}, params={"k": k}, step_fn=f, tunable=("k",))


def run(system, steps, scheme="gauss-seidel", observers=()):
    m = Master(system, 1e-4, scheme, observers)
    res = m.run(steps)
    return m, res


def test_chained_adders_gauss_seidel_propagate_within_one_step():
    a, b, c = counter("a"), adder("b", 10.0), adder("c", 100.0)
    s = System({"a": a, "b": b, "c": c}, [Connection("a.y", "b.u"), Connection("b.y", "c.u")])
    m, res = run(s, 5)
    assert res.status is RunStatus.OK and res.steps == 5
    assert c.outputs["y"] == 5 + 10 + 100  # all three saw step 5's values in the same macro step


def test_chained_adders_jacobi_delay_one_step_per_link():
    a, b, c = counter("a"), adder("b", 10.0), adder("c", 100.0)
    s = System({"a": a, "b": b, "c": c}, [Connection("a.y", "b.u"), Connection("b.y", "c.u")])
    m, res = run(s, 5, "jacobi")
    # b stepped at n=4 with a's y(t_4) = 4; c stepped with b's y(t_4) = a(t_3) + 10 = 13
    assert b.outputs["y"] == 4 + 10
    assert c.outputs["y"] == 3 + 10 + 100


def test_delay_semantics_feedback_loop():
    """Counter -> passthrough -> back into an input of the counter: GS delays only the back edge."""
    seen = []

    def f(i, o, p, n):
        seen.append(i["back"])
        o["y"] = float(n + 1)
    a = MockUnit("a", inputs={"back": R}, outputs={"y": R}, step_fn=f)
    b = passthrough("b")
    s = System({"a": a, "b": b}, [Connection("a.y", "b.u"), Connection("b.y", "a.back")])
    run(s, 4)
    assert seen == [0.0, 1.0, 2.0, 3.0]  # a at step n sees b's output of t_n = a(t_n) = n
    seen.clear()
    a2 = MockUnit("a", inputs={"back": R}, outputs={"y": R}, step_fn=f)
    s2 = System({"a": a2, "b": passthrough("b")}, [Connection("a.y", "b.u"), Connection("b.y", "a.back")])
    run(s2, 4, "jacobi")
    assert seen == [0.0, 0.0, 1.0, 2.0]  # one more step of delay through b


def test_bool_to_real_conversion_is_explicit_and_applied():
    def f(i, o, p, n):
        o["flag"] = int(n % 2 == 0)
    a = MockUnit("a", outputs={"flag": B}, step_fn=f)
    b = passthrough("b")
    with pytest.raises(ValidationError, match="convert = \"bool_to_real\""):
        Master(System({"a": a, "b": b}, [Connection("a.flag", "b.u")]), 1e-4).initialize()
    a = MockUnit("a", outputs={"flag": B}, step_fn=f)
    b = passthrough("b")
    s = System({"a": a, "b": b}, [Connection("a.flag", "b.u", convert="bool_to_real")])
    run(s, 3)  # step index 2 -> flag true
    assert b.outputs["y"] == 1.0 and isinstance(b.outputs["y"], float)


def test_failure_ends_run_with_reason_not_crash():
    a = MockUnit("a", outputs={"y": R}, fail_at=7)
    m, res = run(System({"a": a}, []), 20)
    assert res.status is RunStatus.FAILED and "mock-failure" in res.reason
    assert res.steps == 7


def test_observer_period_and_stop():
    calls = []

    class Stopper(Observer):
        period = 10

        def on_period(self, master):
            calls.append(master.n)
            if master.n >= 30:
                raise StopRun("enough")
    m, res = run(System({"a": counter()}, []), 1000, observers=[Stopper()])
    assert calls == [10, 20, 30] and res.steps == 30 and res.status is RunStatus.OK and res.reason == "enough"


def test_time_is_integer_steps_times_h():
    m, res = run(System({"a": counter()}, []), 30000)
    assert m.time == 30000 * 1e-4 and res.sim_time_s == 30000 * 1e-4


def test_tunable_parameter_changes_between_steps_fixed_does_not():
    b = adder("b", 1.0)
    a = counter()
    s = System({"a": a, "b": b}, [Connection("a.y", "b.u")])
    m = Master(s, 1e-4)
    m.run(2)
    b.set_parameters({"k": 5.0})
    m.run(1)
    assert b.outputs["y"] == 3 + 5.0
    c = MockUnit("c", params={"g": 1.0})
    c.initialize(1e-4)
    with pytest.raises(Exception, match="fixed"):
        c.set_parameters({"g": 2.0})


def test_call_order_is_enforced():
    u = counter()
    with pytest.raises(UnitStateError, match="step"):
        u.step()
    u.initialize(1e-4)
    with pytest.raises(UnitStateError, match="initialize"):
        u.initialize(1e-4)
    u.terminate()
    with pytest.raises(UnitStateError):
        u.step()


def test_shared_buffers_no_copy_when_one_to_one():
    a = MockUnit("a", outputs={"p": R, "q": R}, step_fn=lambda i, o, p, n: o.update(p=n + 1.0, q=-(n + 1.0)))
    b = MockUnit("b", inputs={"p": R, "q": R}, outputs={"s": R},
                 step_fn=lambda i, o, p, n: o.update(s=i["p"] + 2 * i["q"]))
    s = System({"a": a, "b": b}, [Connection("a.p", "b.p"), Connection("a.q", "b.q")])
    m, _ = run(s, 3)
    assert m._copies["a"] == []  # the getter wrote straight into b's setter buffer
    assert b.outputs["s"] == 3.0 - 6.0


def test_permuted_connections_copy_correctly():
    a = MockUnit("a", outputs={"p": R, "q": R}, step_fn=lambda i, o, p, n: o.update(p=1.0, q=2.0))
    b = MockUnit("b", inputs={"x": R, "y": R}, outputs={"s": R},
                 step_fn=lambda i, o, p, n: o.update(s=10 * i["x"] + i["y"]))
    s = System({"a": a, "b": b}, [Connection("a.q", "b.x"), Connection("a.p", "b.y")])
    run(s, 2)
    assert b.outputs["s"] == 10 * 2.0 + 1.0
