"""Headless Chromium (the OS package) for checking viewer pages: screenshot and final DOM.

Used by the tests and ``bench/view.py``. Chromium runs with SwiftShader (software WebGL, no GPU),
no sandbox (CI runs as root), all host names unresolvable (a page that tried to fetch anything
would log ``net::ERR_NAME_NOT_RESOLVED``), console output on stderr.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from grnfactory.errors import GrnFactoryError

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class BrowserError(GrnFactoryError):
    """No headless browser, or it failed."""


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable ($GRN_CHROMIUM first), or None."""
    env = os.environ.get("GRN_CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CANDIDATES:
        p = shutil.which(name)
        if p:
            return p
    return None


@dataclass(frozen=True)
class PageRun:
    """One headless load: the DOM after scripts ran, Chromium's log, and the screenshot (if asked)."""

    dom: str
    log: str
    screenshot: Path | None

    def status(self) -> dict[str, str]:
        """The attributes of the page's ``#grn-status`` element (data-ready, data-errors, ...)."""
        m = re.search(r'<div id="grn-status"([^>]*)>', self.dom)
        return dict(re.findall(r'([\w-]+)="([^"]*)"', m.group(1))) if m else {}

    def debug(self) -> str:
        m = re.search(r'<pre id="grn-debug"[^>]*>([^<]*)</pre>', self.dom)
        return m.group(1) if m else ""

    def console_errors(self) -> list[str]:
        """Console lines Chromium logged at error level, and uncaught exceptions."""
        out = []
        for line in self.log.splitlines():
            if ":CONSOLE" in line and ("Uncaught" in line or "Error" in line.split('"', 1)[-1][:40]):
                out.append(line)
            elif "net::ERR_" in line:
                out.append(line)
        return out


def _base_args(chromium: str, width: int, height: int, budget_ms: int | None, wait_ms: int) -> list[str]:
    # virtual time runs the page's timers as fast as possible (tests); without it Chromium waits
    # wait_ms of real time, so the page's performance.now() readings are wall-clock (benchmarks)
    timing = [f"--virtual-time-budget={budget_ms}"] if budget_ms is not None else [f"--timeout={wait_ms}"]
    return [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--hide-scrollbars",
        "--no-first-run",
        "--disable-extensions",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        f"--window-size={width},{height}",
        "--enable-logging=stderr",
        "--v=0",
        *timing,
    ]


def load_page(
    html: Path,
    *,
    fragment: str = "",
    screenshot: Path | None = None,
    width: int = 1400,
    height: int = 820,
    budget_ms: int | None = 20000,
    wait_ms: int = 10000,
    timeout_s: float = 300.0,
) -> PageRun:
    """Open ``html`` (``#fragment`` appended) headless: dump the DOM, and take a PNG screenshot if
    ``screenshot`` is given (a second run; Chromium does one or the other per process).
    ``budget_ms``: virtual-time budget; None = real time, waiting ``wait_ms``."""
    chromium = find_chromium()
    if chromium is None:
        raise BrowserError("no Chromium found (install the OS package `chromium`, e.g. `apt-get install chromium`)")
    url = Path(html).resolve().as_uri() + (f"#{fragment}" if fragment else "")
    with tempfile.TemporaryDirectory(prefix="grn-chromium-") as prof:
        args = _base_args(chromium, width, height, budget_ms, wait_ms) + [f"--user-data-dir={prof}"]
        try:
            r = subprocess.run(args + ["--dump-dom", url], capture_output=True, text=True, timeout=timeout_s)
            log = r.stderr
            shot = None
            if screenshot is not None:
                screenshot = Path(screenshot)
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                s = subprocess.run(
                    args + [f"--screenshot={screenshot}", url], capture_output=True, text=True, timeout=timeout_s
                )
                log += s.stderr
                if not screenshot.is_file():
                    raise BrowserError(f"Chromium wrote no screenshot (exit {s.returncode})")
                shot = screenshot
        except subprocess.TimeoutExpired:
            raise BrowserError(f"Chromium did not finish within {timeout_s:.0f} s") from None
    if r.returncode != 0 and not r.stdout:
        raise BrowserError(f"Chromium failed (exit {r.returncode}): {r.stderr.strip()[-300:]}")
    return PageRun(r.stdout, log, shot)
