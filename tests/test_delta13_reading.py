"""When Δ13 is read at a right-hindlimb touchdown ([analysis] delta_13_reading, issue 23): after φ3's
reset (the default) or just before it. Every analysis reads the ``delta_13`` column; the option
decides which recorded value that column holds, for the reports, the scorecard, the metrics and a
run's own stop rule."""
import json
import math
import shutil
import types

import numpy as np
import pandas as pd
import pytest

from quadruped import analysis, headline, study_data
from quadruped.paper import DEFAULT_DELTA_13_READING, DELTA_13_READINGS
from quadruped.recorders import LandingRecorder
from quadruped.study import StudyError, load_study

from conftest import STUDIES


def _events():
    return pd.DataFrame({"limb": [3, 3], "t": [0.4, 0.8], "delta_13": [3.1, 3.0], "delta_13_before_reset": [2.9, 2.8],
                         "delta_12": [3.14, 3.14], "delta_12_before_reset": [3.0, 3.0],
                         "delta_34": [3.1, 3.1], "delta_34_before_reset": [3.2, 3.2]})


def test_the_reading_picks_the_column_every_analysis_reads():
    ev = _events()
    assert analysis.with_reading(ev, "after_reset") is ev
    b = analysis.with_reading(ev, "before_reset")
    assert b["delta_13"].tolist() == [2.9, 2.8] and b["delta_12"].tolist() == [3.0, 3.0]
    assert b["delta_13_after_reset"].tolist() == [3.1, 3.0]
    assert ev["delta_13"].tolist() == [3.1, 3.0]   # the caller's table is left as it was
    with pytest.raises(ValueError, match="delta_13_reading = 'sideways'"):
        analysis.with_reading(ev, "sideways")
    with pytest.raises(ValueError, match="no delta_13_before_reset column"):
        analysis.with_reading(ev[["limb", "t", "delta_13"]], "before_reset")
    assert DEFAULT_DELTA_13_READING == "after_reset" and set(DELTA_13_READINGS) == {"after_reset", "before_reset"}


def test_a_bad_reading_is_refused_naming_the_field(tmp_path):
    text = (STUDIES / "trot.toml").read_text(encoding="utf-8") + '\n[analysis]\ndelta_13_reading = "at_liftoff"\n'
    if "\n[analysis]\n" in (STUDIES / "trot.toml").read_text(encoding="utf-8"):
        text = (STUDIES / "trot.toml").read_text(encoding="utf-8").replace(
            "[analysis]\n", '[analysis]\ndelta_13_reading = "at_liftoff"\n', 1)
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(StudyError, match=r"analysis\.delta_13_reading.*after_reset, before_reset"):
        load_study(p)


def test_the_stop_rule_reads_as_the_study_says():
    """A run that stops when settled stops on the reading it was told: here the after-reset values
    drift by 0.02 rad a stride (never settled) while the before-reset ones are constant."""
    view = types.SimpleNamespace(time=20.0)
    rows = [{"limb": 3, "t": 0.4 * k, "delta_13": 2.5 + 0.02 * k, "delta_13_before_reset": 2.9} for k in range(30)]
    rule = {"n_strides": 10, "tol_rad": 0.05, "after_s": 0.0, "min_s": 0.0}
    after = LandingRecorder(stop_when_settled=rule)
    after.rows = list(rows)
    assert after.check(view) is None
    before = LandingRecorder(stop_when_settled={**rule, "reading": "before_reset"})
    before.rows = list(rows)
    stop = before.check(view)
    assert stop is not None and "2.9000" in str(stop)


def test_a_study_reread_before_the_reset(quick_results, tmp_path):
    """The same recorded events read both ways: the report's Δ13 follows the reading, and says which."""
    src = quick_results("trot")
    dst = tmp_path / "reread"
    shutil.copytree(src, dst)
    man = json.loads((dst / "manifest.json").read_text())
    man.setdefault("analysis", {})["delta_13_reading"] = "before_reset"
    (dst / "manifest.json").write_text(json.dumps(man))
    a, b = study_data.load(src), study_data.load(dst)
    raw = a.events[a.events["limb"] == 3]
    assert np.allclose(b.events[b.events["limb"] == 3]["delta_13"], raw["delta_13_before_reset"])
    assert not np.allclose(raw["delta_13"], raw["delta_13_before_reset"])   # the two readings differ here
    # the gait summary's Δ34 (φ3 is the limb reset at these landings) is the mean of the re-read values
    n = a.n_strides
    rh = raw[raw["t"] >= a.skip_s]
    assert math.isclose(float(b.summary.iloc[0]["delta_34"]), analysis.circ_mean(rh["delta_34_before_reset"][-n:]),
                        abs_tol=1e-12)
    assert math.isclose(float(a.summary.iloc[0]["delta_34"]), analysis.circ_mean(rh["delta_34"][-n:]), abs_tol=1e-12)
    assert not math.isclose(float(a.summary.iloc[0]["delta_34"]), float(b.summary.iloc[0]["delta_34"]), abs_tol=1e-3)
    assert "before φ3's reset" in headline.headline(b).study["analysis"]
    assert "after φ3's reset" in headline.headline(a).study["analysis"]
