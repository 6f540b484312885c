"""The served page's test machinery, shared by the GUI tests: `covana gui` in its own process
group (every process of it checked gone afterwards), and Debian's headless chromium driven
over the DevTools protocol (tornado's websocket client, Streamlit's own web server library:
no browser download, no extra package).

Without a chromium on the machine (``apt-get install chromium``; ``.ci/run`` installs it
as root) the browser tests skip with :data:`NO_CHROMIUM`, never pass silently.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
#: the skip reason, in the ``-ra`` summary of every run without a browser (pip cannot install it)
NO_CHROMIUM = ("Debian's chromium is not installed (the served-page tests drive it; "
               "it is not a pip package): apt-get install chromium")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def live_in_group(pgid: int) -> list:
    """(pid, command) of every process of process group ``pgid`` that is not a zombie (/proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        state, _ppid, pgrp = stat[stat.rindex(")") + 2:].split()[:3]
        if int(pgrp) == pgid and state != "Z":
            out.append((int(d.name), cmd))
    return out


def end_group(pgid: int, grace_s: float = 30.0) -> None:
    """SIGTERM the whole group, then SIGKILL what is left after ``grace_s``."""
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + wait
        while live_in_group(pgid) and time.monotonic() < deadline:
            time.sleep(0.2)
        if not live_in_group(pgid):
            return


@contextlib.contextmanager
def served(port: int, *extra: str):
    """`covana gui` on ``port`` (and the ``extra`` options) in its own process group; the whole
    group ends on exit, and the exit fails if any process of it is still alive (Streamlit is a
    grandchild)."""
    proc = subprocess.Popen([sys.executable, "-m", "covana.app.cli", "gui", "--headless", "--port", str(port),
                             *extra], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    pgid = proc.pid  # a new session: its leader's pid is the group id
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=2) as r:
                    assert r.read().decode().strip() == "ok"
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"covana gui did not come up on port {port} (exit status {proc.poll()})")
                time.sleep(0.5)
        yield pgid
    finally:
        end_group(pgid)
        proc.wait(timeout=30)
    left = live_in_group(pgid)
    assert not left, f"processes of `covana gui` left running: {left}"


@contextlib.contextmanager
def chromium_page(url: str, profile: Path):
    """Headless chromium on ``url`` (its profile in the folder ``profile``): yields the DevTools
    websocket URL of its page; the browser's process group ends on exit."""
    devtools = free_port()
    browser = subprocess.Popen([CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox",
                                f"--remote-debugging-port={devtools}", f"--user-data-dir={profile}", url],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{devtools}/json/list", timeout=2) as r:
                    pages = [t for t in json.load(r) if t["type"] == "page"]
                if pages:
                    break
            except OSError:
                pass
            if browser.poll() is not None or time.monotonic() > deadline:
                pytest.fail("chromium's DevTools endpoint did not come up")
            time.sleep(0.2)
        yield pages[0]["webSocketDebuggerUrl"]
    finally:
        end_group(browser.pid, grace_s=5)
        browser.wait(timeout=30)


#: The page's state: its text, whether Streamlit is running the script, the exception boxes,
#: metrics and images shown.
STATE = ("JSON.stringify({title: document.title, text: document.body ? document.body.innerText : '',"
         " running: !!document.querySelector('[data-testid=stStatusWidgetRunningIcon]'),"
         " exceptions: document.querySelectorAll('[data-testid=stException]').length,"
         " metrics: document.querySelectorAll('[data-testid=stMetric]').length,"
         " images: document.querySelectorAll('[data-testid=stImage] img, [data-testid=stImage]').length})")


class Page:
    """One page over the DevTools protocol (inside ``async with Page(ws_url, timeout_s)``):
    evaluate JavaScript, wait for a condition, click and type as a user, screenshot.  Every
    wait ends at the one deadline ``timeout_s`` after the start."""

    def __init__(self, ws_url: str, timeout_s: float):
        self.ws_url, self.deadline = ws_url, time.monotonic() + timeout_s
        self._ids = iter(range(1, 10 ** 9))

    async def __aenter__(self):
        from tornado.websocket import websocket_connect  # Streamlit's own web server library

        self.ws = await websocket_connect(self.ws_url, max_message_size=1 << 27)
        return self

    async def __aexit__(self, *exc):
        self.ws.close()

    async def call(self, method: str, **params) -> dict:
        n = next(self._ids)
        self.ws.write_message(json.dumps({"id": n, "method": method, "params": params}))
        while True:
            msg = json.loads(await self.ws.read_message())
            if msg.get("id") == n:
                return msg.get("result", {})

    async def value(self, expr: str):
        """The JSON value that the JavaScript ``expr`` returns as a string (None for null)."""
        r = await self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        v = r.get("result", {}).get("value")
        return None if v is None else json.loads(v)

    async def until(self, expr: str, ok=lambda v: True):
        """``expr``'s value once ``ok`` holds for it (polled every 0.5 s), or its last value at
        the deadline."""
        while time.monotonic() < self.deadline:
            v = await self.value(expr)
            if v is not None and ok(v):
                return v
            await asyncio.sleep(0.5)
        return await self.value(expr)

    async def settled(self, ok=lambda s: True) -> dict:
        """The page's :data:`STATE` once Streamlit has stopped running and ``ok`` holds."""
        return await self.until(STATE, lambda s: not s["running"] and ok(s))

    async def click(self, at: dict) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            await self.call("Input.dispatchMouseEvent", type=kind, x=at["x"], y=at["y"], button="left", clickCount=1)

    async def key(self, key: str, code: str, vk: int) -> None:
        for kind in ("keyDown", "keyUp"):
            await self.call("Input.dispatchKeyEvent", type=kind, key=key, code=code, windowsVirtualKeyCode=vk)

    async def type_text(self, text: str) -> None:
        await self.call("Input.insertText", text=text)

    async def screenshot(self, out: Path) -> None:
        shot = await self.call("Page.captureScreenshot", format="png")
        Path(out).write_bytes(base64.b64decode(shot["data"]))


def centre_of(selector_js: str) -> str:
    """JavaScript returning the centre of the element ``selector_js`` evaluates to (scrolled
    into view), or null."""
    return (f"(() => {{const e = {selector_js}; if (!e) return null; e.scrollIntoView({{block: 'center'}});"
            " const r = e.getBoundingClientRect(); return JSON.stringify({x: r.x + r.width / 2,"
            " y: r.y + r.height / 2});})()")


def tab_js(label: str) -> str:
    """JavaScript for the tab labelled ``label``."""
    return f"[...document.querySelectorAll('[role=tab]')].find(e => e.innerText.trim() === {json.dumps(label)})"


# -------------------------------------------------------------------------------------------------
# the page in Streamlit's test harness (AppTest)

def app_page(timeout_s: float = 180):
    """The page run once in Streamlit's AppTest."""
    from streamlit.testing.v1 import AppTest

    from covana.app.gui import APP

    at = AppTest.from_file(str(APP), default_timeout=timeout_s)
    at.run()
    return at


def no_trouble(at) -> None:
    """No exception and no red line on the page."""
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, [e.value for e in at.error]
