"""Every validation error names the unit, the variable and the study file."""
import pytest

from mock import MockUnit
from cosim.system import Connection, System, ValidationError
from cosim.unit import VarType

R, B = VarType.REAL, VarType.BOOLEAN


def units():
    return {
        "body": MockUnit("body", inputs={"u": R}, outputs={"y": R, "c": B}, params={"m": 1.0}),
        "ctrl": MockUnit("ctrl", inputs={"c": B, "v": R}, outputs={"t": R}, params={"K": 1.0, "g": 2.0},
                         tunable=("K",)),
    }


def problems(conns, params=(), tunable=()):
    return System(units(), conns, source="studies/x.toml").problems(params, tunable)


def one(conns, params=(), tunable=()):
    p = problems(conns, params, tunable)
    assert len(p) == 1, p
    assert "studies/x.toml" in p[0]
    return p[0]


def test_valid_system_has_no_problems():
    assert problems([Connection("body.c", "ctrl.c"), Connection("ctrl.t", "body.u")], {"ctrl": {"K": 3}},
                    {"ctrl": {"K"}}) == []


def test_missing_variable():
    m = one([Connection("body.nope", "ctrl.v")])
    assert "'body'" in m and "'nope'" in m


def test_missing_unit():
    m = one([Connection("legs.y", "ctrl.v")])
    assert "'legs'" in m


def test_causality_output_to_input():
    m = one([Connection("ctrl.v", "body.u")])  # ctrl.v is an input
    assert "'ctrl'" in m and "'v'" in m and "output" in m
    m = one([Connection("body.y", "ctrl.t")])  # ctrl.t is an output
    assert "'t'" in m and "input" in m


def test_types_need_explicit_conversion():
    m = one([Connection("body.c", "ctrl.v")])
    assert "bool_to_real" in m
    assert problems([Connection("body.c", "ctrl.v", convert="bool_to_real")]) == []
    m = one([Connection("body.y", "ctrl.v", convert="bool_to_real")])
    assert "both ends are Real" in m


def test_input_has_exactly_one_source():
    m = one([Connection("body.y", "ctrl.v"), Connection("ctrl.t", "ctrl.v")])
    assert "ctrl.v" in m and "2 sources" in m


def test_unknown_parameter_lists_parameters():
    m = one([], {"ctrl": {"KK": 1.0}})
    assert "'KK'" in m and "K, g" in m


def test_parameter_must_be_a_parameter():
    m = one([], {"ctrl": {"t": 1.0}})
    assert "'t'" in m and "output" in m


def test_swept_parameter_must_be_tunable():
    m = one([], {"ctrl": {"g": 1.0}}, {"ctrl": {"g"}})
    assert "'g'" in m and "fixed" in m


def test_validate_raises_with_all_problems():
    with pytest.raises(ValidationError) as e:
        System(units(), [Connection("body.nope", "ctrl.v"), Connection("ctrl.v", "body.u")],
               source="s.toml").validate()
    assert len(e.value.problems) == 2 and str(e.value).startswith("s.toml")
