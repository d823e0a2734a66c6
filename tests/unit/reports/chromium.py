"""A real headless Chromium for report tests, driven over the DevTools protocol.

:func:`load_page` opens a local file in a fresh browser profile with the network
switched off from the browser's side (background networking, component updates, sync),
records every request the page makes, every console message and uncaught exception,
evaluates a script in the page after the load event and takes a screenshot.
:func:`chromium_or_skip` finds the browser or skips the test, saying why.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--disable-default-apps", "--mute-audio",
         "--hide-scrollbars", "--window-size=1200,900", "--remote-debugging-port=0"]


def chromium_or_skip() -> str:
    """The Chromium executable, or skip the test with the reason."""
    for name in (os.environ.get("MAVPOST_CHROMIUM", ""), "chromium", "chromium-browser",
                 "google-chrome"):
        if name and shutil.which(name):
            return str(shutil.which(name))
    pytest.skip("no Chromium on this machine (install the Debian package 'chromium', or set "
                "MAVPOST_CHROMIUM to a Chromium executable)")


@dataclass
class PageResult:
    """What the browser saw."""

    requests: list[str] = field(default_factory=list)
    console: list[tuple[str, str]] = field(default_factory=list)  # (level, text)
    exceptions: list[str] = field(default_factory=list)
    value: Any = None
    screenshot_png: bytes = b""


def load_page(path: Path, script: str, timeout_s: float = 30.0) -> PageResult:
    """Open ``path`` (file://), run ``script`` (an expression returning JSON-able data)
    after the load event, and screenshot the page."""
    exe = chromium_or_skip()
    # websocket-client (a test extra): the DevTools protocol runs over a WebSocket
    websocket = pytest.importorskip("websocket", reason="websocket-client is not installed "
                                    "(pip install -e '.[test]')")
    profile = tempfile.mkdtemp(prefix="mavpost-chromium-")
    proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        port = _devtools_port(proc, timeout_s)
        targets = json.loads(urllib.request.urlopen(
            f"http://127.0.0.1:{port}/json/list", timeout=timeout_s).read())
        page = next(t for t in targets if t.get("type") == "page")
        ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=timeout_s,
                                         suppress_origin=True)
        try:
            return _drive(ws, path, script, timeout_s)
        finally:
            ws.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


def _devtools_port(proc: subprocess.Popen[str], timeout_s: float) -> int:
    assert proc.stderr is not None
    t_end = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < t_end:
        line = proc.stderr.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        seen.append(line)
        m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
        if m:
            return int(m.group(1))
    raise RuntimeError("Chromium did not start its DevTools endpoint: " + "".join(seen[-5:]))


class _Cdp:
    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.next_id = 0
        self.events: list[dict[str, Any]] = []

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        my = self.next_id
        self.ws.send(json.dumps({"id": my, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg.get("result", {}))
            if "method" in msg:
                self.events.append(msg)

    def wait_for(self, method: str, timeout_s: float) -> None:
        t_end = time.monotonic() + timeout_s
        if any(e["method"] == method for e in self.events):
            return
        while time.monotonic() < t_end:
            msg = json.loads(self.ws.recv())
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == method:
                    return
        raise TimeoutError(f"no {method} within {timeout_s} s")


def _drive(ws: Any, path: Path, script: str, timeout_s: float) -> PageResult:
    cdp = _Cdp(ws)
    for domain in ("Page", "Network", "Runtime", "Log"):
        cdp.call(f"{domain}.enable")
    cdp.call("Page.navigate", url=path.resolve().as_uri())
    cdp.wait_for("Page.loadEventFired", timeout_s)
    value = cdp.call("Runtime.evaluate", expression=script, returnByValue=True)
    shot = cdp.call("Page.captureScreenshot", format="png", captureBeyondViewport=False)
    res = PageResult(value=value.get("result", {}).get("value"),
                     screenshot_png=base64.b64decode(shot["data"]))
    for e in cdp.events:
        p = e.get("params", {})
        if e["method"] == "Network.requestWillBeSent":
            res.requests.append(str(p["request"]["url"]))
        elif e["method"] == "Runtime.consoleAPICalled":
            res.console.append((str(p.get("type")), " ".join(
                str(a.get("value", a.get("description", ""))) for a in p.get("args", []))))
        elif e["method"] == "Log.entryAdded":
            res.console.append((str(p["entry"].get("level")), str(p["entry"].get("text"))))
        elif e["method"] == "Runtime.exceptionThrown":
            res.exceptions.append(str(p.get("exceptionDetails", {}).get("text")))
    return res
