"""Reports of the identify kinds: a sensitivity folder's μ*/σ ranking (table and figures), a
calibration folder's card (best parameters, targets wanted against measured, score history,
optuna's parameter importances, the best.toml snippet), as HTML and as Markdown. Written by
quadruped.report.write_report, which picks the writer by the folder's kind; the page's pieces are
quadruped.html's, the verdicts quadruped.paper's."""
from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.errors import ResultsError

from . import figures
from . import html as H
from .paper import NOT_MEASURED, OUTSIDE, UNSETTLED, WITHIN


def _figures_html(figs: list[figures.Figure], folder: Path) -> list[str]:
    """Each figure saved under folder/figures/ and shown with its caption."""
    return [H.figure(f.name, f.title, figures.save(f, folder / "figures")["svg"], k) for k, f in enumerate(figs, 1)]


# ---------------------------------------------------------------- sensitivity

def sensitivity_tables(out_dir: Path) -> dict[str, pd.DataFrame]:
    table = pd.read_parquet(out_dir / "sensitivity.parquet")
    samples = pd.read_parquet(out_dir / "samples.parquet")
    return {"sensitivity": table, "samples": samples}


def _morris_figures(table: pd.DataFrame) -> list[figures.Figure]:
    out = []
    metrics = list(dict.fromkeys(table["metric"]))
    if "mu_star" in table:
        # which parameter moves which metric: μ* normalised by the metric's largest μ*
        piv = table.pivot(index="parameter", columns="metric", values="mu_star")[metrics]
        order = (piv / piv.max()).fillna(0).max(axis=1).sort_values(ascending=True).index
        piv = piv.loc[order]
        norm = piv / piv.max()
        fig, ax = figures.new_figure(figsize=(1.6 + 1.1 * len(metrics), 0.8 + 0.32 * len(piv)))
        im = ax.imshow(norm.to_numpy(dtype=float), aspect="auto", cmap="viridis", vmin=0, vmax=1)
        ax.set_yticks(range(len(piv)), list(piv.index))
        ax.set_xticks(range(len(metrics)), metrics, rotation=30, ha="right")
        for i in range(len(piv)):
            for j in range(len(metrics)):
                v = norm.iat[i, j]
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7,
                            color="w" if v < 0.6 else "k")
        fig.colorbar(im, ax=ax, label="μ* / max μ* of the metric")
        ax.set_title("Which parameter moves which metric (Morris μ*)")
        out.append(figures.Figure("sensitivity_matrix", "Morris μ* of every parameter on every metric, each "
                                  "column normalised by its largest μ* (1: the strongest parameter of that metric)",
                                  fig))
        for m in metrics:
            t = table[table["metric"] == m]
            fig, ax = figures.new_figure(figsize=(5.6, 4.2))
            ax.plot(t["mu_star"], t["sigma"], "o", color="#0969da")
            for _, r in t.iterrows():
                ax.annotate(r["parameter"], (r["mu_star"], r["sigma"]), fontsize=7, xytext=(3, 2),
                            textcoords="offset points")
            lim = float(np.nanmax(np.r_[t["mu_star"], t["sigma"], 1e-12]))
            ax.plot([0, lim], [0, lim], ":", color="0.6", lw=0.8)
            ax.set(xlabel="μ* (mean |elementary effect|)", ylabel="σ (spread: non-linearity, interactions)",
                   title=f"Morris plane: {m}")
            out.append(figures.Figure(f"morris_{m}", f"Morris μ* against σ for {m} (dotted: σ = μ*; far above it, "
                                      f"the effect depends on the other parameters)", fig))
    else:  # Sobol
        for m in metrics:
            t = table[table["metric"] == m].sort_values("ST")
            fig, ax = figures.new_figure(figsize=(5.6, 0.8 + 0.3 * len(t)))
            y = np.arange(len(t))
            ax.barh(y - 0.2, t["S1"], 0.4, label="S1 (first order)")
            ax.barh(y + 0.2, t["ST"], 0.4, label="ST (total)")
            ax.set_yticks(y, list(t["parameter"]))
            ax.set(xlabel="Sobol index", title=f"Sobol indices: {m}")
            ax.legend(fontsize=7)
            out.append(figures.Figure(f"sobol_{m}", f"Sobol first-order and total indices for {m}", fig))
    return out


def overall_ranking(table: pd.DataFrame, key: str) -> pd.DataFrame | None:
    """One ranking across targets: each parameter's summed effect on the distances |e| (each in
    units of its tolerance, so the targets weigh alike). None without target distances."""
    e = table[table["metric"].str.endswith(" |e|")]
    if e.empty:
        return None
    total = e.groupby("parameter", sort=False)[key].sum(min_count=1).sort_values(ascending=False)
    out = total.rename(f"sum of {key}").reset_index()
    out.insert(0, "rank", range(1, len(out) + 1))
    return out


def sensitivity_html(out_dir: Path, folder: Path) -> str:
    t = sensitivity_tables(out_dir)
    table, samples = t["sensitivity"], t["samples"]
    info = json.loads((out_dir / "sensitivity.json").read_text()) if (out_dir / "sensitivity.json").is_file() else {}
    man = json.loads((out_dir / "manifest.json").read_text())
    metrics = list(dict.fromkeys(table["metric"]))
    tdir = folder / "tables"
    tdir.mkdir(parents=True, exist_ok=True)
    table.to_csv(tdir / "sensitivity.csv", index=False)
    samples.to_csv(tdir / "samples.csv", index=False)
    failed = {m: int(samples[m].isna().sum()) for m in metrics if m in samples}
    meta = [("study file", man.get("study_file", "")), ("method", info.get("method", "")),
            ("parameters", ", ".join(info.get("parameters", []))), ("metrics", ", ".join(metrics)),
            ("evaluations", f"{len(samples)} parameter sets, {info.get('runs', '?')} distinct runs"),
            ("cost", f"{info.get('simulated_s_per_evaluation', float('nan')):.0f} s simulated per evaluation"),
            ("not measurable", ", ".join(f"{m}: {n}" for m, n in failed.items()) or "none")]
    dl = H.definition_list(meta)
    key = "mu_star" if "mu_star" in table else "ST"
    find = []
    for m in metrics:
        tm = table[table["metric"] == m].sort_values(key, ascending=False)
        if tm[key].notna().any() and (tm[key] > 0).any():
            top = ", ".join(f"{r['parameter']} ({r[key]:.3g})" for _, r in tm.head(3).iterrows())
            find.append(f"{m}: {top}")
        elif tm[key].notna().any():
            same = samples[m].dropna().unique() if m in samples else []
            find.append(f"{m}: no parameter moved it" + (f" (it is {same[0]:g} in every sample)" if len(same) == 1
                                                         else ""))
        else:
            find.append(f"{m}: not measurable in enough trajectories")
    overall = overall_ranking(table, key)
    head = ""
    if overall is not None:
        overall.to_csv(tdir / "overall.csv", index=False)
        head = ("<h2>Overall ranking: the sum of " + key + " over the targets' distances |e|</h2>"
                + H.table(overall.head(10)))
    parts = [f"<section class='card' id='headline'><h1>{html.escape(man.get('study', ''))}: sensitivity</h1>"
             f"{dl}{head}<h2>The strongest parameters per metric ({key})</h2>"
             "<ul class='findings'>" + "".join(f"<li>{html.escape(s)}</li>" for s in find) + "</ul></section>"]
    figs = _morris_figures(table)
    parts.append("<section id='figures'><h2>Figures</h2>")
    parts += _figures_html(figs, folder)
    parts.append("</section><section id='tables'><h2>Ranking per metric</h2>")
    for m in metrics:
        tm = table[table["metric"] == m].sort_values("rank").drop(columns=["metric"])
        parts.append(f"<h3>{html.escape(m)}</h3>{H.table(tm)}")
    parts.append("<p class='small'>CSV: <a href='tables/sensitivity.csv'>tables/sensitivity.csv</a>, "
                 "<a href='tables/samples.csv'>tables/samples.csv</a> (every sample's parameters and metrics). "
                 "Morris trajectories with an unmeasurable evaluation (a fall, no transition) are left out of "
                 "that metric's μ* and σ; 'trajectories' says how many remained.</p></section>")
    return H.page(f"{man.get('study', '')}: sensitivity", "".join(parts))


# ---------------------------------------------------------------- calibration

def calibration_tables(out_dir: Path) -> dict[str, pd.DataFrame]:
    return {"calibration": pd.read_parquet(out_dir / "calibration.parquet")}


def target_rows(info: dict, best: pd.Series, prefix: str = "") -> pd.DataFrame:
    """The targets wanted against measured for one trial; ``prefix`` "exudyn." reads its re-scoring on
    the Exudyn body (a search on the twin)."""
    rows = []
    targets = info["calibration"]["targets"]
    order = [n for n in info["calibration"].get("target_order", []) if n in targets] or list(targets)
    for name, t in ((n, targets[n]) for n in order):  # the study's order (the JSON file sorts its keys)
        m = best.get(f"{prefix}metric.{name}", math.nan)
        m = float(m) if m is not None else math.nan
        settled = best.get(f"{prefix}settled.{name}", True)
        settled = True if settled is None or settled != settled else bool(settled)
        spread = best.get(f"{prefix}spread.{name}", math.nan)
        if not math.isfinite(m):
            e, verdict = math.nan, NOT_MEASURED
        else:
            d = m - t["value"]
            if name in info.get("angles", []):
                d = (d + math.pi) % (2 * math.pi) - math.pi
            e = max(-10.0, min(10.0, d / t["tol"]))
            verdict = UNSETTLED if not settled else (WITHIN if abs(e) <= 1 else OUTSIDE)
        rows.append({"target": name, "wanted": t["value"], "tolerance": t["tol"], "weight": t["weight"],
                     "measured": m, "spread": spread, "settled": settled, "error / tol": e, "verdict": verdict,
                     "note": best.get(f"{prefix}note.{name}", "") or ""})
    return pd.DataFrame(rows)


def _score_history(table: pd.DataFrame) -> figures.Figure:
    fig, ax = figures.new_figure(figsize=(6.4, 3.4))
    ok = table[table["state"] == "COMPLETE"]
    ax.plot(ok["trial"], ok["score"], ".", color="0.45", label="trial")
    ax.step(ok["trial"], ok["score"].cummin(), where="post", color="#b42318", label="best so far")
    ax.axhline(1.0, ls=":", color="#1a7f37", lw=1, label="D = 1: targets met on average")
    ax.set_yscale("log")
    ax.set(xlabel="trial", ylabel="score D", title="Calibration: score history")
    ax.legend(fontsize=7)
    return figures.Figure("score_history", "The score D of every trial and the best so far (log scale)", fig)


def _importance_figure(imp: dict[str, float]) -> figures.Figure:
    names = sorted(imp, key=imp.get)
    fig, ax = figures.new_figure(figsize=(5.6, 0.8 + 0.3 * len(names)))
    ax.barh(range(len(names)), [imp[n] for n in names], color="#0969da")
    ax.set_yticks(range(len(names)), names)
    ax.set(xlabel="importance (optuna PED-ANOVA)", title="Parameter importances for the score")
    return figures.Figure("importances", "optuna's parameter importances for the score D", fig)


def calibration_importances(out_dir: Path, info: dict) -> dict[str, float]:
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = optuna.load_study(study_name=info["study"], storage=JournalStorage(JournalFileBackend(
        str(out_dir / "optuna.journal"))))
    if sum(t.state == optuna.trial.TrialState.COMPLETE for t in st.get_trials(deepcopy=False)) < 4:
        return {}
    try:
        # PED-ANOVA: optuna's own evaluator (fANOVA would need scikit-learn)
        return dict(optuna.importance.get_param_importances(st, evaluator=optuna.importance.PedAnovaImportanceEvaluator()))
    except (RuntimeError, ValueError):
        return {}


def calibration_html(out_dir: Path, folder: Path) -> str:
    info = json.loads((out_dir / "calibration.json").read_text())
    table = calibration_tables(out_dir)["calibration"]
    ok = table[table["state"] == "COMPLETE"]
    if not len(ok):
        raise ResultsError(f"{out_dir}: no completed trial yet")
    from .identify.calibrate import EXUDYN, best_trial
    best = best_trial(table)   # by its Exudyn score after a search on the twin
    rescored = f"{EXUDYN}score" in table and table[f"{EXUDYN}score"].notna().any()
    tdir = folder / "tables"
    tdir.mkdir(parents=True, exist_ok=True)
    table.to_csv(tdir / "calibration.csv", index=False)
    targets = target_rows(info, best, EXUDYN if rescored else "")
    if rescored:  # both bodies side by side: the twin the search ran on, the Exudyn body of record
        twin = target_rows(info, best)
        targets.insert(targets.columns.get_loc("measured"), "measured (twin)", twin["measured"])
        targets.insert(targets.columns.get_loc("verdict"), "verdict (twin)", twin["verdict"])
        targets = targets.rename(columns={"measured": "measured (Exudyn)", "verdict": "verdict (Exudyn)"})
    targets.to_csv(tdir / "targets.csv", index=False)
    bounds = info["calibration"].get("bounds", {})
    params = pd.DataFrame([{"parameter": c[len("param."):], "best": best[c],
                            "range": " – ".join(str(x) for x in bounds.get(c[len("param."):], []))}
                           for c in table.columns if c.startswith("param.")])
    imp = calibration_importances(out_dir, info)
    c = info["calibration"]
    meta = [("study file", info.get("study_file", "")), ("sampler", c["sampler"]),
            ("trials", f"{len(ok)} complete of {c['trials']} (batches of {c['batch']}, seed {c['seed']})"),
            ("search body", c.get("search_body", "exudyn") + (f"; the {c.get('rescore_best')} best trials re-scored on "
                                                                "the Exudyn body, the best chosen by that score"
                                                                if rescored else "")),
            ("best", (f"trial {int(best['trial'])}: score D = {best[EXUDYN + 'score']:.3f} on the Exudyn body, "
                      f"{best['score']:.3f} on the twin" if rescored else
                      f"trial {int(best['trial'])}: score D = {best['score']:.3f}")
                     + (" (every target met on average)" if (best[EXUDYN + "score"] if rescored else best["score"]) <= 1
                        else "")),
            ("cost", f"{c.get('simulated_s_per_evaluation', float('nan')):.0f} s simulated per evaluation"),
            ("score", "D = sqrt(Σ w_i e_i² / Σ w_i), e_i = (measured − wanted)/tol (circular for Δ13); "
                      "e_i = 10 when a target cannot be measured, |e_i| at least 3 when it did not settle (never a "
                      "hit), |e_i| capped at 10; the paper's phenomena weigh 3")]
    dl = H.definition_list(meta)
    snippet = (out_dir / "best.toml").read_text() if (out_dir / "best.toml").is_file() else ""
    parts = [f"<section class='card' id='calibration-card'><h1>{html.escape(info['study'])}: calibration</h1>"
             f"{dl}<h2>Targets: wanted against measured (best trial)</h2>"
             f"{H.table(targets)}<h2>Best parameters</h2>{H.table(params)}"
             f"<h2>Ready to run</h2><pre>{html.escape(snippet)}</pre></section>"]
    figs = [_score_history(table)] + ([_importance_figure(imp)] if imp else [])
    parts.append("<section id='figures'><h2>Figures</h2>")
    parts += _figures_html(figs, folder)
    if not imp:
        parts.append("<p>No importances: fewer than 4 complete trials, or too little variation.</p>")
    parts.append("</section><section id='tables'><h2>Trials</h2><details><summary>"
                 f"{len(table)} trials</summary>{H.table(table)}</details><p class='small'>CSV: "
                 "<a href='tables/calibration.csv'>tables/calibration.csv</a>, "
                 "<a href='tables/targets.csv'>tables/targets.csv</a>. The optimisation itself: "
                 "optuna.journal (optuna.storages.journal).</p></section>")
    return H.page(f"{info['study']}: calibration", "".join(parts))


def calibration_markdown(out_dir: Path, folder: Path) -> str:
    """A short Markdown summary: the calibration's targets and best parameters (the HTML report's
    figures and CSV tables are written beside it)."""
    calibration_html(out_dir, folder)
    info = json.loads((out_dir / "calibration.json").read_text())
    table = calibration_tables(out_dir)["calibration"]
    ok = table[table["state"] == "COMPLETE"]
    from .identify.calibrate import EXUDYN, best_trial
    best = best_trial(table)
    rescored = f"{EXUDYN}score" in table and table[f"{EXUDYN}score"].notna().any()
    d = (f"score D = {best[EXUDYN + 'score']:.3f} on the Exudyn body ({best['score']:.3f} on the twin)" if rescored
         else f"score D = {best['score']:.3f}")
    lines = [f"# {info['study']}: calibration", "", f"Best trial {int(best['trial'])}: {d} ({len(ok)} trials).", "",
             "| target | wanted | tol | measured | verdict |", "|---|---|---|---|---|"]
    for _, r in target_rows(info, best, EXUDYN if rescored else "").iterrows():
        lines.append(f"| {r['target']} | {r['wanted']:g} | {r['tolerance']:g} | {r['measured']:.4g} | "
                     f"{r['verdict']} |")
    lines += ["", "```toml", (out_dir / "best.toml").read_text().strip(), "```", ""]
    return "\n".join(lines)


def sensitivity_markdown(out_dir: Path, folder: Path) -> str:
    """A short Markdown summary: the overall ranking and each metric's (the HTML report's figures and
    CSV tables are written beside it)."""
    sensitivity_html(out_dir, folder)
    table = pd.read_parquet(out_dir / "sensitivity.parquet")
    key = "mu_star" if "mu_star" in table else "ST"
    lines = [f"# Sensitivity ({key})", ""]
    overall = overall_ranking(table, key)
    if overall is not None:
        lines += [f"## Overall: the sum of {key} over the targets' distances |e|", "",
                  f"| rank | parameter | sum of {key} |", "|---|---|---|"]
        lines += [f"| {int(r['rank'])} | {r['parameter']} | {r.iloc[2]:.4g} |" for _, r in overall.iterrows()]
        lines.append("")
    for m in dict.fromkeys(table["metric"]):
        lines += [f"## {m}", "", f"| rank | parameter | {key} |", "|---|---|---|"]
        for _, r in table[table["metric"] == m].sort_values("rank").iterrows():
            lines.append(f"| {int(r['rank']) if np.isfinite(r['rank']) else ''} | {r['parameter']} | {r[key]:.4g} |")
        lines.append("")
    return "\n".join(lines)
