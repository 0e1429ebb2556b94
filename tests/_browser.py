"""A headless Chromium driven over the DevTools protocol (CDP), for the 3-D view's tests.

Uses the system browser (Debian's ``chromium``; ``.ci/run`` installs it) and the
``websockets`` client that comes with viser; WebGL runs on SwiftShader (software), so no GPU
or display is needed. Console errors, uncaught exceptions and every requested URL are
collected from the protocol's events.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--hide-scrollbars", "--mute-audio")


def find_chromium() -> str | None:
    for c in CHROMIUM_CANDIDATES:
        path = c if os.path.isabs(c) else shutil.which(c)
        if path and os.access(path, os.X_OK):
            return path
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Browser:
    """One headless Chromium with one page; use as a context manager."""

    def __init__(self, width: int = 1280, height: int = 800,
                 executable: str | None = None) -> None:
        from websockets.sync.client import connect

        exe = executable or find_chromium()
        if exe is None:
            raise RuntimeError("no Chromium found")
        self._profile = tempfile.mkdtemp(prefix="ocl-chromium-")
        port = free_port()
        self._log = open(Path(self._profile) / "stderr.log", "wb")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._profile}", f"--remote-debugging-port={port}",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=self._log)
        deadline = time.monotonic() + 30
        targets: list[dict[str, Any]] = []
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    targets = [t for t in json.load(r) if t.get("type") == "page"]
                if targets:
                    break
            except OSError:
                pass
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        if not targets:
            self.close()
            raise RuntimeError("Chromium did not start its DevTools endpoint")
        self._ws = connect(targets[0]["webSocketDebuggerUrl"], max_size=None,
                           open_timeout=10)
        self._id = 0
        self.events: list[dict[str, Any]] = []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        ws = getattr(self, "_ws", None)
        if ws is not None:
            ws.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        shutil.rmtree(self._profile, ignore_errors=True)

    def _pump(self, timeout: float) -> dict[str, Any] | None:
        try:
            msg = json.loads(self._ws.recv(timeout=timeout))
        except TimeoutError:
            return None
        if "method" in msg:
            self.events.append(msg)
        return msg

    def call(self, method: str, timeout: float = 30.0, **params: Any) -> dict[str, Any]:
        self._id += 1
        mid = self._id
        self._ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self._pump(max(deadline - time.monotonic(), 0.01))
            if msg is not None and msg.get("id") == mid:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
        raise TimeoutError(method)

    def wait(self, seconds: float) -> None:
        """Let the page run ``seconds`` while collecting its events."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self._pump(left)

    def goto(self, url: str, settle: float = 0.0) -> None:
        self.call("Page.navigate", url=url)
        self.wait(settle)

    def evaluate(self, expression: str) -> Any:
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True,
                      awaitPromise=True)
        return r.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout: float = 30.0) -> Any:
        """Poll a JavaScript expression until it is truthy; its value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            v = self.evaluate(expression)
            if v:
                return v
            self.wait(0.25)
        raise TimeoutError(expression)

    def click(self, expression: str) -> None:
        """Click, with the mouse as a user would, the middle of the element a JavaScript
        expression gives (scrolled into view first)."""
        xy = self.evaluate(f"(() => {{ const e = {expression}; if (!e) return null; "
                           f"e.scrollIntoView({{block: 'center'}}); const r = "
                           f"e.getBoundingClientRect(); return [r.x + r.width / 2, "
                           f"r.y + r.height / 2]; }})()")
        if not xy:
            raise LookupError(expression)
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=xy[0], y=xy[1],
                      button="left", clickCount=1)

    def type_into(self, expression: str, text: str) -> None:
        """Replace the text of the input element a JavaScript expression gives, typed as
        a user types (focus, select all, insert the text, Tab away)."""
        focused = self.evaluate(f"(() => {{ const e = {expression}; if (!e) return false; "
                                f"e.scrollIntoView({{block: 'center'}}); e.focus(); e.select(); "
                                f"return document.activeElement === e; }})()")
        if not focused:
            raise LookupError(expression)
        self.call("Input.insertText", text=text)
        self.press("Tab", 9)

    def press(self, key: str, code: int) -> None:
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, code=key,
                      windowsVirtualKeyCode=code, nativeVirtualKeyCode=code)

    def screenshot(self, path: str | Path | None = None) -> bytes:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        if path is not None:
            Path(path).write_bytes(png)
        return png

    def console_errors(self) -> list[str]:
        out = []
        for e in self.events:
            m, p = e["method"], e.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description", "")))
                                    for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                out.append(str(p.get("exceptionDetails", {}).get("exception", {})
                               .get("description", p)))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def requested_urls(self) -> list[str]:
        return [e["params"]["request"]["url"] for e in self.events
                if e["method"] == "Network.requestWillBeSent"]


def pixels(png: bytes) -> Any:
    """A screenshot as an (H, W, 3) integer array."""
    import io

    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def canvas_region(img: Any) -> Any:
    """The 3-D canvas left of the docked panel, clear of the notification and the axes."""
    return img[160:700, 80:860]


def greens(region: Any) -> int:
    """Pixels of the default scene's green target under the view's lighting."""
    r, g, b = region[..., 0], region[..., 1], region[..., 2]
    return int(((g > 110) & (g > r + 50) & (g > b + 50)).sum())


def shelf_browns(region: Any) -> int:
    """The walls' STATIC_COLOR (#b89a72) under the view's lighting: r > g > b, warm."""
    r, g, b = region[..., 0], region[..., 1], region[..., 2]
    return int(((r > g + 8) & (g > b + 8) & (r - b > 35) & (r > 90)).sum())


def drawn(region: Any) -> bool:
    """The default scene is drawn (faded in): its target and its shelf show."""
    return greens(region) > 30 and shelf_browns(region) > 2000


def local(url: str) -> bool:
    """A URL of this machine (the page must fetch nothing from anywhere else)."""
    return url.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:", "blob:", "about:",
                           "file://"))
