"""The behavioural stage of the controller contract (quadruped.behaviour): the built-ins and the
tutorial's Python controller pass; a controller with reversed knees, another stance depth and zero
targets at t = 0 fails, and so does each variant that breaks one property; `cosim validate` runs it
and flags parameters outside the contract in either variant."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import pytest

from controllers.build import build_python_fmu
from quadruped.behaviour import MAX_TARGET_STEP_RAD, check_behaviour
from quadruped.cli import main as cosim_main
from quadruped.contract import FAIL, OK, check_fmu

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "controllers" / "py_reset_cpg.py"
BEHAVIOUR_ITEMS = ("t=0: tips under the hips", "t=0: stance depth", "t=0: knee directions",
                   "free running: phase rate", "ground: swing lifts the tip", "ground: stance moves the tip back",
                   "continuity of theta_ref")


def _status(rows) -> dict[str, str]:
    return {r.item: r.status for r in rows}


@pytest.fixture(scope="module")
def example_fmu(tmp_path_factory) -> Path:
    return build_python_fmu(tmp_path_factory.mktemp("fmu"), name=None, script=EXAMPLE)


def _variant(tmp_path: Path, name: str, edits: list[tuple[str, str]]) -> Path:
    """The example with ``edits`` (each must apply), as its own script and class (pythonfmu modules of
    the same name clash in one process)."""
    text = EXAMPLE.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    text = text.replace("class PyResetCPG(", f"class {name}(")
    script = tmp_path / f"{name.lower()}.py"
    script.write_text(text)
    return build_python_fmu(tmp_path, name=None, script=script)


@pytest.mark.parametrize("name", ["PhaseResetCPG", "KuramotoCPG", "PyOpenLoopGait"])
def test_the_builtins_pass(name, capsys):
    fmu = ROOT / "fmus" / f"{name}.fmu"
    assert cosim_main(["inspect", str(fmu), "--contract", "quadruped-controller", "--behaviour"]) == 0
    out = capsys.readouterr().out
    for item in BEHAVIOUR_ITEMS:
        assert re.search(rf"^{re.escape(item)}\s.*\sok$", out, re.M), item
    assert "=> conforms" in out


def test_the_example_passes_and_counts_landings_only_on_touchdowns(example_fmu):
    rows = check_behaviour(example_fmu)
    st = _status(rows)
    assert all(st[i] == OK for i in BEHAVIOUR_ITEMS), rows
    assert st["landing counters"] == OK
    found = {r.item: r.found for r in rows}
    assert re.search(r"(\d+) landings, 0 off the ground", found["landing counters"])
    assert int(re.search(r"(\d+) landings", found["landing counters"]).group(1)) > 20


def test_a_wrong_controller_conforms_by_name_but_fails_by_behaviour(tmp_path, capsys):
    """The controller as first received in issue 15: knees reversed, stance depth 0.13 m, all
    targets 0 at t = 0."""
    fmu = _variant(tmp_path, "WrongCPG", [("KNEE_FORE, KNEE_HIND = 1, -1", "KNEE_FORE, KNEE_HIND = -1, 1"),
                                           ("HIP_HEIGHT = 0.14", "HIP_HEIGHT = 0.13"),
                                           ("        self._outputs(0.0)  # the standing posture at t = 0\n", "")])
    assert check_fmu(fmu).ok  # the interface alone conforms
    assert cosim_main(["inspect", str(fmu), "--contract", "quadruped-controller", "--behaviour"]) == 4
    out = capsys.readouterr().out
    assert re.search(r"^t=0: knee directions\s.*straight straight straight straight\s+FAIL$", out, re.M)
    assert re.search(r"^t=0: stance depth\s.*0\.1600.*FAIL$", out, re.M)
    assert "does NOT conform" in out
    # its gait on the ground: stances at 0.13 m do not reach the 0.14 m ground, and the knees bend the
    # wrong way from the first step on
    rows = _status(check_behaviour(fmu))
    assert rows["t=0: knee directions"] == FAIL and rows["t=0: stance depth"] == FAIL


@pytest.mark.parametrize("item, edits, parameters", [
    ("free running: phase rate", [("        omega = TWO_PI / (self.T_sw + self.T_st)\n        phi_aep = self._phi_aep()\n"
                                   "        p, k = self._phi, self.K_lr",
                                   "        omega = 1.1 * TWO_PI / (self.T_sw + self.T_st)\n"
                                   "        phi_aep = self._phi_aep()\n        p, k = self._phi, self.K_lr")], {}),
    ("ground: swing lifts the tip", [], {"swing_height": 0.002}),
    ("ground: stance moves the tip back", [], {"D": 0.005}),
    ("continuity of theta_ref", [("            setattr(self, f\"theta_ref_{i + 1}_1\", t1)",
                                  "            setattr(self, f\"theta_ref_{i + 1}_1\", t1 + (0.05 if self._n == 12345 "
                                  "else 0.0))")], {}),
    # a counter that counts each landing twice
    ("landing counters", [("                setattr(self, f\"landings_{i + 1}\", getattr(self, f\"landings_{i + 1}\") + 1)",
                           "                setattr(self, f\"landings_{i + 1}\", getattr(self, f\"landings_{i + 1}\") + 2)")],
     {}),
    # a counter that moves now and then while its foot is in the air
    ("landing counters", [("            contact = bool(getattr(self, f\"contact_{i + 1}\"))\n",
                           "            contact = bool(getattr(self, f\"contact_{i + 1}\"))\n"
                           "            if not contact and self._mode[i] == SWING and self._n % 1000 == 0:\n"
                           "                setattr(self, f\"landings_{i + 1}\", getattr(self, f\"landings_{i + 1}\") + 1)\n")],
     {}),
])
def test_each_property_fails_when_broken(tmp_path, example_fmu, item, edits, parameters):
    # one FMU (and pythonfmu script module) name per variant: two variants of one item differ by their edits
    tag = hashlib.sha256(repr(edits).encode()).hexdigest()[:6]
    fmu = _variant(tmp_path, "Broken" + "".join(w.capitalize() for w in re.findall(r"[a-z]+", item)) + tag, edits) \
        if edits else example_fmu
    rows = check_behaviour(fmu, parameters)
    st = _status(rows)
    assert st[item] == FAIL, rows
    assert all(st[i] == OK for i in BEHAVIOUR_ITEMS if i != item), rows  # only the broken property fails


def test_the_continuity_limit_is_above_what_the_builtins_need():
    rows = check_behaviour(ROOT / "fmus" / "PhaseResetCPG.fmu")
    found = next(r.found for r in rows if r.item == "continuity of theta_ref")
    largest = float(re.search(r"largest step ([0-9.]+) rad", found).group(1))
    assert 0 < largest < MAX_TARGET_STEP_RAD / 5


def test_validate_runs_the_behaviour_and_flags_non_contract_parameters(tmp_path, capsys, example_fmu):
    trot = (ROOT / "studies" / "trot.toml").read_text()
    wrong = _variant(tmp_path, "WrongKnees", [("KNEE_FORE, KNEE_HIND = 1, -1", "KNEE_FORE, KNEE_HIND = -1, 1")])
    study = tmp_path / "trot_wrong.toml"
    study.write_text(trot.replace('fmu = "builtin:PhaseResetCPG"', f'fmu = "{wrong}"'))
    assert cosim_main(["validate", str(study)]) == 2
    err = capsys.readouterr().err
    assert "t=0: knee directions" in err and str(study) in err
    # a non-contract parameter set only in the quick variant is flagged by plain validate
    ok = tmp_path / "trot_ok.toml"
    ok.write_text(trot + "\n[quick.controller.parameters]\nswing_height = 0.012\n")
    assert cosim_main(["validate", str(ok)]) == 0
    err = capsys.readouterr().err
    assert re.search(r"controller parameter 'swing_height' \(\[quick\.controller\.parameters\]\) is not in the "
                     r"quadruped-controller contract", err)
    # a body that expects other knees than the controller gives: the study's own body is the reference
    mism = tmp_path / "trot_body.toml"
    mism.write_text(trot.replace("[body.parameters]\n", "[body.parameters]\nknee_dir_fore = -1.0\n"))
    assert cosim_main(["validate", str(mism)]) == 2
    assert "t=0: knee directions" in capsys.readouterr().err


def test_validate_judges_the_controller_by_its_contract_not_the_studys_tuning(tmp_path, capsys):
    """A study's non-contract tuning (a 7.5 mm forward stance line, as a calibration may choose)
    is warned about, not refused; the posture the controller shares with the body still is checked:
    knees set on the body and the controller together pass, on the body alone they fail."""
    trot = (ROOT / "studies" / "trot.toml").read_text()
    shifted = tmp_path / "trot_shifted.toml"
    shifted.write_text(trot.replace("D = 0.056\n", "D = 0.056\nx_offset_fore = 0.0075\n"))
    assert cosim_main(["validate", str(shifted)]) == 0
    assert "controller parameter 'x_offset_fore'" in capsys.readouterr().err
    both = tmp_path / "trot_knees.toml"
    both.write_text(trot.replace("D = 0.056\n", "D = 0.056\nknee_dir_fore = -1\n").replace(
        "[body.parameters]\n", "[body.parameters]\nknee_dir_fore = -1.0\n"))
    assert cosim_main(["validate", str(both)]) == 0
    capsys.readouterr()
    body_only = tmp_path / "trot_body_only.toml"
    body_only.write_text(trot.replace("[body.parameters]\n", "[body.parameters]\nknee_dir_fore = -1.0\n"))
    assert cosim_main(["validate", str(body_only)]) == 2
    assert "t=0: knee directions" in capsys.readouterr().err
