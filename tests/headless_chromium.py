"""A headless Chromium driven through the Chrome DevTools protocol, for the tests.

Chromium is started with ``--remote-debugging-pipe``: it reads protocol commands from its file
descriptor 3 and writes answers and events to descriptor 4, each message one JSON object ended
by a NUL byte. No port is opened and no package beyond the standard library is needed (the
same transport Playwright and Puppeteer use). A small ``sh`` wrapper puts the two pipes on
descriptors 3 and 4 of the browser.

Only what the HTML replay test needs is here: open a page in a fresh tab, collect its console
errors, uncaught exceptions and network requests, evaluate JavaScript and take screenshots.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executables tried, in order, on PATH (Debian's package installs ``/usr/bin/chromium``)."""

ROOT_FLAGS = (
    "--headless",
    "--no-sandbox",  # root (CI) cannot use the setuid sandbox
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--mute-audio",
    # WebGL without a GPU: SwiftShader through ANGLE (Chromium >= 137 needs the opt-in)
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--hide-scrollbars",
)
"""Flags for a headless browser run as root on a machine without a display or a GPU."""


def find_browser() -> str | None:
    """The first Chromium-like executable on PATH, or None."""
    for name in BROWSER_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


class BrowserError(RuntimeError):
    """The browser did not start, answered with an error, or did not answer in time."""


@dataclass
class PageEvents:
    """What a page did while it was open.

    Attributes:
        exceptions: Uncaught script exceptions (``Runtime.exceptionThrown``), as text.
        console_errors: ``console.error`` calls and browser log entries of level error.
        requests: URLs of every request the page made (``Network.requestWillBeSent``).
    """

    exceptions: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)


class HeadlessChromium:
    """One headless Chromium process with one tab, driven over the DevTools pipe.

    Use as a context manager; the profile lives in a fresh temporary folder that is removed
    with the browser.

    Args:
        executable: The browser (see :func:`find_browser`).
        width, height: Viewport size [CSS pixels].
        timeout_s: How long one command may take before :class:`BrowserError`.
    """

    def __init__(
        self, executable: str, width: int = 900, height: int = 700, timeout_s: float = 60.0
    ) -> None:
        self.executable = executable
        self.width, self.height = width, height
        self.timeout_s = timeout_s
        self.events = PageEvents()
        self._next_id = 0
        self._buffer = b""
        self._pending_events: list[dict[str, Any]] = []
        self._session: str | None = None

    # ------------------------------------------------------------------ process and transport

    def __enter__(self) -> HeadlessChromium:
        self._profile = tempfile.mkdtemp(prefix="safesync-chromium-")
        to_browser_read, self._to_browser = os.pipe()
        self._from_browser, from_browser_write = os.pipe()
        command = [
            "sh", "-c", 'exec "$0" "$@" 3<&0 4>&1 </dev/null >/dev/null', self.executable,
            *ROOT_FLAGS, f"--user-data-dir={self._profile}",
            f"--window-size={self.width},{self.height}", "--remote-debugging-pipe",
            "about:blank",
        ]  # fmt: skip
        self._stderr = tempfile.TemporaryFile()
        self._process = subprocess.Popen(
            command, stdin=to_browser_read, stdout=from_browser_write, stderr=self._stderr
        )
        os.close(to_browser_read)
        os.close(from_browser_write)
        try:
            self._open_tab()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._process.poll() is None:
            try:
                self._send("Browser.close", {}, session=False, wait=False)
                self._process.wait(timeout=10)
            except (BrowserError, OSError, subprocess.TimeoutExpired):
                self._process.kill()
                self._process.wait(timeout=10)
        for fd in (self._to_browser, self._from_browser):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._stderr.close()
        shutil.rmtree(self._profile, ignore_errors=True)

    def _browser_log(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read().decode(errors="replace")[-2000:]

    def _write(self, message: dict[str, Any]) -> None:
        data = json.dumps(message).encode() + b"\0"
        while data:
            written = os.write(self._to_browser, data)
            data = data[written:]

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise BrowserError(f"no answer from the browser in {self.timeout_s} s")
            ready, _, _ = select.select([self._from_browser], [], [], remaining)
            if not ready:
                continue
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise BrowserError(f"the browser closed its pipe:\n{self._browser_log()}")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def _send(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        *,
        session: bool = True,
        wait: bool = True,
    ) -> dict[str, Any]:
        """Sends one command and returns its ``result`` (events meanwhile are recorded)."""
        self._next_id += 1
        message: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if session and self._session is not None:
            message["sessionId"] = self._session
        self._write(message)
        if not wait:
            return {}
        deadline = time.monotonic() + self.timeout_s
        while True:
            answer = self._read_message(deadline)
            if answer.get("id") == self._next_id:
                if "error" in answer:
                    raise BrowserError(f"{method}: {answer['error']}")
                return answer.get("result", {})
            self._record(answer)

    def _record(self, event: dict[str, Any]) -> None:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text", "")
            self.events.exceptions.append(str(text))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            args = [str(a.get("value", a.get("description", ""))) for a in params.get("args", [])]
            self.events.console_errors.append(" ".join(args))
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            entry = params["entry"]
            self.events.console_errors.append(f"{entry.get('source')}: {entry.get('text')}")
        elif method == "Network.requestWillBeSent":
            self.events.requests.append(str(params.get("request", {}).get("url", "")))
        self._pending_events.append(event)

    def _open_tab(self) -> None:
        target = self._send("Target.createTarget", {"url": "about:blank"}, session=False)
        attached = self._send(
            "Target.attachToTarget", {"targetId": target["targetId"], "flatten": True},
            session=False,
        )  # fmt: skip
        self._session = attached["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self._send(f"{domain}.enable")
        self._send(
            "Emulation.setDeviceMetricsOverride",
            {"width": self.width, "height": self.height, "deviceScaleFactor": 1, "mobile": False},
        )

    # ------------------------------------------------------------------ what the tests use

    def open(self, page: Path) -> None:
        """Loads a local file and waits until it has loaded (its ``load`` event has run)."""
        self.events = PageEvents()
        self._pending_events.clear()
        url = page.resolve().as_uri()
        navigated = self._send("Page.navigate", {"url": url})
        if navigated.get("errorText"):
            raise BrowserError(f"{url}: {navigated['errorText']}")
        deadline = time.monotonic() + self.timeout_s
        loaded = f"document.readyState === 'complete' && location.href === {json.dumps(url)}"
        while not self.evaluate(loaded):
            if time.monotonic() > deadline:
                raise BrowserError(f"{url} did not load in {self.timeout_s} s")
            time.sleep(0.05)

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (promises awaited).

        Raises:
            BrowserError: The expression threw (its message is in the error).
        """
        result = self._send(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
        )
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"{expression!r} threw: {text}")
        return result.get("result", {}).get("value")

    def next_frames(self, count: int = 2) -> None:
        """Waits until the page has drawn ``count`` more animation frames."""
        self.evaluate(
            f"new Promise(done => {{ let left = {int(count)}; const tick = () => "
            "(--left > 0 ? requestAnimationFrame(tick) : done(true)); "
            "requestAnimationFrame(tick); })"
        )

    def screenshot(self) -> np.ndarray:
        """The viewport as an RGB array, shape (height, width, 3)."""
        from PIL import Image

        shot = self._send("Page.captureScreenshot", {"format": "png"})
        with Image.open(io.BytesIO(base64.b64decode(shot["data"]))) as image:
            return np.asarray(image.convert("RGB"))
