"""`cosim reproduce`: the paper's Figs. 5-8 studies in one go, and one report whose first table is the
scorecard against the paper (every quantity, from every study that measures it).

``setting`` (a TOML file of ``[UNIT.parameters]`` tables, e.g. a calibration's best.toml) is laid
over every study: the merged study files are written to OUT/studies/ and run from there, so each
folder's manifest names the file that made it (``cosim status`` replans from it).
"""
from __future__ import annotations

import copy
import html
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .paper import GAIT_DELTA_13, NOT_MEASURED, QUANTITIES, VERDICTS
from .paths import project_root
from .study import StudyError, deep_merge, parse_study

#: the studies of the paper's figures, in the paper's order
STUDIES = ("fig5_waist_stiffness", "fig6_duty_factor", "fig7_return_maps", "fig8_body_parameters")


def studies_dir() -> Path:
    root = project_root()
    return (root if root else Path.cwd()) / "studies"


def read_setting(path: Path) -> dict:
    """A setting file: only [UNIT.parameters] tables (what a calibration's best.toml holds)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StudyError(path, "", "setting file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(path, "", f"not valid TOML: {e}") from None
    for unit, t in data.items():
        if not isinstance(t, dict) or set(t) != {"parameters"} or not isinstance(t["parameters"], dict):
            raise StudyError(path, unit, "a setting holds only [UNIT.parameters] tables (like a calibration's "
                                         "best.toml)")
    return data


def merged_study(src: Path, setting: dict, dest: Path) -> Path:
    """``src`` with the setting's parameters laid over it (the setting wins), written to ``dest``;
    relative FMU paths are made absolute so that the copy runs from anywhere."""
    import tomli_w
    _, _, data = parse_study(src)
    data = copy.deepcopy(data)
    for unit, t in data.get("units", {}).items():
        if isinstance(t, dict) and t.get("fmu", "").endswith(".fmu") and not Path(t["fmu"]).is_absolute():
            t["fmu"] = str((src.parent / t["fmu"]).resolve())
    for name, t in data.items():
        if isinstance(t, dict) and t.get("fmu", "").endswith(".fmu") and not Path(t["fmu"]).is_absolute():
            t["fmu"] = str((src.parent / t["fmu"]).resolve())
    data = deep_merge(data, setting)
    q = data.get("quick", {})  # the quick variant must not undo the setting
    for unit, t in setting.items():
        if isinstance(q.get(unit), dict) and isinstance(q[unit].get("parameters"), dict):
            for k in t["parameters"]:
                q[unit]["parameters"].pop(k, None)
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(f"# {src.name} with the setting laid over it (cosim reproduce --setting)\n"
                    + tomli_w.dumps(data), encoding="utf-8")
    return dest


@dataclass
class StudyResult:
    name: str
    folder: Path
    total: int
    ok: int
    failed: int
    wall_s: float


def study_files(out: Path, setting: Path | None) -> list[Path]:
    srcs = [studies_dir() / f"{n}.toml" for n in STUDIES]
    for s in srcs:
        if not s.is_file():
            raise StudyError(s, "", "a study of the reproduction is missing (run from a checkout of the project)")
    if setting is None:
        return srcs
    data = read_setting(setting)
    return [merged_study(s, data, out / "studies" / s.name) for s in srcs]


def reproduce(out: Path, quick: bool = False, setting: Path | None = None, stream=None,
              **run_kw) -> list[StudyResult]:
    """Validate every study first (nothing runs if one is bad), then run them one after another."""
    from .runs import print_warnings, run_study_outcome, validate
    from .study import load_study
    stream = stream or sys.stderr
    files = study_files(out, setting)
    studies = [load_study(f, quick=quick) for f in files]
    for s in studies:
        print_warnings(s, stream)
        validate(s)
    results = []
    for s, f in zip(studies, files):
        stream.write(f"reproduce: {s.name} ({len(s.runs())} runs{', quick' if quick else ''})\n")
        t0 = time.monotonic()
        res = run_study_outcome(s, out / s.name, **run_kw)
        results.append(StudyResult(s.name, out / s.name, res.total, res.ok, res.failed, time.monotonic() - t0))
    return results


def combined_scorecard(folders: list[Path]) -> pd.DataFrame:
    """One row per paper quantity and study that measures it (in REFERENCE's order); a quantity no
    study measures gets one 'not measured' row."""
    from cosim.errors import ResultsError
    from . import scorecard as sc
    rows = []
    cards = {}
    for f in folders:
        try:
            cards[f.name] = sc.scorecard(f)
        except ResultsError:  # a folder that is not (yet) a study's: no row of its own
            continue
    for q in QUANTITIES:
        got = [(name, r) for name, card in cards.items() for _, r in card[card["key"] == q.key].iterrows()
               if r["verdict"] != NOT_MEASURED]
        if not got:
            rows.append({"quantity": q.label, "paper": q.paper, "ours": "— (no study measured it)",
                         "verdict": NOT_MEASURED, "study": "", "key": q.key})
        for name, r in got:
            rows.append({"quantity": q.label, "paper": q.paper, "ours": r["ours"], "verdict": r["verdict"],
                         "study": name, "key": q.key})
    return pd.DataFrame(rows, columns=["quantity", "paper", "ours", "verdict", "study", "key"])


def gaits_html(out: Path, folders: list[Path]) -> str:
    """The paper's three gaits side by side: for each, the stretch of the reproduced studies that holds it
    best (quadruped.clips.gait_clips), animated; a gait no run held is said so."""
    from . import animation, clips
    cells = []
    for gait, found in clips.gait_clips(folders).items():
        head = f"<h3>{html.escape(gait.capitalize())} <span class='small'>(paper Δ13 = {GAIT_DELTA_13[gait]} rad)</span></h3>"
        if found is None:
            cells.append(f"<div class='gait'>{head}<p class='small'>No settled {gait} in these studies' runs (or none "
                         f"recorded its motion).</p></div>")
            continue
        folder, clip = found
        try:
            path = clips.render(folder, clip, out)
        except (animation.AnimationError, OSError, RuntimeError) as e:
            cells.append(f"<div class='gait'>{head}<p class='small'>The animation could not be written: "
                         f"{html.escape(str(e))}.</p></div>")
            continue
        cells.append(f"<div class='gait'>{head}"
                     + clips.player(path, clip, f"gait-{gait}", path.relative_to(out).as_posix()) + "</div>")
    return ("<section id='gaits'><h2>The gaits, side by side</h2><div class='gaits'>" + "".join(cells)
            + "</div></section>")


def write_reproduction_report(out: Path, results: list[StudyResult], quick: bool, setting: Path | None) -> Path:
    """OUT/report.html: the combined scorecard first, then each study's report (and OUT/index.html)."""
    from . import html as H
    from .report import write_index, write_report
    for r in results:
        write_report(r.folder)
    write_index(out)
    card = combined_scorecard([r.folder for r in results])
    card.drop(columns=["key"]).to_csv(out / "scorecard.csv", index=False)
    counts = H.verdict_counts({v: int((card["verdict"] == v).sum()) for v in VERDICTS}, VERDICTS)
    show = card.drop(columns=["key"]).rename(columns={"quantity": "Quantity", "paper": "Paper", "ours": "Ours",
                                                      "study": "Study"})
    runs = "".join(f"<li><a href='{html.escape(r.name)}/report.html'>{html.escape(r.name)}</a>: {r.ok} of "
                   f"{r.total} runs ok" + (f", {r.failed} failed" if r.failed else "")
                   + f" ({r.wall_s / 60:.1f} min this time)</li>" for r in results)
    what = (f"the studies' [quick] variants" if quick else "the full studies") + (
        f", with the setting <code>{html.escape(str(setting))}</code> laid over each" if setting else "")
    body = (f"<section class='card' id='headline'><h1>Reproduction of Aoi, Yamashita &amp; Tsuchiya (2011), "
            f"Figs. 5–8</h1><p>{what}.</p><p class='small'>Scorecard: {counts}</p></section>"
            f"<section id='scorecard'><h2>Scorecard: the paper against ours</h2>"
            f"{H.table(show, 't score')}<p class='small'>One row per quantity and study that measures it; "
            f"verdicts and tolerances as in each study's report (quadruped/paper.py TARGETS). CSV: "
            f"<a href='scorecard.csv'>scorecard.csv</a></p></section>"
            + gaits_html(out, [r.folder for r in results]) +
            f"<section id='studies'><h2>Studies</h2><ul>{runs}</ul><p>All the studies' headlines: "
            f"<a href='index.html'>index.html</a>.</p></section>")
    path = out / "report.html"
    path.write_text(H.page("Reproduction: cosim report", body), encoding="utf-8")
    return path
