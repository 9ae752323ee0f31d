"""The report a researcher shows a colleague: headline first, the scorecard with verdicts and numbers,
the paper's figures (also as SVG and PNG), human tables (also as CSV), a Markdown summary, and an
index of many studies. The verdict rules are tested on made-up data; the rest on real quick runs."""
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadruped import paper
from quadruped.analysis import gait_label
from quadruped import headline as hl
from quadruped import scorecard as sc
from quadruped import study_data
from quadruped.cli import main
from quadruped.report import _tables as tables_of, human_table, tables, write_report

from report_data import quick_results


@pytest.fixture(scope="module")
def trot(tmp_path_factory):
    return quick_results("trot", tmp_path_factory)


@pytest.fixture(scope="module")
def fig7(tmp_path_factory):
    return quick_results("fig7_return_maps", tmp_path_factory)


# ---- the verdicts, on made-up data --------------------------------------------------------

def data(runs=None, events=None, summary=None, levels=None, transitions=None, fixed_points=None, pairs=None,
         analysis=None):
    d = study_data.StudyData(Path("x"), {"analysis": analysis or {"n_strides": 10, "tol_rad": 0.05, "skip_s": 0.0}},
                             runs if runs is not None else pd.DataFrame(),
                             events if events is not None else pd.DataFrame(),
                             summary if summary is not None else pd.DataFrame())
    if levels is not None:
        d.levels, d.has_levels = levels, True
        d.transitions = transitions if transitions is not None else pd.DataFrame()
    if fixed_points is not None:
        d.fixed_points, d.pairs, d.has_map = fixed_points, pairs, True
    return d


def rows_by_key(d):
    return {r.key: r for r in sc.score(d)}


def single_run(delta13, initial=3.1, rid="r1", duration=30.0, status="ok", reason="completed"):
    """A free run whose RH landings follow ``delta13`` (one landing every 0.4 s), the other limbs landing with
    it in a symmetric gait (Δ12 = Δ34 = π, every duty factor 0.75)."""
    t = np.arange(len(delta13)) * 0.4 + 0.4
    ev = pd.concat([pd.DataFrame({"run_id": rid, "limb": limb, "t": t + lag, "delta_13": delta13,
                                  "delta_12": np.pi, "delta_34": np.pi,
                                  "t_prev_land": t + lag - 0.4, "t_prev_liftoff": t + lag - 0.1})
                    for limb, lag in ((1, 0.0), (2, 0.2), (3, 0.0), (4, 0.2))], ignore_index=True)
    runs = pd.DataFrame([{"run_id": rid, "status": status, "reason": reason, "initial_delta_13": initial,
                          "sim_time_s": duration, "sweep_parameter": "", "clamp_target_delta_13": None}])
    return runs, ev, study_data.judged_summary(ev, 10, 0.05, 0.0)


def test_a_settled_trot_is_within_tolerance_with_its_number():
    runs, ev, summ = single_run(np.r_[np.linspace(2.8, 3.09, 20), np.full(15, 3.09)])
    r = rows_by_key(data(runs, ev, summ))
    assert r["trot_delta_13"].verdict == paper.WITHIN and "3.09" in r["trot_delta_13"].ours
    assert r["walk_delta_13"].verdict == paper.NOT_MEASURED
    h = hl.headline(data(runs, ev, summ))
    assert any("settles at Δ13 = 3.090 rad (spread 0.000 rad over the last 10 RH strides): trot (paper 3.1)" in s
               for s in h.findings), h.findings


def test_an_unsettled_run_is_unsettled_with_value_and_spread_not_not_observed():
    x = 3.128 + 0.08 * np.sin(np.arange(30))          # wanders ±0.08 rad: not within 0.05 of its mean
    runs, ev, summ = single_run(x, duration=6.0)
    d = data(runs, ev, summ)
    r = rows_by_key(d)["trot_delta_13"]
    assert r.verdict == paper.UNSETTLED
    assert re.search(r"3\.1\d\d rad, not yet settled after 6 s \(spread 0\.0\d+ rad over the last 10 strides\)",
                     r.ours), r.ours
    assert "not observed" not in " ".join(x.ours for x in sc.score(d))


@pytest.mark.parametrize("case", ["within", "outside", "left its gait", "too short", "wanders", "fell"])
def test_the_verdict_answers_the_question_in_words(case):
    """The first line of a single run's report: the gait reached and its settled Δ13 against the paper's
    value ± tolerance, or why there is no verdict."""
    settle = lambda end: np.r_[np.linspace(2.9, end, 20), np.full(15, end)]   # noqa: E731
    runs, ev, summ = {
        "within": lambda: single_run(settle(3.09)),
        "outside": lambda: single_run(settle(3.40)),
        "left its gait": lambda: single_run(settle(3.09), initial=2.7),
        "too short": lambda: single_run(np.full(8, 3.12), duration=3.4),
        "wanders": lambda: single_run(3.128 + 0.08 * np.sin(np.arange(30)), duration=12.0),
        "fell": lambda: single_run(np.full(12, 3.1), status="failed", reason="fall: body height 0.04 m at t = 5 s"),
    }[case]()
    h = hl.headline(data(runs, ev, summ))
    expected = {
        "within": (paper.WITHIN, "Trot reached and settled at Δ13 = 3.090 rad (spread 0.000 rad over the last 10 RH "
                                 "strides), within the paper's 3.1 ± 0.15 rad."),
        "outside": (paper.OUTSIDE, "Trot reached and settled at Δ13 = 3.400 rad (spread 0.000 rad over the last 10 "
                                   "RH strides), 0.30 rad above, outside the paper's 3.1 ± 0.15 rad."),
        "left its gait": (paper.WITHIN, "Trot reached and settled at Δ13 = 3.090 rad (spread 0.000 rad over the last "
                                        "10 RH strides), having started at the paper's walk (Δ13₀ = 2.70), within the "
                                        "paper's 3.1 ± 0.15 rad."),
        "too short": (paper.UNSETTLED, "Not settled after 3.4 s (only 8 RH landings after 0 s, the rule needs 10): "
                                       "Δ13 ≈ 3.120 rad, near the paper's trot (3.1); no verdict."),
        "wanders": (paper.UNSETTLED, None),
        "fell": (hl.FELL, "The run ended early, at t = 30 s: fall: body height 0.04 m at t = 5 s."),
    }[case]
    assert h.verdict_kind == expected[0], h.verdict
    if expected[1]:
        assert h.verdict == expected[1]
    else:
        assert re.fullmatch(r"Not settled after 12 s \(spread 0\.0[5-9]\d rad over the last 10 RH strides, the rule "
                            r"allows 0\.05\): Δ13 ≈ 3\.1\d\d rad, near the paper's trot \(3\.1\); no verdict\.",
                            h.verdict), h.verdict


def test_a_short_run_has_its_numbers_in_the_table_as_in_the_headline():
    """Fewer RH landings than the rule needs: the gait table still gives Δ13 and the spread over those there
    are, the strides judged, and the headline quotes the same numbers."""
    runs, ev, summ = single_run(np.r_[3.05, 3.10, 3.15, 3.12, 3.11, 3.13, 3.12, 3.14], duration=3.4)
    d = data(runs, ev, summ)
    s = summ.iloc[0]
    assert not s["converged"] and s["gait"] == "unsettled" and s["strides_judged"] == 8 == s["landings_limb3"]
    assert s["delta_13"] == pytest.approx(3.1149, abs=1e-3) and s["spread"] == pytest.approx(0.0649, abs=1e-3)
    h = human_table("gait", tables_of(d)["gait"], skip_s=3.0)
    assert h["Δ13 (rad)"].iloc[0] == s["delta_13"] and h["spread (rad)"].iloc[0] == s["spread"]
    assert h["RH landings after 3 s"].iloc[0] == 8 and h["strides judged"].iloc[0] == 8
    head = hl.headline(d)
    assert f"Δ13 ≈ {s['delta_13']:.3f} rad" in head.verdict
    assert any(f"reaches Δ13 {s['delta_13']:.3f} rad" in x and f"spread {s['spread']:.3f} rad" in x
               for x in head.findings), head.findings


def test_a_start_that_leaves_its_gait_is_outside():
    runs, ev, summ = single_run(np.r_[np.linspace(2.7, 3.09, 20), np.full(15, 3.09)], initial=2.7)
    r = rows_by_key(data(runs, ev, summ))
    assert r["walk_delta_13"].verdict == paper.OUTSIDE and "2.70" in r["walk_delta_13"].ours \
        and "3.09" in r["walk_delta_13"].ours
    assert r["trot_delta_13"].verdict == paper.WITHIN


def ramp(values, d13, direction, rid, settled=True):
    return pd.DataFrame({"run_id": rid, "direction": direction, "initial_delta_13": 3.1,
                         "level": range(len(values)), "settle": False, "value": values, "t_end": 8.0,
                         "delta_13": d13, "spread": 0.02, "settled": settled,
                         "gait": [gait_label(x) for x in d13]})


def f_ramps(up_jump_at=None, down_jump_at=None, settled=True):
    f = np.round(np.arange(2.0, 3.21, 0.1), 6)
    up = np.where(f < (up_jump_at or 9), 3.1, 2.7)
    dn = np.where(f[::-1] > (down_jump_at or -9), 2.7, 3.1)
    lv = pd.concat([ramp(f, up, "up", "u", settled), ramp(f[::-1], dn, "down", "d", settled)], ignore_index=True)
    runs = pd.DataFrame([{"run_id": "u", "status": "ok", "direction": "up", "sweep_parameter": "body.f",
                          "initial_delta_13": 3.1, "nested_parameter": ""},
                         {"run_id": "d", "status": "ok", "direction": "down", "sweep_parameter": "body.f",
                          "initial_delta_13": 3.1, "nested_parameter": ""}])
    from quadruped.hysteresis import detect_transitions
    return data(runs, levels=lv, transitions=detect_transitions(lv))


def test_transitions_near_the_paper_are_within_far_ones_outside_missing_ones_outside():
    r = rows_by_key(f_ramps(up_jump_at=2.95, down_jump_at=2.25))  # each jump stays 3 levels (2.95: 3.0..3.2)
    assert r["trot_to_walk_f"].verdict == paper.WITHIN and "f ≈ 2.95" in r["trot_to_walk_f"].ours
    assert r["walk_to_trot_f"].verdict == paper.WITHIN and "f ≈ 2.2" in r["walk_to_trot_f"].ours
    assert r["trot_delta_13"].verdict == paper.WITHIN and r["walk_delta_13"].verdict == paper.WITHIN
    r = rows_by_key(f_ramps(up_jump_at=2.45))
    assert r["trot_to_walk_f"].verdict == paper.OUTSIDE and "f ≈ 2.4" in r["trot_to_walk_f"].ours
    assert r["walk_to_trot_f"].verdict == paper.OUTSIDE and "no walk → trot jump" in r["walk_to_trot_f"].ours
    h = hl.headline(f_ramps(up_jump_at=2.95, down_jump_at=2.25))
    assert any(s.startswith("Trot → walk at f ≈ 2.95") and "on the up ramp (paper 3.0)" in s for s in h.findings)


def test_unsettled_levels_make_an_unsettled_transition_verdict():
    r = rows_by_key(f_ramps(settled=False))
    assert r["trot_to_walk_f"].verdict == paper.UNSETTLED and "did not settle" in r["trot_to_walk_f"].ours


def test_stability_against_the_papers_ranges():
    fps = pd.DataFrame([{"value": 2.3, "delta_13": 3.1, "slope": 0.2, "slope_se": 0.05, "points": 20,
                         "stable": True, "ambiguous": False, "gait": "trot"},
                        {"value": 3.2, "delta_13": 2.7, "slope": 0.4, "slope_se": 0.05, "points": 20,
                         "stable": True, "ambiguous": False, "gait": "walk"}])
    pairs = pd.DataFrame({"value": [2.3, 3.2], "x": [3.0, 2.6], "y": [3.05, 2.65]})
    runs = pd.DataFrame([{"run_id": "a", "status": "ok", "sweep.body.f": 2.3, "clamp_target_delta_13": 3.0}])
    r = rows_by_key(data(runs, fixed_points=fps, pairs=pairs))
    assert r["trot_stable_f"].verdict == paper.WITHIN and "stable at f = 2.3" in r["trot_stable_f"].ours
    # the paper's walk is stable at 2.33-3.2: none at 2.3 agrees (2.3 is within 0.1 of the bound), 3.2 does
    assert r["walk_stable_f"].verdict == paper.WITHIN
    fps.loc[0, "stable"] = False        # trot unstable at f = 2.3: the paper has it stable there
    r = rows_by_key(data(runs, fixed_points=fps, pairs=pairs))
    assert r["trot_stable_f"].verdict == paper.OUTSIDE and "the paper differs at f = 2.3" in r["trot_stable_f"].ours


def test_every_paper_quantity_has_a_target_and_a_row():
    # each quantity's key names the target of its own statement: the numbers the paper states are the
    # target's (a mismatched pairing of labels and keys in paper.QUANTITIES fails here)
    assert sorted(q.key for q in paper.QUANTITIES) == sorted(paper.TARGETS)
    for q in paper.QUANTITIES:
        value = q.target[0]
        stated = [float(x) for x in re.findall(r"\d+(?:\.\d+)?", q.paper)]
        if stated:
            assert stated == (list(value) if isinstance(value, tuple) else [value]), q
        else:  # "barely changes": the target bounds the change, from 0
            assert q.key == "pace_f_change" and value == 0.0, q
    rows = sc.score(data())
    assert [(r.quantity, r.paper) for r in rows] == paper.REFERENCE
    assert [r.key for r in rows] == [q.key for q in paper.QUANTITIES]
    assert {r.verdict for r in rows} == {paper.NOT_MEASURED}


# ---- the report of a real quick run ---------------------------------------------------------

def inline_svgs(html):
    return re.findall(r"<svg [^>]*class='fig'[^>]*>", html)


def test_report_order_headline_scorecard_figures_tables(trot):
    html = write_report(trot).read_text()
    pos = [html.index(f"id='{k}'") for k in ("headline", "animation", "scorecard", "figures", "tables")]
    assert pos == sorted(pos)
    head = html[pos[0]:pos[1]]
    for s in ("trot", "studies/trot.toml", "single", "quick", "git commit", "PhaseResetCPG.fmu", "1 run: 1 ok, 0 failed"):
        assert s in head, s
    # the question is the variant's, with its duration as configured
    assert "does Δ13 settle, and at the paper&#x27;s trot?" in head and "30 s" not in head
    assert re.search(r"<dt>duration</dt><dd>10 s</dd>", head)
    # the quick trot is long enough for its settling rule: the card opens with the verdict, its numbers the table's
    g = tables(trot)["gait"].iloc[0]
    assert g["converged"] and g["gait"] == "trot" and g["strides_judged"] == 10 and g["landings_limb3"] >= 10
    verdict = re.search(r"<p class='answer' id='verdict'>(.*?)</p>", head).group(1)
    assert "within tolerance" in verdict
    assert (f"Trot reached and settled at Δ13 = {g['delta_13']:.3f} rad (spread {g['spread']:.3f} rad over the "
            f"last 10 RH strides), within the paper&#x27;s 3.1 ± 0.15 rad.") in verdict, verdict
    assert head.index("id='verdict'") < head.index("question")      # the answer before the details
    score = html[pos[2]:pos[3]]
    row = re.search(r"<tr><td>Trot Δ13</td>.*?</tr>", score).group(0)
    assert "within tolerance" in row and f"{g['delta_13']:.3f} rad" in row, row
    # figures inline as SVG (their text scales), the PNG only as a file
    assert len(inline_svgs(html)) >= 2 and "data:image/png" not in html and "<img " not in html


def test_tables_have_human_headers_and_csv_files(trot):
    html = write_report(trot).read_text()
    headers = re.findall(r"<th>([^<]*)</th>", html)
    for h in ("Δ13 (rad)", "spread (rad)", "simulated time (s)", "RH landings after 3 s", "strides judged", "run"):
        assert h in headers, (h, headers)
    for raw in ("run_id", "sim_time_s", "landings_limb3", "delta_13", "mean_speed_m_s"):
        assert raw not in headers
    for name in ("scorecard", "gait", "runs"):
        df = pd.read_csv(trot / "tables" / f"{name}.csv")
        assert len(df) >= 1
    gait = pd.read_csv(trot / "tables" / "gait.csv")
    assert {"run", "Δ13 (rad)", "spread (rad)", "RH landings after 3 s", "strides judged"} <= set(gait.columns)
    assert gait[["Δ13 (rad)", "spread (rad)"]].notna().all().all()     # filled, as the headline quotes them
    # one run's table reads down: a (column, value) row each, so that it fits a narrow window
    assert "<table class='t record'>" in html
    assert gait["run"].iloc[0] == tables(trot)["runs"]["run_id"].iloc[0]     # full ids in the CSV
    score = pd.read_csv(trot / "tables" / "scorecard.csv")
    assert list(score.columns[:4]) == ["quantity", "paper", "ours", "verdict"] and len(score) == 9


def test_every_figure_is_also_svg_and_png(trot):
    html = write_report(trot).read_text()
    names = re.findall(r"href='figures/([^']+)\.svg'", html)
    assert len(names) == len(inline_svgs(html)) >= 2
    # several SVGs on one page share no id: each figure's are prefixed with its number
    ids = re.findall(r'\bid="([^"]+)"', html)
    assert len(ids) == len(set(ids)) > 50
    refs = set(re.findall(r'(?:href="#|url\(#)([^")]+)', html))
    assert refs and refs <= set(ids)
    for tag in inline_svgs(html):   # sized by the page, never wider than drawn
        assert "viewBox=" in tag and " width=" not in tag and "max-width:" in tag, tag
    for n in names:
        svg = (trot / "figures" / f"{n}.svg").read_text()
        png = (trot / "figures" / f"{n}.png").read_bytes()
        assert svg.lstrip().startswith("<?xml") and "<svg" in svg
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        w = int.from_bytes(png[16:20], "big")
        assert 600 <= w <= 1280, (n, w)          # readable, and no wider than the page


def test_long_tables_collapse(trot, monkeypatch):
    import quadruped.report as report
    monkeypatch.setattr(report, "COLLAPSE_ROWS", 0)
    html = write_report(trot, trot / "collapsed.html").read_text()
    assert html.count("<details>") >= 2 and "<summary>1 row</summary>" in html


def test_human_table_names_the_swept_parameter():
    lv = pd.DataFrame([{"run_id": "a" * 16, "direction": "up", "level": 1, "settle": False, "value": 2.0,
                        "t_end": 8.0, "delta_13": 3.1, "spread": 0.01, "settled": True, "gait": "trot"}])
    h = human_table("levels", lv, "body.f")
    assert "waist stiffness f (Hz)" in h.columns and "Δ13 (rad)" in h.columns and "value" not in h.columns


def test_cli_markdown_summary(trot, capsys):
    assert main(["report", str(trot), "--format", "md"]) == 0
    md = (trot / "report.md").read_text()
    assert md.startswith("# trot") and "## Scorecard" in md and "| quantity | paper | ours | verdict |" in md
    assert "## Figures" in md and "figures/delta13_vs_time.svg" in md
    assert md.splitlines()[2].startswith("**within tolerance**: Trot reached and settled at Δ13 = ")
    assert "](animation/run_end.webm) (WebM)" in md
    for link in re.findall(r"\]\(((?:figures|tables)/[^)]+)\)", md):
        assert (trot / link).is_file(), link


def test_cli_index_of_many_studies(trot, fig7, capsys):
    root = trot.parent
    assert fig7.parent == root
    (root / "not_a_study").mkdir(exist_ok=True)
    assert main(["report", str(root)]) == 0
    index = (root / "index.html").read_text()
    out = capsys.readouterr().out
    assert str(root / "index.html") in out
    for name in ("trot", "fig7_return_maps"):
        assert f"href='{name}/report.html'" in index and (root / name / "report.html").is_file()
    assert "not_a_study" not in index
    assert "within tolerance" in index and "not measured" in index   # the quick trot settles
    assert index.count("class='card study'") == len([p for p in root.iterdir() if (p / "manifest.json").is_file()])
    assert main(["report", str(root), "--format", "md"]) == 0
    md = (root / "index.md").read_text()
    assert "## [trot](trot/report.md)" in md and (root / "trot" / "report.md").is_file()


def test_index_lists_a_broken_study_folder_and_reports_the_others(trot, tmp_path, capsys):
    import shutil
    root = tmp_path / "results"
    shutil.copytree(trot, root / "trot")
    (root / "broken").mkdir()
    (root / "broken" / "manifest.json").write_text("{ not json")
    assert main(["report", str(root)]) == 3  # written, but without one folder: the exit code of a partial report
    index = (root / "index.html").read_text()
    err = capsys.readouterr().err
    assert "broken" in err and "no report" in err
    assert "No report:" in index and "href='trot/report.html'" in index
    # the empty folder and the broken manifest alone are still clear errors
    assert main(["report", str(root / "broken")]) == 2


def test_return_map_report_marks_fixed_points(fig7):
    html = write_report(fig7).read_text()
    assert "Fig. 7a" in html and (fig7 / "figures" / "fig7a_return_maps.svg").is_file()
    t = tables(fig7)
    assert "fixed_points" in t and len(t["paper_vs_ours"]) == 9 and "verdict" in t["scorecard"]
    assert "Fixed points of the return maps" in html
