"""Reports as a person sees them: rendered by headless Chromium at 1280 px, every image loads, the
console has no error, nothing overflows horizontally; a screenshot of each is kept in the test's tmp dir.

Chromium is Debian's `chromium` (.ci/run installs it when missing), driven over the DevTools protocol
with websocket-client (tests/helpers/chromium_cdp.py)."""
import re

import pytest

from chromium_cdp import chromium_path, inspect_page
from report_data import quick_results

pytest.importorskip("websocket", reason="websocket-client is a test dependency (pip install -e '.[test]')")
pytestmark = pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed (.ci/run installs it)")

WIDTH = 1280


def check(page, shot):
    shot.write_bytes(page.screenshot)
    assert page.screenshot[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    bad = [i for i in page.images if not (i["complete"] and i["naturalWidth"] > 0)]
    assert not bad, bad
    assert not page.console_errors, page.console_errors
    assert page.client_width == WIDTH
    assert page.scroll_width <= WIDTH, f"the page is {page.scroll_width} px wide at {WIDTH} px ({shot})"


@pytest.mark.parametrize("name", ["trot", "fig7_return_maps"])
def test_report_in_a_real_browser(name, tmp_path_factory, tmp_path):
    from quadruped.report import write_report
    out = quick_results(name, tmp_path_factory)
    path = write_report(out)
    html = path.read_text()
    page = inspect_page(path.resolve().as_uri(), width=WIDTH, log=tmp_path / "chromium.log")
    check(page, tmp_path / f"{name}.png")
    assert len(page.images) == html.count("<img ") >= 1
    assert page.title.startswith(name)
    # what a reader sees first: the study, what it found, the run health, then the scorecard
    text = page.text
    assert text.index(name) < text.index("What it found") < text.index("Run health") < text.index("Scorecard")
    assert re.search(r"(within tolerance|outside|unsettled|not measured)", text)


def test_index_in_a_real_browser(tmp_path_factory, tmp_path):
    from quadruped.report import write_index
    trot = quick_results("trot", tmp_path_factory)
    quick_results("fig7_return_maps", tmp_path_factory)
    path = write_index(trot.parent)
    page = inspect_page(path.resolve().as_uri(), width=WIDTH, log=tmp_path / "chromium.log")
    check(page, tmp_path / "index.png")
    assert "trot" in page.text and "fig7_return_maps" in page.text


def test_the_check_catches_a_broken_page(tmp_path):
    """The three checks fail where they should: a broken image, a console error, a too-wide table."""
    p = tmp_path / "bad.html"
    p.write_text("<!doctype html><html><head><meta charset='utf-8'><link rel='icon' href='data:,'></head><body>"
                 "<img src='data:image/png;base64,AAAA'><script>console.error('boom')</script>"
                 "<div style='width:2000px'>wide</div></body></html>")
    page = inspect_page(p.resolve().as_uri(), width=WIDTH)
    assert any(i["naturalWidth"] == 0 for i in page.images)
    assert any("boom" in e for e in page.console_errors)
    assert page.scroll_width > WIDTH
