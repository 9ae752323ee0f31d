"""FmuUnit: loading errors name the file; the raw ctypes hot path matches fmpy's checked calls."""
import math
import shutil
import zipfile

import numpy as np
import pytest

from fmu_edit import rewrite_md

from cosim.fmu_unit import FmuLoadError, FmuUnit
from cosim.system import System
from quadruped.study import quadruped_connections
from mock import MockUnit
from cosim.unit import StepFailed, UnitError, UnitStateError, VarType


def test_missing_file(tmp_path):
    with pytest.raises(FmuLoadError, match="not found") as e:
        FmuUnit(tmp_path / "nope.fmu")
    assert "nope.fmu" in str(e.value)


def test_not_an_fmu(tmp_path):
    p = tmp_path / "text.fmu"
    p.write_text("hello")
    with pytest.raises(FmuLoadError, match="not an FMU"):
        FmuUnit(p)
    z = tmp_path / "empty.fmu"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("readme.txt", "x")
    with pytest.raises(FmuLoadError, match="no modelDescription.xml"):
        FmuUnit(z)


def test_model_exchange_only_fmu_is_refused(cpg_fmu, tmp_path):
    import re
    me = tmp_path / "me.fmu"

    def to_me(xml):
        xml = re.sub(r"<CoSimulation([^>]*?)(/?)>", r"<ModelExchange\1\2>", xml)
        return xml.replace("</CoSimulation>", "</ModelExchange>")
    rewrite_md(cpg_fmu, me, to_me)
    with pytest.raises(FmuLoadError, match="model-exchange-only"):
        FmuUnit(me)


def test_fmu_missing_a_contract_variable_fails_validation(cpg_fmu, tmp_path):
    import re
    bad = tmp_path / "bad.fmu"
    rewrite_md(cpg_fmu, bad, lambda xml: xml.replace('name="contact_3"', 'name="touch_3"'))
    u = FmuUnit(bad, "controller")
    body = MockUnit("body", inputs={f"theta_ref_{i}_{j}": VarType.REAL for i in range(1, 5) for j in (1, 2)},
                    outputs={f"contact_{i}": VarType.BOOLEAN for i in range(1, 5)})
    p = System({"body": body, "controller": u}, quadruped_connections(), source="study.toml").problems()
    assert any("'controller' has no variable 'contact_3'" in m and "study.toml" in m for m in p)
    u.terminate()


def test_raw_getters_and_setters_match_fmpy(cpg_fmu):
    u = FmuUnit(cpg_fmu, "controller")
    u.set_parameters({"phi0_1": 1.0, "phi0_2": 1.0 + math.pi, "phi0_3": 4.0, "phi0_4": 4.0 - math.pi})
    u.initialize(1e-4)
    get_ph, ph = u.make_getter([f"phase_{i}" for i in range(1, 5)])
    get_l, land = u.make_getter([f"landings_{i}" for i in range(1, 5)])
    set_c, c = u.make_setter([f"contact_{i}" for i in range(1, 5)])
    assert c.dtype == np.int32 and ph.dtype == np.float64
    contact_vrs = [u.variable(f"contact_{i}").vr for i in range(1, 5)]
    for k in range(3000):
        # limb 1 touches down at k = 2000 (its phase is past the arm point then), limb 3 never
        c[:] = [int(k >= 2000), 0, 0, int(k % 7 == 0)]
        set_c()
        assert u._fmu.getBoolean(contact_vrs) == [bool(x) for x in c]  # what the raw setter sent arrived
        u.step()
    get_ph()
    get_l()
    vrs = [u.variable(f"phase_{i}").vr for i in range(1, 5)]
    assert np.array_equal(ph, np.array(u._fmu.getReal(vrs)))
    assert land[0] == 1 and land[2] == 0  # the nonzero contacts took effect: one reset of limb 1
    assert u.n == 3000 and abs(u.time - 0.3) < 1e-15
    u.terminate()


def test_bad_parameter_is_reported_naming_it(cpg_fmu):
    u = FmuUnit(cpg_fmu, "controller")
    u.set_parameters({"T_st": -0.3})
    with pytest.raises(UnitError) as e:
        u.initialize(1e-4)
    assert "T_st" in str(e.value)
    u.terminate()


def test_unknown_and_fixed_parameters(cpg_fmu):
    u = FmuUnit(cpg_fmu, "controller")
    with pytest.raises(UnitError, match="no variable named 'T_stance'"):
        u.set_parameters({"T_stance": 0.3})
    u.initialize(1e-4)
    with pytest.raises(UnitError, match="fixed"):
        u.set_parameters({"phi0_1": 0.3})
    u.terminate()
    with pytest.raises(UnitStateError):
        u.step()
