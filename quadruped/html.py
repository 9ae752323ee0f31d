"""The pieces every HTML page of the application shares: the style sheet, the page, tables with
human cells, verdict badges, a key-value list and a figure with its caption and files.

Every report (quadruped.report for a study folder and an index of many, quadruped.identify_report
for a sensitivity or calibration folder, quadruped.reproduce for the reproduction) builds its page
from these, so that one change of style reaches them all. The verdicts are quadruped.paper's.
"""
from __future__ import annotations

import html
import math
import re
from typing import Callable, Iterable

import numpy as np
import pandas as pd

from .paper import NOT_MEASURED, OUTSIDE, UNSETTLED, WITHIN

escape = html.escape

CSS = """
:root{--ok:#1a7f37;--bad:#b42318;--warn:#9a6700;--na:#6e7781;--line:#d8dee4}
*{box-sizing:border-box}
body{font-family:"DejaVu Sans",system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1180px;
margin:0 auto;padding:16px 20px 40px;color:#1f2328;line-height:1.45;font-size:15px}
h1{font-size:1.6em;margin:.2em 0 .1em}h2{font-size:1.25em;margin:1.6em 0 .5em;border-bottom:1px solid var(--line)}
h3{font-size:1.05em;margin:1.2em 0 .4em}
.card{border:1px solid #d0d7de;border-radius:8px;padding:12px 18px;margin:12px 0;background:#f6f8fa}
.card h2{margin-top:.3em;border:0}
dl.meta{display:grid;grid-template-columns:max-content minmax(0,1fr);gap:2px 14px;margin:.4em 0;font-size:92%}
dl.meta dt{color:#57606a}dl.meta dd{margin:0;overflow-wrap:anywhere}
p.answer{font-size:1.12em;margin:.35em 0 .6em;line-height:1.5}p.answer .verdict{font-size:80%;vertical-align:1px}
ul.findings li{margin:.15em 0}ul.health li.warn{color:var(--bad)}
.wrap{max-width:100%;overflow-x:auto}
table{border-collapse:collapse;width:100%;font-size:88%}
th,td{padding:3px 7px;border-bottom:1px solid var(--line);text-align:left;vertical-align:top;overflow-wrap:break-word}
td.txt{overflow-wrap:anywhere;min-width:8em}
th{background:#f6f8fa;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums}
table.score td:nth-child(1){width:17%}table.score td:nth-child(2){width:15%}table.score td:nth-child(4){width:11%}
tr.na td{color:var(--na)}table.record{width:auto;min-width:50%}table.record th{font-weight:500;width:14em}table.record td.num{text-align:left}
@media (max-width:760px){body{padding:10px 12px 30px}table{font-size:80%}th,td{padding:2px 4px}}
.verdict{font-weight:600;white-space:nowrap;padding:1px 7px;border-radius:10px;font-size:92%;display:inline-block}
.v-within{color:#fff;background:var(--ok)}.v-outside{color:#fff;background:var(--bad)}
.v-unsettled{color:#fff;background:var(--warn)}.v-na{color:var(--na);border:1px solid var(--na)}
figure{margin:18px 0}img{max-width:100%;height:auto;display:block}svg.fig{display:block;width:100%;height:auto}
figcaption{font-size:92%;color:#424a53;margin-top:4px}
figure.animation{display:flex;flex-wrap:wrap;gap:4px 16px;align-items:flex-start}figure.animation video{flex:0 1 512px;min-width:0;max-width:100%;height:auto;background:#fff;border:1px solid var(--line)}figure.animation figcaption{flex:1 1 240px;margin:0}.speed{display:block;margin-top:6px}.speed button{font:inherit;padding:2px 8px;margin:2px 4px 2px 0}
.gaits{display:grid;grid-template-columns:repeat(auto-fit,minmax(280px,1fr));gap:12px}.gaits figure.animation{margin:0}.gaits h3{margin:.2em 0}
details{margin:.4em 0}details summary{cursor:pointer;color:#0969da}
a{color:#0969da}code{font-size:92%}td code{white-space:nowrap}.small{font-size:88%;color:#57606a}
"""


def page(title: str, body: str) -> str:
    """A self-contained HTML page: the style sheet inline, no external resource."""
    return ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            "<meta name='viewport' content='width=device-width, initial-scale=1'>"
            "<link rel='icon' href='data:,'>"
            f"<title>{escape(title)}</title><style>{CSS}</style></head><body>{body}</body></html>")


def verdict_class(v: str) -> str:
    """The CSS class of a verdict's badge (an unknown verdict is shown as 'not measured'; a run that
    fell as 'outside')."""
    return {WITHIN: "within", OUTSIDE: "outside", UNSETTLED: "unsettled", NOT_MEASURED: "na",
            "fell": "outside"}.get(v, "na")


def verdict_badge(v: str) -> str:
    return f"<span class='verdict v-{verdict_class(v)}'>{escape(v)}</span>"


def cell(v, col: str) -> tuple[str, bool]:
    """(html text, numeric?) of one value."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "", False
    if isinstance(v, bool) or (hasattr(v, "dtype") and str(getattr(v, "dtype", "")) == "bool"):
        return ("yes" if v else "no"), False
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v), True
    if isinstance(v, float):
        return (f"{v:.3f}" if "(rad)" in col else f"{v:.4g}"), True
    if isinstance(v, np.integer):
        return str(int(v)), True
    if isinstance(v, np.floating):
        return cell(float(v), col)
    if isinstance(v, np.bool_):
        return ("yes" if v else "no"), False
    return escape(str(v)), False




def td(v, column: str, short_run: bool = True) -> str:
    """One table cell: a run id as code (shortened to 8 characters, its full id on hover, unless
    ``short_run`` is false), a verdict as its badge, a number right-aligned, a long text wrapped."""
    if column == "run" and isinstance(v, str) and len(v) > 8:
        return (f"<td><code title='{escape(v)}'>{escape(v[:8])}</code></td>" if short_run
                else f"<td><code>{escape(v)}</code></td>")
    if column == "verdict":
        return f"<td>{verdict_badge(str(v))}</td>"
    t, num = cell(v, column)
    kind = " class='num'" if num else (" class='txt'" if len(t) > 24 else "")
    return f"<td{kind}>{t}</td>"


def table(df: pd.DataFrame, cls: str = "t", row_class: Callable[[pd.Series], str] | None = None) -> str:
    """A DataFrame as an HTML table: numbers right-aligned, a run id shortened (its full id on hover),
    a verdict column as badges; ``row_class`` gives a row its CSS class."""
    head = "".join(f"<th>{escape(str(c))}</th>" for c in df.columns)
    body = []
    for _, r in df.iterrows():
        cells = "".join(td(r[c], str(c)) for c in df.columns)
        rc = row_class(r) if row_class else ""
        body.append(f"<tr{f' class={chr(39)}{rc}{chr(39)}' if rc else ''}>" + cells + "</tr>")
    return (f"<div class='wrap'><table class='{cls}'><thead><tr>{head}</tr></thead><tbody>" + "".join(body)
            + "</tbody></table></div>")


def record_table(df: pd.DataFrame, cls: str = "t record") -> str:
    """A one-row DataFrame as a two-column table, one row per column (name, value): what a table of a
    single run is on a narrow screen, where a dozen columns side by side do not fit."""
    r = df.iloc[0]
    rows = [f"<tr><th>{escape(str(c))}</th>{td(r[c], str(c), short_run=False)}</tr>" for c in df.columns]
    return f"<div class='wrap'><table class='{cls}'><tbody>" + "".join(rows) + "</tbody></table></div>"


def definition_list(items: Iterable[tuple[str, object]]) -> str:
    """(name, value) pairs as the meta list of a headline card."""
    return "<dl class='meta'>" + "".join(f"<dt>{escape(k)}</dt><dd>{escape(str(v))}</dd>" for k, v in items) + "</dl>"


_SVG_ID = re.compile(r'(id="|href="#|url\(#)([^")]+)')
_SVG_SIZE = re.compile(r'<svg\b([^>]*?)\swidth="([0-9.]+)pt"\sheight="([0-9.]+)pt"')


def inline_svg(svg: bytes | str, prefix: str, label: str) -> str:
    """A matplotlib SVG file as an element of the page: its XML prolog and metadata dropped, every id
    (and every reference to one) prefixed with ``prefix`` so that several figures on a page do not share
    ids, and sized by its viewBox to the width of the page, never wider than it was drawn (1 pt = 4/3 px),
    so that its text scales with it."""
    s = svg.decode("utf-8") if isinstance(svg, bytes) else svg
    s = s[s.index("<svg"):]
    s = re.sub(r"<metadata>.*?</metadata>\s*", "", s, count=1, flags=re.S)
    s = _SVG_ID.sub(lambda m: f"{m.group(1)}{prefix}-{m.group(2)}", s)
    m = _SVG_SIZE.search(s)
    if m:
        w_px = float(m.group(2)) * 4 / 3
        s = (s[:m.start()] + f"<svg{m.group(1)} class='fig' role='img' aria-label='{escape(label)}' "
             f"style='max-width:{w_px:.0f}px'" + s[m.end():])
    return s.strip()


def figure(name: str, title: str, svg: bytes, k: int, paper: str = "") -> str:
    """Figure ``k`` inline (its SVG, so that its text scales with the page), its caption, and links to
    figures/NAME.svg and .png beside the page; ``paper`` names the paper's figure it corresponds to."""
    ref = f" ({escape(paper)} of the paper)" if paper else ""
    return (f"<figure id='fig-{escape(name)}'>{inline_svg(svg, f'f{k}', title)}"
            f"<figcaption><b>Figure {k}</b>{ref}. {escape(title)}. Files: <a href='figures/{name}.svg'>SVG</a>, "
            f"<a href='figures/{name}.png'>PNG</a></figcaption></figure>")


def verdict_counts(counts: dict[str, int], order: Iterable[str]) -> str:
    """'badge n' for every verdict of ``order`` that occurs (a scorecard's summary line)."""
    return " ".join(f"{verdict_badge(v)}&nbsp;{counts[v]}" for v in order if counts.get(v))
