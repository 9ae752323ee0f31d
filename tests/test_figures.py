"""Figures that show what they mean: Δ13 over time on an axis fitted to the data with the paper's gait
values in range and the settling band drawn, the full circle beside it (or as the axis when the runs span
gaits), legends that count what is drawn; figures inline in the page as SVG that scales with it."""
import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection

from quadruped import figures
from quadruped.html import inline_svg

TWO_PI = 2 * np.pi


def events(runs: dict[str, np.ndarray]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """RH landings every 0.4 s following each run's Δ13 series."""
    ev, rows = [], []
    for rid, d in runs.items():
        t = np.arange(len(d)) * 0.4 + 0.4
        ev.append(pd.DataFrame({"run_id": rid, "limb": 3, "t": t, "delta_13": np.mod(d, TWO_PI)}))
        rows.append({"run_id": rid, "initial_delta_13": float(d[0])})
    return pd.concat(ev, ignore_index=True), pd.DataFrame(rows)


def paper_labels(ax) -> set[str]:
    return {t.get_text() for t in ax.texts if t.get_text().startswith("paper ")}


def test_delta13_on_a_fitted_axis_with_the_papers_values_and_the_settling_band():
    d = np.r_[np.linspace(2.95, 3.18, 8), 3.18 - 0.1 * (1 - np.exp(-np.arange(7) / 2))]   # 15 touchdowns, 3.07-3.18
    ev, runs = events({"a" * 16: d})
    fig = figures.delta13_time(ev, runs, skip_s=3.0, n_strides=10, tol=0.05)
    ax, circ = fig.axes
    lo, hi = ax.get_ylim()
    assert 2.7 < lo < 2.95 and 3.18 < hi < 3.3, (lo, hi)        # fitted: the data and a margin, not 0-2π
    assert paper_labels(ax) == {"paper trot 3.1"}               # walk 2.7 and pace 0.6 lie outside the range
    # the settling band: the judged touchdowns' circular mean ± tol, over their time span
    judged = ev[ev["t"] >= 3.0].tail(10)
    assert len(judged) == 8                                     # fewer than the rule's 10 after the skip
    bands = [c for c in ax.collections if isinstance(c, PolyCollection) and len(c.get_paths())
             and len(c.get_paths()[0].vertices)]
    ys = [p.vertices[:, 1] for c in bands for p in c.get_paths()]
    m = float(np.mod(np.arctan2(np.sin(judged["delta_13"]).mean(), np.cos(judged["delta_13"]).mean()), TWO_PI))
    assert any(np.isclose(y.min(), m - 0.05) and np.isclose(y.max(), m + 0.05) for y in ys), (m, ys)
    # the legend counts what is drawn
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "judged: the last 8 RH touchdowns after 3 s" in labels, labels
    assert "settling band: their mean ± 0.05 rad" in labels and "first 3 s: not judged" in labels
    # the full circle, small, beside it, with the shown range marked
    assert circ.get_ylim() == (0, TWO_PI) and circ.get_title() == "full circle"
    assert {t.get_text() for t in circ.texts} == {"trot", "walk", "pace"}
    plt.close(fig)


def test_runs_that_span_gaits_are_drawn_on_the_full_circle():
    ev, runs = events({"a" * 16: np.full(20, 3.1), "b" * 16: np.full(20, 0.6)})
    fig = figures.delta13_time(ev, runs, skip_s=0.0, n_strides=10, tol=0.05)
    ax = fig.axes[0]
    assert ax.get_ylim() == (0, TWO_PI)
    assert paper_labels(ax) == {"paper trot 3.1", "paper walk 2.7", "paper pace 0.6"}
    assert "judged: the last 10 RH touchdowns" in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)


def test_a_fitted_axis_around_zero_does_not_split_the_data():
    """Δ13 near 0 ≡ 2π (a pace-like state): unwrapped around its circular mean, one cluster, not two."""
    ev, runs = events({"a" * 16: np.r_[np.full(10, 6.25), np.full(10, 0.05)]})
    fig = figures.delta13_time(ev, runs, skip_s=0.0, n_strides=10, tol=0.05)
    lo, hi = fig.axes[0].get_ylim()
    assert hi - lo < 0.5, (lo, hi)
    plt.close(fig)


def svg_of(title: str) -> bytes:
    fig, ax = figures.new_figure(figsize=(4, 3))
    ax.plot([1, 2], [3, 4], "o-")
    ax.set_title(title)
    out = figures.render(fig, "svg")
    plt.close(fig)
    return out


def test_inline_svg_prefixes_ids_and_scales_with_the_page():
    raw = svg_of("Δ13")
    assert b'width="' in raw and b"<?xml" in raw
    a, b = inline_svg(raw, "f1", "one"), inline_svg(svg_of("Δ13"), "f2", "two")
    for s, k in ((a, "f1"), (b, "f2")):
        assert s.startswith("<svg") and "<?xml" not in s and "<metadata>" not in s
        tag = re.match(r"<svg[^>]*>", s).group(0)
        assert "viewBox=" in tag and 'width="' not in tag and "class='fig'" in tag and "max-width:" in tag
        ids = re.findall(r'\bid="([^"]+)"', s)
        assert ids and all(i.startswith(k + "-") for i in ids)
        refs = re.findall(r'(?:href="#|url\(#)([^")]+)', s)
        assert refs and set(refs) <= set(ids)          # every reference still finds its element
    # the same drawing twice on a page shares no id
    assert not set(re.findall(r'\bid="([^"]+)"', a)) & set(re.findall(r'\bid="([^"]+)"', b))
    w_pt = float(re.search(rb'width="([0-9.]+)pt"', raw).group(1))
    assert f"max-width:{w_pt * 4 / 3:.0f}px" in a
