"""Reports of a study folder: one self-contained HTML file (a headline, the scorecard, the paper's
figures, then the tables), a Markdown summary, and an index of many study folders.

Beside the report: ``figures/NAME.svg`` and ``.png`` for every figure and ``tables/NAME.csv`` for
every table. From Python, ``tables(DIR)`` returns the tables as DataFrames, ``scorecard(DIR)`` the
scorecard (quadruped.scorecard).
"""
from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from cosim.results import ResultsError, ResultStore

from . import clips, figures
from . import html as H
from . import identify_report as ir
from . import headline as hl
from . import scorecard as sc
from . import study_data
from .paper import NOT_MEASURED, QUANTITIES, VERDICTS, parameter_label
from .study.kinds.draft import MOTION_DEFAULT_MAX_S
from . import animation

scorecard = sc.scorecard


# ---- tables ------------------------------------------------------------------------------------

def incomplete_runs(out_dir: str | Path) -> dict[str, str]:
    """The manifest's runs that have parts on disk but are not complete (a deleted or damaged part)."""
    store = ResultStore(out_dir)
    return store.incomplete(store.run_ids())


def paper_vs_ours(runs: pd.DataFrame, t: dict[str, pd.DataFrame],
                  data: study_data.StudyData | None = None) -> pd.DataFrame:
    """Measured values next to the paper's, one row per paper quantity (REFERENCE), with verdicts."""
    if data is None:
        data = study_data.StudyData(Path("."), {}, runs, pd.DataFrame(), pd.DataFrame(),
                            levels=t.get("levels", pd.DataFrame()), transitions=t.get("transitions", pd.DataFrame()),
                            pairs=t.get("return_map_pairs", pd.DataFrame()),
                            fixed_points=t.get("fixed_points", pd.DataFrame()))
        data.has_levels = len(data.levels) > 0
        data.has_map = "fixed_points" in t
    rows = [r for r in sc.score(data) if r.key in {q.key for q in QUANTITIES}]
    return pd.DataFrame([{"quantity": r.quantity, "paper": r.paper, "ours": r.ours, "verdict": r.verdict}
                         for r in rows])


def _study_tables(d: study_data.StudyData) -> dict[str, pd.DataFrame]:
    out: dict[str, pd.DataFrame] = {}
    if not len(d.events) or not len(d.runs):
        return out
    if d.has_levels:
        out["levels"] = d.levels
        out["transitions"] = d.transitions
    if d.has_map:
        out["return_map_pairs"] = d.pairs
        out["fixed_points"] = d.fixed_points
    out["paper_vs_ours"] = paper_vs_ours(d.runs, out, d)
    return out


def study_tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """Levels, transitions, return-map fixed points and the paper-vs-ours table, as DataFrames."""
    return _study_tables(study_data.load(out_dir))


def _gait_table(d: study_data.StudyData) -> pd.DataFrame:
    summ = d.summary
    if len(d.runs) and len(summ):
        keep = [c for c in ("run_id", "status", "reason", "initial_delta_13", "sim_time_s", "mean_speed_m_s")
                if c in d.runs]
        summ = d.runs[keep].merge(summ, on="run_id", how="left")
    return summ


def _tables(d: study_data.StudyData, rows: list[sc.Row] | None = None) -> dict[str, pd.DataFrame]:
    out = {"runs": d.runs}
    if len(d.events):
        out["gait"] = _gait_table(d)
    out.update({k: v for k, v in _study_tables(d).items() if k != "return_map_pairs"})
    if len(d.runs):
        out["scorecard"] = sc.scorecard_frame(rows if rows is not None else sc.score(d))
    return out


def tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """The report's tables as DataFrames with their raw column names (for use from Python):
    runs, gait, levels, transitions, fixed_points, paper_vs_ours and scorecard, as the study has them."""
    return _tables(study_data.load(out_dir))


# ---- human tables: headers with units, for the report and the CSV files -------------------------

_HEADERS = {
    "run_id": "run", "status": "status", "reason": "reason", "initial_delta_13": "initial Δ13 (rad)",
    "sim_time_s": "simulated time (s)", "wall_time_s": "wall time (s)", "mean_speed_m_s": "mean speed (m/s)",
    "distance_m": "distance (m)", "delta_13": "Δ13 (rad)", "spread": "spread (rad)", "converged": "settled",
    "gait": "gait", "landings_limb3": "RH landings", "strides_judged": "strides judged",
    "duty_factor": "duty factor",
    "stride_frequency_hz": "stride frequency (Hz)", "direction": "ramp", "level": "level",
    "settle": "settling level", "t_end": "level ends at (s)", "settled": "settled",
    "delta_before": "Δ13 before (rad)", "delta_after": "Δ13 after (rad)", "jump": "jump (rad)",
    "sense": "Δ13 change", "gait_before": "gait before", "gait_after": "gait after", "slope": "slope P′",
    "slope_se": "σ of slope", "points": "points", "stable": "stable", "ambiguous": "ambiguous",
    "sweep_parameter": "swept parameter", "clamp_target_delta_13": "clamp target Δ13 (rad)",
    "release_t": "released at (s)", "nested_parameter": "body parameter", "nested_value": "body value",
    "quantity": "quantity", "paper": "paper", "ours": "ours", "verdict": "verdict",
}
_RAD = {"initial_delta_13", "delta_13", "spread", "delta_before", "delta_after", "jump", "clamp_target_delta_13"}

#: name: (title, columns to show, in order)
TABLES = {
    "transitions": ("Transitions", ["run_id", "direction", "from_value", "to_value", "at", "delta_before",
                                    "delta_after", "jump", "gait_before", "gait_after"]),
    "fixed_points": ("Fixed points of the return maps", ["value", "delta_13", "slope", "slope_se", "points",
                                                         "stable", "ambiguous", "gait"]),
    "gait": ("Runs and gaits", ["run_id", "initial_delta_13", "sim_time_s", "landings_limb3", "strides_judged",
                                "delta_13", "spread", "converged", "gait", "duty_factor", "stride_frequency_hz",
                                "mean_speed_m_s"]),
    "levels": ("Dwell levels of the ramps", ["run_id", "direction", "initial_delta_13", "level", "settle", "value",
                                             "t_end", "delta_13", "spread", "settled", "gait"]),
    "runs": ("Runs", ["run_id", "status", "direction", "initial_delta_13", "clamp_target_delta_13", "release_t",
                      "nested_parameter", "nested_value", "sim_time_s", "wall_time_s", "distance_m", "reason"]),
}
COLLAPSE_ROWS = 12
#: a one-row table with more columns than this is shown as (column, value) rows
RECORD_COLUMNS = 6


def human_table(name: str, df: pd.DataFrame, sweep: str = "", skip_s: float = 0.0) -> pd.DataFrame:
    """The table as the report shows it: chosen columns, human headers with units; ``skip_s``, the
    study's [analysis] skip, is said where a count starts after it (RH landings after skip_s)."""
    cols = TABLES.get(name, (name, list(df.columns)))[1]
    cols = [c for c in cols if c in df.columns]
    if name == "runs":
        cols += [c for c in df.columns if c.startswith("sweep.")]
        if "nested_parameter" in df and not df["nested_parameter"].fillna("").astype(str).str.len().any():
            cols = [c for c in cols if c not in ("nested_parameter", "nested_value")]
        nested = {str(x) for x in df.get("nested_parameter", pd.Series(dtype=str)).dropna().unique() if x}
        if nested and all(f"sweep.{x}" in df for x in nested):   # the body value is already a sweep.* column
            cols = [c for c in cols if c not in ("nested_parameter", "nested_value")]
        for c in ("direction", "clamp_target_delta_13", "release_t", "nested_value", "initial_delta_13"):
            if c in cols and (df[c].isna() | (df[c].astype(str) == "")).all():
                cols.remove(c)
    out = df[cols].copy()
    if name == "levels" and "settle" in out:
        out["settle"] = out["settle"].map({True: "settling", False: ""})
    label = parameter_label(sweep) if sweep else "value"
    ren = dict(_HEADERS)
    ren.update({"value": label, "from_value": f"from {label}", "to_value": f"to {label}",
                "at": f"transition at {label}"})
    ren.update({c: parameter_label(c[len("sweep."):]) for c in cols if c.startswith("sweep.")})
    if name == "levels":
        ren["settle"] = "level kind"
    if skip_s > 0:
        ren["landings_limb3"] = f"RH landings after {skip_s:g} s"
    return out.rename(columns=ren)


# ---- building a report -------------------------------------------------------------------------

class Report:
    """A study folder's report, built once, written as HTML and/or Markdown."""

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self.d = study_data.load(self.out_dir)
        if not len(self.d.runs):
            raise ResultsError(f"{self.out_dir}: no completed runs (no parts/*/run.json)")
        self.rows = sc.score(self.d)
        self.headline = hl.headline(self.d, self.rows)
        self.tables = _tables(self.d, self.rows)
        self._figs: list[tuple[figures.Figure, dict[str, bytes]]] | None = None
        self.clip = clips.study_clip(self.d)
        self._video: tuple[Path | None, str] | None = None

    def write_assets(self, folder: Path) -> list[tuple[figures.Figure, dict[str, bytes]]]:
        """figures/*.svg|png and tables/*.csv under ``folder``."""
        if self._figs is None:
            self._figs = []
            for f in figures.study_figures(self.d):
                self._figs.append((f, figures.save(f, folder / "figures")))
        tdir = folder / "tables"
        tdir.mkdir(parents=True, exist_ok=True)
        for name, df in self.tables.items():
            if name == "paper_vs_ours":
                continue
            human_table(name, df, self.d.sweep, self.d.skip_s).to_csv(tdir / f"{name}.csv", index=False)
        return self._figs

    def video(self, folder: Path) -> tuple[Path | None, str]:
        """(the clip's video under ``folder``/animation/, or None; why there is none)."""
        if self._video is None:
            if self.clip is None:
                self._video = (None, "no run of this study recorded its motion ([record] motion; on by default "
                                     f"for runs up to {MOTION_DEFAULT_MAX_S:g} s)")
            else:
                try:
                    self._video = (clips.render(self.out_dir, self.clip, folder), "")
                except (animation.AnimationError, OSError, RuntimeError) as e:
                    self._video = (None, f"the animation could not be written: {e}")
        return self._video

    # -- HTML ------------------------------------------------------------------------------------
    def _animation_html(self, folder: Path) -> str:
        path, why = self.video(folder)
        head = "<section id='animation'><h2>The quadruped, animated</h2>"
        if path is None:
            return head + f"<p class='small'>No animation: {html.escape(why)}.</p></section>"
        href = path.relative_to(folder).as_posix()
        return head + clips.player(path, self.clip, "anim-" + self.clip.name, href) + "</section>"

    def _headline_html(self) -> str:
        h = self.headline
        st = h.study
        meta = [("study file", st["file"] or "—"), ("kind", st["kind"] + (f", sweeping {st['swept']}"
                                                                          if st["swept"] else "")),
                ("variant", st["variant"]), ("duration", st["duration"] or "—"), ("git commit", st["git commit"]),
                ("FMUs", st["FMUs"]), ("settling rule", st["analysis"])]
        if st["description"]:
            meta.insert(0, ("question", st["description"]))
        dl = H.definition_list(meta)
        answer = (f"<p class='answer' id='verdict'>{H.verdict_badge(h.verdict_kind)} {html.escape(h.verdict)}</p>"
                  if h.verdict else "")
        find = "".join(f"<li>{html.escape(s)}</li>" for s in h.findings)
        first_warns = bool(h.failed or self.d.incomplete)
        health = "".join(f"<li{' class=warn' if (k > 0 or first_warns) else ''}>{html.escape(s)}</li>"
                         for k, s in enumerate(h.health))
        counts = H.verdict_counts(h.status, VERDICTS)
        return (f"<section class='card' id='headline'><h1>{html.escape(st['name'])}</h1>{answer}"
                f"{dl}<h2>What it found</h2><ul class='findings'>{find}</ul>"
                f"<h2>Run health</h2><ul class='health'>{health}</ul>"
                f"<p class='small'>Scorecard: {counts}</p></section>")

    def _scorecard_html(self) -> str:
        df = sc.scorecard_frame(self.rows)
        order = {v: k for k, v in enumerate(VERDICTS)}
        measured = df[df["verdict"] != NOT_MEASURED]
        nm = df[df["verdict"] == NOT_MEASURED]
        show = pd.concat([measured.iloc[measured["verdict"].map(order).argsort(kind="stable")], nm])
        show = show[["quantity", "paper", "ours", "verdict"]].rename(columns=str.capitalize)
        show = show.rename(columns={"Verdict": "verdict"})
        t = H.table(show, "t score", lambda r: "na" if r["verdict"] == NOT_MEASURED else "")
        tol = "; ".join(f"{q.label}: ± {q.target[1]:g}{(' ' + q.unit) if q.unit else ''}" for q in QUANTITIES
                        if q.target[1])
        return (f"<section id='scorecard'><h2>Scorecard: the paper against ours</h2>{t}"
                f"<p class='small'>Verdicts: <b>within tolerance</b> / <b>outside</b> the paper's value ± its "
                f"tolerance ({html.escape(tol)}); <b>unsettled</b>: Δ13 has not settled by the study's rule, so no "
                f"verdict; <b>not measured</b>: this study's data cannot say. Tolerances: quadruped/paper.py "
                f"TARGETS. CSV: <a href='tables/scorecard.csv'>tables/scorecard.csv</a></p></section>")

    def _figures_html(self, figs) -> str:
        parts = ["<section id='figures'><h2>Figures</h2>"]
        for k, (f, data) in enumerate(figs, 1):
            parts.append(H.figure(f.name, f.title, data["svg"], k, f.paper))
        if not figs:
            parts.append("<p>No figure: the runs recorded no landing.</p>")
        parts.append("</section>")
        return "".join(parts)

    def _tables_html(self) -> str:
        parts = ["<section id='tables'><h2>Tables</h2>"]
        for name in ("transitions", "fixed_points", "gait", "levels", "runs"):
            df = self.tables.get(name)
            if df is None or (not len(df) and name not in ("transitions", "fixed_points")):
                continue
            title = TABLES[name][0]
            if name == "gait":
                # a run's own gait is the model's only for free runs (not ramps, not clamped maps)
                free = set(self.d.free_runs()["run_id"]) if len(self.d.runs) else set()
                df = df[df["run_id"].isin(free)]
                if not len(df):
                    continue
            h = human_table(name, df, self.d.sweep, self.d.skip_s)
            csv = f" <a class='small' href='tables/{name}.csv'>CSV</a>"
            if not len(h):
                parts.append(f"<h3 id='table-{name}'>{title}</h3><p>None detected.{csv}</p>")
                continue
            # a table of one run reads down, not across: a dozen columns do not fit a narrow window
            t = H.record_table(h) if len(h) == 1 and len(h.columns) > RECORD_COLUMNS else H.table(h)
            if len(h) > COLLAPSE_ROWS:
                parts.append(f"<h3 id='table-{name}'>{title}</h3><details><summary>{len(h)} row{'s' if len(h) != 1 else ''}</summary>{t}"
                             f"</details><p>{csv}</p>")
            else:
                parts.append(f"<h3 id='table-{name}'>{title}</h3>{t}<p>{csv}</p>")
        parts.append("</section>")
        return "".join(parts)

    def html(self, folder: Path) -> str:
        figs = self.write_assets(folder)
        versions = self.d.manifest.get("versions", {})
        foot = ("<p class='small'>Written by <code>cosim report</code> from "
                f"<code>{html.escape(str(self.out_dir))}</code>"
                + (("; " + ", ".join(f"{html.escape(k)} {html.escape(str(v))}" for k, v in versions.items()))
                   if isinstance(versions, dict) else "") + ".</p>")
        body = (self._headline_html() + self._animation_html(folder) + self._scorecard_html()
                + self._figures_html(figs) + self._tables_html() + foot)
        return H.page(f"{self.d.name}: cosim report", body)

    # -- Markdown --------------------------------------------------------------------------------
    def markdown(self, folder: Path) -> str:
        figs = self.write_assets(folder)
        h = self.headline
        st = h.study
        lines = [f"# {st['name']}", ""]
        if h.verdict:
            lines += [f"**{h.verdict_kind}**: {h.verdict}", ""]
        if st["description"]:
            lines += [f"*{st['description']}*", ""]
        lines += [f"- study file: `{st['file']}`; kind: {st['kind']}" + (f" ({st['swept']})" if st["swept"] else "")
                  + f"; variant: {st['variant']}" + (f"; duration: {st['duration']}" if st["duration"] else ""),
                  f"- git commit: `{st['git commit']}`", f"- FMUs: {st['FMUs']}",
                  f"- settling rule: {st['analysis']}", "", "## What it found", ""]
        lines += [f"- {s}" for s in h.findings]
        lines += ["", "## Run health", ""] + [f"- {s}" for s in h.health]
        lines += ["", "## Scorecard", "", "| quantity | paper | ours | verdict |", "|---|---|---|---|"]
        for r in sorted(self.rows, key=lambda r: r.verdict == NOT_MEASURED):
            cells = [r.quantity, r.paper, r.ours, f"**{r.verdict}**" if r.verdict != NOT_MEASURED else r.verdict]
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        lines += ["", "## Figures", "", "| # | figure | paper | files |", "|---|---|---|---|"]
        for k, (f, _) in enumerate(figs, 1):
            lines.append(f"| {k} | {f.title} | {f.paper} | [SVG](figures/{f.name}.svg), [PNG](figures/{f.name}.png) |")
        path, why = self.video(folder)
        lines += ["", "## The quadruped, animated", "",
                  f"[{self.clip.caption}]({path.relative_to(folder).as_posix()}) (WebM)" if path else f"No animation: {why}."]
        lines += ["", "Tables as CSV: " + ", ".join(f"[{n}](tables/{n}.csv)" for n in self.tables
                                                     if n != "paper_vs_ours"), ""]
        return "\n".join(lines)


def folder_kind(out_dir: str | Path) -> str:
    """What a results folder holds: 'calibrate' (calibration.json), 'sensitivity' (sensitivity.parquet)
    or 'study' (any other study's runs)."""
    out_dir = Path(out_dir)
    if (out_dir / "calibration.json").is_file():
        return "calibrate"
    if (out_dir / "sensitivity.parquet").is_file():
        return "sensitivity"
    return "study"


#: the report's writer of each folder kind and format: writer(out_dir, folder) -> text, with the figures
#: and tables written under ``folder``
WRITERS = {
    "study": {"html": lambda d, f: Report(d).html(f), "md": lambda d, f: Report(d).markdown(f)},
    "sensitivity": {"html": ir.sensitivity_html, "md": ir.sensitivity_markdown},
    "calibrate": {"html": ir.calibration_html, "md": ir.calibration_markdown},
}


def write_report(out_dir: str | Path, path: str | Path | None = None, format: str = "html") -> Path:
    """Write DIR/report.html (or report.md with ``format="md"``), with figures/ and tables/ beside it,
    by the writer of the folder's kind (WRITERS)."""
    return write_report_verdict(out_dir, path, format)[0]


def write_report_verdict(out_dir: str | Path, path: str | Path | None = None,
                         format: str = "html") -> tuple[Path, str]:
    """write_report, and the report's verdict as one line ("within tolerance: Trot reached and settled
    at ...") for the terminal, so the command that ran a study answers its question too; "" where the
    folder's kind has none (sensitivity, calibrate) or the study reached no verdict."""
    out_dir = Path(out_dir)
    if format not in ("html", "md"):
        raise ValueError(f"report format {format!r}: choose html or md")
    path = Path(path) if path else out_dir / f"report.{format}"
    path.parent.mkdir(parents=True, exist_ok=True)
    kind = folder_kind(out_dir)
    if kind != "study":
        path.write_text(WRITERS[kind][format](out_dir, path.parent), encoding="utf-8")
        return path, ""
    rep = Report(out_dir)
    path.write_text(rep.html(path.parent) if format == "html" else rep.markdown(path.parent), encoding="utf-8")
    h = rep.headline
    return path, (f"{h.verdict_kind}: {h.verdict}" if h.verdict else "")


# ---- many studies: an index --------------------------------------------------------------------

def study_folders(root: str | Path) -> list[Path]:
    """The study folders (with a manifest.json) directly under ``root``, by name."""
    root = Path(root)
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "manifest.json").is_file())


def write_index(root: str | Path, path: str | Path | None = None, format: str = "html",
                errors: list | None = None) -> Path:
    """Write every study folder's report under ``root`` and ROOT/index.html linking them with their
    headlines and scorecard status. A folder whose report cannot be written is listed with why (and
    appended to ``errors`` as (folder, why))."""
    root = Path(root)
    path = Path(path) if path else root / ("index.html" if format == "html" else "index.md")
    entries = []
    for folder in study_folders(root):
        try:
            rep = Report(folder)
            target = folder / f"report.{format}"
            target.write_text(rep.html(folder) if format == "html" else rep.markdown(folder), encoding="utf-8")
            entries.append((folder, target, rep.headline, rep.rows, None))
        except Exception as e:  # one broken folder must not hide the others
            entries.append((folder, None, None, None, f"{type(e).__name__}: {e}"))
            if errors is not None:
                errors.append((folder, str(e)))
    if format == "md":
        lines = [f"# Studies in {root}", ""]
        for folder, target, h, rows, err in entries:
            if err:
                lines += [f"## {folder.name}", "", f"- no report: {err}", ""]
                continue
            counts = ", ".join(f"{h.status[v]} {v}" for v in VERDICTS if h.status.get(v))
            lines += [f"## [{h.study['name']}]({target.relative_to(path.parent).as_posix()})", "",
                      f"- {h.study['kind']}, {h.study['variant']}; {h.health[0]}; scorecard: {counts}", ""]
            lines += [f"- {s}" for s in h.findings] + [""]
        path.write_text("\n".join(lines), encoding="utf-8")
        return path
    cards = [f"<h1>Studies in {html.escape(str(root))}</h1><p class='small'>{len(entries)} study folder(s); each "
             f"links to its report.</p>"]
    for folder, target, h, rows, err in entries:
        if err:
            cards.append(f"<section class='card study'><h2>{html.escape(folder.name)}</h2>"
                         f"<p class='warn'>No report: {html.escape(err)}</p></section>")
            continue
        rel = target.relative_to(path.parent).as_posix()
        counts = H.verdict_counts(h.status, VERDICTS)
        measured = [r for r in rows if r.verdict != NOT_MEASURED]
        score = "".join(f"<li>{H.verdict_badge(r.verdict)} {html.escape(r.quantity)}: {html.escape(r.ours)}</li>"
                        for r in measured)
        find = "".join(f"<li>{html.escape(s)}</li>" for s in h.findings)
        cards.append(f"<section class='card study'><h2><a href='{html.escape(rel)}'>{html.escape(h.study['name'])}"
                     f"</a> <span class='small'>{html.escape(h.study['kind'])}, {html.escape(h.study['variant'])}; "
                     f"<code>{html.escape(h.study['file'])}</code></span></h2>"
                     f"<p class='small'>{html.escape('; '.join(h.health[:1]))}. Scorecard: {counts}</p>"
                     f"<ul class='findings'>{find}</ul>"
                     + (f"<details><summary>measured quantities</summary><ul>{score}</ul></details>" if score else "")
                     + "</section>")
    path.write_text(H.page(f"cosim studies in {root}", "".join(cards)), encoding="utf-8")
    return path
