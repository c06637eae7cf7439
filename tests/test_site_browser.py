"""The built site in a real browser (headless Chromium): it reads offline and typesets each formula once.

The site built by the ``site`` fixture (``tests/conftest.py``) is served on ``127.0.0.1`` and every page is
loaded in headless Chromium, driven over the DevTools protocol through a pipe (``--remote-debugging-pipe``:
JSON messages separated by NUL bytes on file descriptors 3 and 4; no WebSocket, no extra package). For each
page the test records every request the page makes and, once MathJax has finished, counts its formulas:

* no request may leave ``127.0.0.1`` (the theme's Google Fonts, a CDN's MathJax or require.js would), and
  none of the site's own may fail (a 404);
* every formula is typeset **once**: each ``.arithmatex`` element (a formula of a Markdown page) holds
  exactly one visible ``mjx-container``, no ``mjx-container`` sits inside another one or inside the
  assistive MathML that MathJax adds for screen readers (which is hidden, and is not a formula), and no
  TeX is left untypeset (``\\(...\\)`` or ``$...$`` in the text of a page or of a notebook's Markdown cell).

Skipped, with the reason, when Chromium is not installed (``apt-get install -y chromium``; ``.ci/run`` does)
or the docs tools are missing. ``GRANULAR_SCREENSHOTS=DIR`` also writes screenshots of a few pages there.
"""

from __future__ import annotations

import base64
import fcntl
import functools
import http.server
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
#: pages that must be among those checked, whatever else the site has
REPRESENTATIVE = ["index.html", "paper/index.html", "tutorials/index.html", "tutorials/01_two_disks_collide/index.html",
                  "tutorials/04_pouring_and_packing/index.html", "api/simulation/index.html", "concepts/contact-laws/index.html",
                  "teaching/index.html"]
SCREENSHOTS = {"paper/index.html": "paper.png", "tutorials/04_pouring_and_packing/index.html": "tutorial_04.png",
               "tutorials/01_two_disks_collide/index.html": "tutorial_01.png", "teaching/index.html": "teaching.png"}


def find_browser() -> str | None:
    """The Chromium (or Chrome) executable: ``$GRANULAR_CHROMIUM`` or the first of :data:`BROWSERS` on PATH."""
    if os.environ.get("GRANULAR_CHROMIUM"):
        return os.environ["GRANULAR_CHROMIUM"]
    return next((path for name in BROWSERS if (path := shutil.which(name))), None)


_ON_3_AND_4 = ("import os, sys; os.dup2(int(sys.argv[1]), 3); os.dup2(int(sys.argv[2]), 4); "
               "os.execv(sys.argv[3], sys.argv[3:])")


def _above_9(fd: int) -> int:
    """``fd`` moved to a descriptor number of 10 or more."""
    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


class Browser:
    """Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``)."""

    def __init__(self, executable: str, width: int = 1280, height: int = 900):
        self.profile = tempfile.mkdtemp(prefix="granular-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # the browser's ends above fd 9, so that putting them on 3 and 4 cannot overwrite one with the other
        to_browser_r, from_browser_w = _above_9(to_browser_r), _above_9(from_browser_w)

        args = [executable, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
                # as on a machine without network: every host but this one fails to resolve, at once (a
                # request to it is still sent, and counted)
                "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
                f"--window-size={width},{height}", f"--user-data-dir={self.profile}", "--remote-debugging-pipe",
                "about:blank"]
        # the browser reads commands on fd 3 and answers on fd 4: a small Python puts the pipes there and
        # execs it (no preexec_fn, unsafe in a process with threads such as the test's HTTP server; no
        # shell: dash takes single-digit descriptors only)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _ON_3_AND_4, str(to_browser_r), str(from_browser_w), *args],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(to_browser_r, from_browser_w))
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buffer = b""
        self._id = 0
        self.events: list[dict] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Network", "Runtime"):
            self.call(f"{domain}.enable", session=True)
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    # ---------------------------------------------------------------- the protocol
    def _read(self, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_browser], [], [], left)[0]:
                raise TimeoutError(f"the browser did not answer within {timeout:.0f} s")
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise RuntimeError(f"the browser closed the pipe (exit status {self.proc.poll()})")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, session: bool = False, timeout: float = 60.0, **params):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = self.session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read(timeout)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, timeout: float = 60.0) -> dict:
        for k, event in enumerate(self.events):
            if event.get("method") == method:
                return self.events.pop(k)
        while True:
            event = self._read(timeout)
            if event.get("method") == method:
                return event
            self.events.append(event)

    # ---------------------------------------------------------------- pages
    def load(self, url: str, timeout: float = 60.0) -> None:
        self.events.clear()
        self.call("Page.navigate", session=True, url=url)
        self.wait_for("Page.loadEventFired", timeout)

    def evaluate(self, expression: str, timeout: float = 60.0):
        result = self.call("Runtime.evaluate", session=True, timeout=timeout, expression=expression,
                           awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"in the page: {result['exceptionDetails']}")
        return result["result"].get("value")

    def screenshot(self, path: Path, full_page: bool = False) -> Path:
        params = {"format": "png"}
        if full_page:
            metrics = self.call("Page.getLayoutMetrics", session=True)["cssContentSize"]
            params.update(captureBeyondViewport=True, clip={"x": 0, "y": 0, "width": metrics["width"],
                                                            "height": min(metrics["height"], 6000), "scale": 1})
        data = self.call("Page.captureScreenshot", session=True, **params)["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def requests(self) -> list[str]:
        return [e["params"]["request"]["url"] for e in self.events if e.get("method") == "Network.requestWillBeSent"]

    def failures(self) -> list[str]:
        by_id = {e["params"]["requestId"]: e["params"]["request"]["url"] for e in self.events
                 if e.get("method") == "Network.requestWillBeSent"}
        failed = [f"{by_id.get(e['params']['requestId'], '?')} ({e['params'].get('errorText')})"
                  for e in self.events if e.get("method") == "Network.loadingFailed"]
        failed += [f"{e['params']['response']['url']} (HTTP {e['params']['response']['status']})"
                   for e in self.events if e.get("method") == "Network.responseReceived"
                   and e["params"]["response"]["status"] >= 400]
        return failed

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=10)
        except Exception:  # noqa: BLE001 - the browser may be gone already
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._to_browser)
        os.close(self._from_browser)
        shutil.rmtree(self.profile, ignore_errors=True)


#: In the page: wait until MathJax has typeset everything (its startup promise, onto which
#: docs/javascripts/mathjax.js chains each typeset), then count the formulas.
COUNT_FORMULAS = r"""
(async () => {
  const settle = (ms) => new Promise(r => setTimeout(r, ms));
  // MathJax starts after the load event (it loads its parts first): wait for it (at most 60 s) if the
  // page configures it; the config queues the page's typeset on startup.promise when MathJax is ready
  for (let k = 0; window.MathJax && !MathJax.typesetPromise && k < 600; k++) await settle(100);
  for (let k = 0; k < 3; k++) {
    if (window.MathJax && MathJax.startup && MathJax.startup.promise) await MathJax.startup.promise;
    await settle(100);
  }
  const all = [...document.querySelectorAll("mjx-container")];
  // drawn (not inside a closed <details>) but with no width: its characters have no glyphs (no CSS)
  const blank = all.filter(c => c.getClientRects().length > 0 && c.getBoundingClientRect().width === 0).length;
  const inner = all.filter(c => c.parentElement && c.parentElement.closest("mjx-container, mjx-assistive-mml"));
  const visible = all.length - inner.length;
  const arith = [...document.querySelectorAll(".arithmatex")];
  const per = arith.map(e => [...e.querySelectorAll("mjx-container")].filter(c => !inner.includes(c)).length);
  // TeX left as text: in the page's text (its navigation too) outside code and the typeset formulas
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);   // the navigation too
  const raw = [];
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    if (n.parentElement.closest("code, pre, script, style, mjx-container, .highlight, .jp-OutputArea, .jp-InputArea, .clipboard-copy-txt")) continue;
    const m = n.nodeValue.match(/\\\(|\\\[|\$\$|\$[^$\s][^$]*\$/);
    if (m) raw.push(n.nodeValue.trim().slice(0, 80));
  }
  return {mathjax: !!(window.MathJax && MathJax.version), version: window.MathJax && MathJax.version,
          containers: all.length, visible, blank, nested: inner.length, arithmatex: arith.length,
          not_once: per.filter(c => c !== 1).length, raw_tex: raw,
          assistive: all.filter(c => !inner.includes(c) && c.querySelector(":scope > mjx-assistive-mml > math")).length,
          notebook_math: document.querySelectorAll(".jp-RenderedMarkdown mjx-container").length};
})()
"""


@pytest.fixture(scope="module")
def served(site):
    """The built site on http://127.0.0.1:PORT/ for the module's tests."""
    out, proc = site
    if proc.returncode != 0:
        pytest.skip("the build failed (reported by tests/test_docs.py::test_mkdocs_build_strict)")
    handler = functools.partial(_QuietHandler, directory=str(out))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield out, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):                    # noqa: D401 - keep the test output clean
        pass


@pytest.fixture(scope="module")
def browser():
    executable = find_browser()
    if executable is None:
        pytest.skip("headless-browser check of the site not run: Chromium is not installed "
                    "(apt-get install -y chromium, or set GRANULAR_CHROMIUM to a Chromium/Chrome executable)")
    b = Browser(executable)
    yield b
    b.close()


def _pages(out: Path) -> list[str]:
    pages = sorted(p.relative_to(out).as_posix() for p in out.rglob("index.html")
                   if "javascripts" not in p.parts and "assets" not in p.parts)
    missing = [p for p in REPRESENTATIVE if p not in pages]
    assert not missing, f"pages the browser check must load are not in the site: {missing}"
    return pages


def test_every_page_stays_on_the_site_and_typesets_each_formula_once(served, browser):
    out, base = served
    problems, summary = [], {}
    shots = Path(os.environ["GRANULAR_SCREENSHOTS"]) if os.environ.get("GRANULAR_SCREENSHOTS") else None
    for page in _pages(out):
        browser.load(base + page)
        math = browser.evaluate(COUNT_FORMULAS)
        leaving = [u for u in browser.requests() if not u.startswith((base, "data:", "blob:", "about:"))]
        failed = browser.failures()
        summary[page] = dict(requests=len(browser.requests()), formulas=math["visible"])
        if leaving:
            problems.append(f"{page}: {len(leaving)} request(s) leave the site: {leaving[:5]}")
        if failed:
            problems.append(f"{page}: request(s) failed: {failed[:5]}")
        if math["nested"]:
            problems.append(f"{page}: {math['nested']} formula(s) typeset a second time, inside another "
                            f"formula or its assistive MathML ({math['containers']} mjx-container, "
                            f"{math['visible']} visible)")
        if math["not_once"]:
            problems.append(f"{page}: {math['not_once']} of its {math['arithmatex']} formulas do not hold "
                            f"exactly one typeset formula")
        if math["assistive"] != math["visible"]:
            problems.append(f"{page}: {math['visible'] - math['assistive']} formula(s) without the MathML that "
                            f"screen readers read (mjx-assistive-mml)")
        if math["blank"]:
            problems.append(f"{page}: {math['blank']} formula(s) typeset but drawn blank (zero width: the "
                            f"characters' styles are missing)")
        if math["raw_tex"]:
            problems.append(f"{page}: TeX left untypeset: {math['raw_tex'][:3]}")
        if (math["arithmatex"] or math["notebook_math"]) and not math["mathjax"]:
            problems.append(f"{page}: has formulas but MathJax did not load")
        if shots is not None and page in SCREENSHOTS:
            shots.mkdir(parents=True, exist_ok=True)
            browser.screenshot(shots / SCREENSHOTS[page], full_page=True)
    assert not problems, "\n".join(problems)
    # the check looked at something: the paper's formulas and a tutorial's were found and typeset
    assert summary["paper/index.html"]["formulas"] >= 10, summary["paper/index.html"]
    assert summary["tutorials/01_two_disks_collide/index.html"]["formulas"] >= 3, \
        summary["tutorials/01_two_disks_collide/index.html"]
    assert all(v["requests"] > 1 for v in summary.values()), "a page loaded nothing (no CSS or script?)"


def test_the_check_sees_a_request_leaving_and_a_formula_typeset_twice(served, browser, tmp_path):
    """The counting itself: a page (served with the site) that fetches from another host and typesets a
    formula twice is caught on both counts."""
    out, base = served
    probe = out / "_probe_offline.html"
    probe.write_text(
        '<!DOCTYPE html><html><head><link rel="stylesheet" href="https://fonts.googleapis.com/css?family=Roboto"></head><body>'
        '<article><span class="arithmatex">\\(a\\)</span><span class="arithmatex"><mjx-container>'
        '<mjx-assistive-mml><mjx-container></mjx-container></mjx-assistive-mml></mjx-container></span>'
        '<p>left as text: \\(b\\)</p></article></body></html>', encoding="utf-8")
    try:
        browser.load(base + probe.name)
        math = browser.evaluate(COUNT_FORMULAS)
        leaving = [u for u in browser.requests() if not u.startswith((base, "data:", "blob:", "about:"))]
    finally:
        probe.unlink()
    assert leaving == ["https://fonts.googleapis.com/css?family=Roboto"]
    assert math["nested"] == 1 and math["visible"] == 1 and math["not_once"] == 1
    assert math["raw_tex"] and not math["mathjax"]
