"""Reports as a person sees them: rendered by headless Chromium at 700 px and at 1280 px, every image
and inline figure loads, the console has no error, nothing overflows horizontally, the animation loads and
plays (at real time and in slow motion); a screenshot of each is kept in the test's tmp dir.

Chromium is Debian's `chromium` (.ci/run installs it when missing), driven over the DevTools protocol
with websocket-client (tests/helpers/chromium_cdp.py)."""
import re

import pytest

from chromium_cdp import chromium_path, inspect_page
from report_data import quick_results

pytest.importorskip("websocket", reason="websocket-client is a test dependency (pip install -e '.[test]')")
pytestmark = pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed (.ci/run installs it)")

WIDTH = 1280
WIDTHS = (700, 1280)   # a narrow window (half a laptop screen, a tablet) and a wide one

#: play the first video from its start for 1 s at real time, then 1 s in slow motion (its button)
PLAY_JS = """
(async () => {
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const v = document.querySelector('video');
  if (!v) return JSON.stringify({found: false});
  for (let k = 0; k < 100 && v.readyState < 3; k++) await sleep(100);
  v.pause(); v.currentTime = 0; v.playbackRate = 1;
  let refused = null;
  try { await v.play(); } catch (e) { refused = String(e); }
  const t0 = v.currentTime; await sleep(1000); const t1 = v.currentTime;
  const fig = v.closest('figure');
  const slow = fig ? [...fig.querySelectorAll('button')].find(b => /slow/.test(b.textContent)) : null;
  if (slow) slow.click();
  const rate = v.playbackRate; v.currentTime = 0;
  await sleep(100); const s0 = v.currentTime; await sleep(1000); const s1 = v.currentTime;
  return JSON.stringify({found: true, readyState: v.readyState, duration: v.duration, width: v.videoWidth,
                         error: v.error ? v.error.code : null, src: v.currentSrc.slice(0, 22), t0, t1, rate, s0, s1,
                         paused: v.paused, refused, box: v.getBoundingClientRect().width});
})()
"""


def check(page, shot, width=WIDTH):
    shot.write_bytes(page.screenshot)
    assert page.screenshot[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    bad = [i for i in page.images if not (i["complete"] and i["naturalWidth"] > 0)]
    assert not bad, bad
    assert not page.console_errors, page.console_errors
    assert page.client_width == width
    assert page.scroll_width <= width, f"the page is {page.scroll_width} px wide at {width} px ({shot})"
    assert all(0 < w <= width for w in page.svgs), page.svgs


def check_video_plays(v):
    """The animation loaded (a 512 px WebM of about 2 s or more, embedded) and its time advances after play():
    about 1 s in 1 s at real time, about a quarter of that in slow motion."""
    assert v["found"] and v["error"] is None and v["refused"] is None and v["readyState"] >= 2, v
    assert v["width"] == 512 and v["duration"] >= 1.9 and v["src"] == "data:video/webm;base64", v
    assert not v["paused"], v
    assert 0.4 < v["t1"] - v["t0"] < 1.6, v
    assert v["rate"] == 0.25 and 0.05 < v["s1"] - v["s0"] < 0.5 * (v["t1"] - v["t0"]), v


@pytest.mark.parametrize("width", WIDTHS)
@pytest.mark.parametrize("name", ["trot", "fig5_waist_stiffness"])
def test_report_in_a_real_browser(name, width, tmp_path_factory, tmp_path):
    """A single-run report and a ramp report at both widths: nothing overflows, nothing is cut off in a
    scrolled box (the single run's tables read down), the animation plays."""
    from quadruped.report import write_report
    out = quick_results(name, tmp_path_factory)
    path = write_report(out)
    html = path.read_text()
    page = inspect_page(path.resolve().as_uri(), width=width, log=tmp_path / "chromium.log", script=PLAY_JS)
    check(page, tmp_path / f"{name}-{width}.png", width)
    assert len(page.svgs) == html.count("class='fig'") >= 2 and not page.images
    assert page.title.startswith(name)
    # what a reader sees first: the study, its verdict, what it found, the run health, then the scorecard
    text = page.text
    assert text.index(name) < text.index("What it found") < text.index("Run health") < text.index("Scorecard")
    assert re.search(r"(within tolerance|outside|unsettled|not measured)", text)
    check_video_plays(page.extra)
    assert page.extra["box"] <= min(512, width)
    if name == "trot":   # the single run's tables fit: nothing hides in a scrolled box
        assert not page.scrolled, page.scrolled


def test_fig7_report_in_a_real_browser(tmp_path_factory, tmp_path):
    from quadruped.report import write_report
    out = quick_results("fig7_return_maps", tmp_path_factory)
    path = write_report(out)
    page = inspect_page(path.resolve().as_uri(), width=WIDTH, log=tmp_path / "chromium.log")
    check(page, tmp_path / "fig7.png")
    assert len(page.svgs) >= 2 and page.title.startswith("fig7_return_maps")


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
                 "<div style='width:2000px'>wide</div><div class='wrap' style='overflow-x:auto'>"
                 "<table><tr><td style='min-width:900px'>cut</td></tr></table></div>"
                 "<video src='data:video/webm;base64,AAAA'></video></body></html>")
    page = inspect_page(p.resolve().as_uri(), width=700, script=PLAY_JS)
    assert any(i["naturalWidth"] == 0 for i in page.images)
    assert any("boom" in e for e in page.console_errors)
    assert page.scroll_width > 700
    assert page.scrolled and page.scrolled[0]["scroll"] > page.scrolled[0]["client"]
    with pytest.raises(AssertionError):   # a video that does not load does not play
        check_video_plays(page.extra)
