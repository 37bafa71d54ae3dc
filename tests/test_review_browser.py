"""A headless Chromium driven over the DevTools protocol, for the flight review's browser tests.

Debian's `chromium` (installed by .ci/run where missing) is started with its own profile folder and a free
debugging port; the test talks to the page over a websocket (tornado's client: Bokeh depends on tornado).
The tests here check the harness itself: that it sees a script error and a network request, so a browser
test that finds neither means something.
"""

from __future__ import annotations

import asyncio
import base64
import json
import re
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")

FIND_JS = """(() => {
  function find(root, cls) {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains(cls)) { return el; }
      if (el.shadowRoot) { const f = find(el.shadowRoot, cls); if (f) { return f; } }
    }
    return null;
  }
  const el = find(document, %s);
  return el ? el.innerText : null;
})()"""


COUNT_JS = """(() => {
  function count(root, sel) {
    let n = root.querySelectorAll(sel).length;
    for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) { n += count(el.shadowRoot, sel); } }
    return n;
  }
  return count(document, %s);
})()"""


class Browser:
    """One headless Chromium with one page; console errors, exceptions and requested URLs are collected."""

    def __init__(self, profile: Path, width: int = 1300, height: int = 1000) -> None:
        from tornado.websocket import websocket_connect

        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
             f"--user-data-dir={profile}", "--remote-debugging-port=0", f"--window-size={width},{height}",
             "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            port = self._port(profile)
            req = urllib.request.Request(f"http://127.0.0.1:{port}/json/new?about:blank", method="PUT")
            with urllib.request.urlopen(req, timeout=10) as f:
                target = json.load(f)
            self.loop = asyncio.new_event_loop()
            url = target["webSocketDebuggerUrl"]

            async def connect():
                return await websocket_connect(url, max_message_size=1 << 28)

            self.ws = self.loop.run_until_complete(connect())
        except BaseException:
            self.close()
            raise
        self.next_id, self.events = 0, []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")

    def _port(self, profile: Path, timeout: float = 30.0) -> int:
        """The debugging port Chromium chose (it writes it to DevToolsActivePort in its profile)."""
        deadline = time.monotonic() + timeout
        marker = profile / "DevToolsActivePort"
        while time.monotonic() < deadline:
            if marker.exists() and marker.read_text().strip():
                return int(marker.read_text().split()[0])
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited: {self.proc.stderr.read()[-2000:]}")
            time.sleep(0.1)
        raise TimeoutError("chromium did not open its debugging port")

    def call(self, method: str, timeout: float = 30.0, **params):
        """Send one command and return its result; events that arrive meanwhile are kept."""
        self.next_id += 1
        me = self.next_id
        payload = json.dumps({"id": me, "method": method, "params": params})

        async def send():
            await self.ws.write_message(payload)

        async def receive():
            return await asyncio.wait_for(self.ws.read_message(), timeout)

        self.loop.run_until_complete(send())
        while True:
            raw = self.loop.run_until_complete(receive())
            if raw is None:
                raise ConnectionError("chromium closed the DevTools connection")
            msg = json.loads(raw)
            if msg.get("id") == me:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def open(self, path: Path, ready_js: str, timeout: float = 60.0) -> None:
        """Navigate to a file and wait until `ready_js` is true in the page."""
        self.call("Page.navigate", url=path.resolve().as_uri())
        self.wait_for(ready_js, timeout)

    def evaluate(self, expr: str):
        """The value of a JavaScript expression in the page."""
        res = self.call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expr[:80]}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def wait_for(self, expr: str, timeout: float = 30.0):
        """Poll an expression until it is truthy; its value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(expr)
            if value:
                return value
            time.sleep(0.1)
        raise TimeoutError(f"never true in the page: {expr[:120]}")

    def text_of(self, css_class: str) -> str | None:
        """innerText of the first element with this class, looked for through the shadow roots Bokeh renders in."""
        return self.evaluate(FIND_JS % json.dumps(css_class))

    def wait_text(self, css_class: str, timeout: float = 30.0) -> str:
        """The text of the first element with this class, once Bokeh has rendered it."""
        return self.wait_for(FIND_JS % json.dumps(css_class), timeout)

    def count(self, selector: str) -> int:
        """Elements matching a CSS selector, in the document and every shadow root."""
        return int(self.evaluate(COUNT_JS % json.dumps(selector)))

    def press(self, key: str, code: int) -> None:
        """A real key press (down and up) sent to the page."""
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, code=key, windowsVirtualKeyCode=code)

    def screenshot(self, path: Path) -> Path:
        """The whole page as PNG."""
        res = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
        path.write_bytes(base64.b64decode(res["data"]))
        return path

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        out = []
        for ev in self.events:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.exceptionThrown":
                details = p["exceptionDetails"]
                out.append(details.get("exception", {}).get("description") or details.get("text", ""))
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in p.get("args", [])))
            elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def requests(self) -> list[str]:
        """Every URL the page asked for."""
        return [ev["params"]["request"]["url"] for ev in self.events if ev.get("method") == "Network.requestWillBeSent"]

    def close(self) -> None:
        """End the browser (the process this object started)."""
        try:
            if getattr(self, "ws", None) is not None:
                self.ws.close()
        finally:
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(10)
            if getattr(self, "loop", None) is not None:
                self.loop.close()


def offline(urls: list[str]) -> list[str]:
    """The requested URLs that leave the machine (anything but file:, data:, blob:, about:)."""
    return [u for u in urls if not re.match(r"^(file|data|blob|about|chrome-error):", u)]


@pytest.fixture
def browser(tmp_path):
    """A headless Chromium, ended after the test."""
    b = Browser(tmp_path / "profile")
    try:
        yield b
    finally:
        b.close()


@needs_chromium
def test_the_harness_sees_script_errors_and_network_requests(browser, tmp_path):
    page = tmp_path / "bad.html"
    page.write_text("<html><body><p class='x'>hello</p><img src='http://127.0.0.1:9/nothing.png'>"
                    "<script>console.error('boom'); undefined_function();</script></body></html>")
    browser.open(page, "document.readyState === 'complete'")
    assert browser.text_of("x") == "hello"
    errors = browser.errors()
    assert any("boom" in e for e in errors) and any("undefined_function" in e for e in errors), errors
    assert offline(browser.requests()) == ["http://127.0.0.1:9/nothing.png"]
    assert browser.screenshot(tmp_path / "bad.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
