"""Each quick study of studies/ runs end to end (on the embedded Dask cluster) and yields its report."""
import math
import re
from pathlib import Path

import pandas as pd
import pytest

from quadruped.report import tables, write_report
from quadruped.study import load_study

STUDIES = Path(__file__).resolve().parent.parent / "studies"


@pytest.mark.parametrize("name", ["fig5_waist_stiffness", "fig6_duty_factor", "fig7_return_maps",
                                  "fig8_body_parameters"])
def test_quick_study_runs_and_reports(name, quick_results):
    study = load_study(STUDIES / f"{name}.toml", quick=True)
    tmp_path = quick_results(name)
    runs = pd.read_parquet(tmp_path / "runs.parquet")
    assert len(runs) == len(study.runs()) and (runs["status"] == "ok").all(), runs[["status", "reason"]]
    ev = pd.read_parquet(tmp_path / "events.parquet")
    # per-landing diagnostics (issue 5) are in the events
    for col in ("landing_phase_error", "euler_1", "euler_2", "theta_w", "hip_1_z", "hip_3_z", "delta_13"):
        assert col in ev and ev[col].notna().all(), col
    # landings happen near the AEP (Eq. 7 resets from phi_land to phi_AEP): a small median error per limb
    assert (ev.groupby("limb")["landing_phase_error"].apply(lambda x: x.abs().median()) < 0.4).all()
    t = tables(tmp_path)
    assert "paper_vs_ours" in t and len(t["paper_vs_ours"]) == 9
    if study.kind in ("ramp", "nested"):
        swept = runs["sweep_parameter"].iloc[0]
        assert swept in ev  # the swept parameter's current value at each landing
        lv = t["levels"]
        assert set(lv["value"].round(6)) >= {round(v, 6) for v in ev[swept].unique()}
        # the staircase really moved the parameter in the direction of each run
        for rid, e in ev.groupby("run_id"):
            d = runs.set_index("run_id").loc[rid, "direction"]
            vals = e.sort_values("t")[swept].to_numpy()
            assert (vals[-1] - vals[0]) * (1 if d == "up" else -1) > 0
    if study.kind == "return_map":
        assert "fixed_points" in t
        r = runs.set_index("run_id")
        assert r["release_t"].notna().all()
        from quadruped import hysteresis
        pairs = hysteresis.return_map_pairs(ev, runs, "body.f")
        first = pairs[pairs["n"] == 0].set_index("run_id")
        # the clamp brought Δ13 near each target before the release, and each map starts there
        assert len(first) == len(runs)
        gap = (first["x"] - r.loc[first.index, "clamp_target_delta_13"]).abs()
        assert (gap < 0.35).all(), gap
        assert tables(tmp_path)["fixed_points"].equals(t["fixed_points"])  # the analysis is deterministic
    html = write_report(tmp_path).read_text()
    # the report: headline, scorecard, figures (each also SVG and PNG), tables, in that order
    pos = [html.index(f"id='{k}'") for k in ("headline", "scorecard", "figures", "tables")]
    assert pos == sorted(pos)
    figs = re.findall(r"href='figures/([^']+)\.svg'", html)
    assert html.count("class='fig'") == len(figs) >= 2 and "<img " not in html   # inline SVG
    assert all((tmp_path / "figures" / f"{f}.{x}").is_file() for f in figs for x in ("svg", "png"))
    score = pd.read_csv(tmp_path / "tables" / "scorecard.csv")
    assert len(score) == 9 + (study.kind == "nested") and score["verdict"].isin(
        ["within tolerance", "outside", "unsettled", "not measured"]).all()
