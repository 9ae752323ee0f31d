"""Open a page in headless Chromium over the DevTools protocol (websocket-client) and report what a
person would see: whether every image loaded, the console errors, the page's width, a screenshot.

Chromium is started with every background service off (this machine's network is closed) and a new
empty profile; it listens on a loopback port of its own choosing (``--remote-debugging-port=0``,
read back from the profile's DevToolsActivePort file).
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


@dataclass
class PageReport:
    images: list[dict]                     # src (start), naturalWidth, naturalHeight, complete
    scroll_width: int                      # document.documentElement.scrollWidth
    client_width: int
    console_errors: list[str] = field(default_factory=list)
    screenshot: bytes = b""
    title: str = ""
    text: str = ""                         # document.body.innerText
    svgs: list[float] = field(default_factory=list)      # the rendered width (px) of every inline svg.fig
    scrolled: list[dict] = field(default_factory=list)   # .wrap boxes whose content is wider than they are
    extra: object = None                   # what ``script`` returned (JSON), if one was given


class CDP:
    def __init__(self, ws_url: str, timeout: float):
        import websocket  # websocket-client
        self.ws = websocket.create_connection(ws_url, timeout=timeout, suppress_origin=True)
        self.n = 0
        self.events: list[dict] = []

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 60):
        self.n += 1
        msg = {"id": self.n, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        self.ws.send(json.dumps(msg))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = json.loads(self.ws.recv())
            if m.get("id") == self.n:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)
        raise TimeoutError(method)

    def wait_event(self, method: str, timeout: float = 60) -> dict:
        for k, e in enumerate(self.events):
            if e.get("method") == method:
                return self.events.pop(k)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = json.loads(self.ws.recv())
            if m.get("method") == method:
                return m
            self.events.append(m)
        raise TimeoutError(method)

    def close(self):
        try:
            self.ws.close()
        except Exception:
            pass


def _console_errors(events: list[dict]) -> list[str]:
    out = []
    for e in events:
        m, p = e.get("method"), e.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console." + p["type"] + ": " + " ".join(str(a.get("value", a.get("description", "")))
                                                                  for a in p.get("args", [])))
        elif m == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + str(d.get("exception", {}).get("description", d.get("text"))))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            ent = p["entry"]
            out.append(f"log ({ent.get('source')}): {ent.get('text')} {ent.get('url', '')}".strip())
    return out


CHECK_JS = """
(async () => {
  await Promise.all([...document.images].map(i => i.decode().catch(() => null)));
  return JSON.stringify({
    images: [...document.images].map(i => ({src: i.src.slice(0, 48), naturalWidth: i.naturalWidth,
                                             naturalHeight: i.naturalHeight, complete: i.complete})),
    scroll_width: document.documentElement.scrollWidth,
    client_width: document.documentElement.clientWidth,
    svgs: [...document.querySelectorAll('svg.fig')].map(s => s.getBoundingClientRect().width),
    scrolled: [...document.querySelectorAll('.wrap')].filter(w => w.scrollWidth > w.clientWidth + 1)
      .map(w => ({id: (w.closest('[id]') || {}).id || '', scroll: w.scrollWidth, client: w.clientWidth,
                  head: (w.previousElementSibling || {}).textContent || ''})),
    title: document.title,
    text: document.body ? document.body.innerText : ""});
})()
"""


def _die_with_parent() -> None:
    """In the browser's process before exec: SIGKILL it when the test process dies (a killed pytest
    runs no finally block, and a headless browser left behind keeps a core busy)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG


def inspect_page(url: str, width: int = 1280, height: int = 900, timeout: float = 90,
                 chromium: str | None = None, log: Path | None = None, script: str | None = None) -> PageReport:
    """Load ``url`` at ``width`` px and report what a person would see; ``script``, an expression that
    evaluates (or resolves) to a JSON string, runs after the checks and its value is ``extra``."""
    exe = chromium or chromium_path()
    if not exe:
        raise FileNotFoundError("chromium is not installed")
    profile = tempfile.mkdtemp(prefix="cosim-chromium-")
    errf = open(log, "wb") if log else subprocess.DEVNULL
    proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
                             "about:blank"], stdout=subprocess.DEVNULL, stderr=errf, stdin=subprocess.DEVNULL,
                            env={**os.environ, "LANG": "C.UTF-8"}, preexec_fn=_die_with_parent)
    cdp = None
    try:
        port_file = Path(profile) / "DevToolsActivePort"
        end = time.monotonic() + timeout
        while not (port_file.is_file() and len(port_file.read_text().splitlines()) >= 2):
            if proc.poll() is not None:
                raise RuntimeError(f"chromium exited with {proc.returncode} before listening")
            if time.monotonic() > end:
                raise TimeoutError("chromium did not write DevToolsActivePort")
            time.sleep(0.1)
        port, path = port_file.read_text().splitlines()[:2]
        cdp = CDP(f"ws://127.0.0.1:{port}{path}", timeout)
        target = cdp.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = cdp.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for m in ("Page.enable", "Runtime.enable", "Log.enable"):
            cdp.call(m, session=session)
        cdp.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1,
                                                        "mobile": False}, session=session)
        cdp.call("Page.navigate", {"url": url}, session=session)
        cdp.wait_event("Page.loadEventFired", timeout)
        r = cdp.call("Runtime.evaluate", {"expression": CHECK_JS, "awaitPromise": True, "returnByValue": True},
                     session=session, timeout=timeout)
        if "exceptionDetails" in r:
            raise RuntimeError(f"page script failed: {r['exceptionDetails']}")
        res = json.loads(r["result"]["value"])
        extra = None
        if script:
            x = cdp.call("Runtime.evaluate", {"expression": script, "awaitPromise": True, "returnByValue": True,
                                              "userGesture": True}, session=session, timeout=timeout)
            if "exceptionDetails" in x:
                raise RuntimeError(f"page script failed: {x['exceptionDetails']}")
            extra = json.loads(x["result"]["value"])
        metrics = cdp.call("Page.getLayoutMetrics", session=session)
        size = metrics.get("cssContentSize") or metrics.get("contentSize")
        shot = cdp.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                   "clip": {"x": 0, "y": 0, "width": width,
                                                            "height": min(float(size["height"]), 20000.0),
                                                            "scale": 1}}, session=session, timeout=timeout)
        time.sleep(0.2)  # late console messages
        try:
            cdp.call("Runtime.evaluate", {"expression": "1"}, session=session, timeout=5)
        except Exception:
            pass
        return PageReport(res["images"], int(res["scroll_width"]), int(res["client_width"]),
                          _console_errors(cdp.events), base64.b64decode(shot["data"]), res["title"], res["text"],
                          res["svgs"], res["scrolled"], extra)
    finally:
        if cdp is not None:
            try:
                cdp.call("Browser.close", timeout=5)
            except Exception:
                pass
            cdp.close()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        if log:
            errf.close()
        shutil.rmtree(profile, ignore_errors=True)
