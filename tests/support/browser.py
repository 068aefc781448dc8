"""A real headless Chromium for the HTML-page tests (and for the docs' screenshot script).

Debian's ``chromium`` driven by Selenium through Debian's ``chromium-driver``
(``/usr/bin/chromedriver``: Selenium Manager cannot download a driver offline). ``.ci/run``
installs both when they are missing; a test never skips without them, it fails saying what to
install (:func:`require_browser`).

:class:`Browser` opens local pages (``file://``) and reads what a user would see: console
errors, images that did not load, the ``data-value`` numbers of the tables, rows hidden by a
filter, and screenshots as RGB arrays.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
INSTALL = "apt-get install -y chromium chromium-driver"
#: Flags that work offline, as root, without a GPU.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars")


class BrowserMissingError(RuntimeError):
    """Chromium, its driver or Selenium is not installed."""


def require_browser() -> None:
    """Raise :class:`BrowserMissingError` naming what to install when the browser is missing."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not (os.path.isfile(p) and os.access(p, os.X_OK))]
    if missing:
        raise BrowserMissingError(f"{', '.join(missing)} not found: the browser tests need Debian's Chromium and "
                                  f"its WebDriver; install them with `{INSTALL}` (.ci/run does)")
    try:
        import selenium  # noqa: F401
    except ImportError:
        raise BrowserMissingError("selenium is not installed; pip install -e '.[test]'") from None


#: Instead of ``--disable-gpu``: WebGL 2 on the CPU (SwiftShader), for pages that draw with WebGL
#: (rerun's web viewer).
WEBGL_FLAGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist")


class Browser:
    """One headless Chromium window of ``width`` x ``height`` CSS pixels, with a fresh profile
    (``webgl``: software WebGL instead of no GPU)."""

    def __init__(self, width: int = 1280, height: int = 900, webgl: bool = False):
        require_browser()
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self._profile = tempfile.mkdtemp(prefix="orbit-chromium-")
        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        flags = tuple(f for f in FLAGS if f != "--disable-gpu") + WEBGL_FLAGS if webgl else FLAGS
        for flag in flags + (f"--user-data-dir={self._profile}", f"--window-size={width},{height}"):
            opts.add_argument(flag)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        try:
            self.driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
        except Exception:
            shutil.rmtree(self._profile, ignore_errors=True)
            raise
        # a slow, shared machine: WebDriver calls (a screenshot of a WebGL page) may take minutes
        self.driver.command_executor._client_config.timeout = 300
        self.driver.set_page_load_timeout(120)

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ pages

    def open(self, path) -> list[dict]:
        """Load a local page and wait until it and its images are loaded; returns the console
        entries logged while loading (see :meth:`console_errors`)."""
        self.driver.get_log("browser")  # drop what an earlier page logged
        self.driver.get(Path(path).resolve().as_uri())
        self.driver.execute_async_script(
            "var done = arguments[arguments.length - 1];"
            "Promise.all(Array.from(document.images).map(function (i) {"
            "  return i.complete ? 0 : new Promise(function (r) { i.onload = i.onerror = r; }); }))"
            ".then(function () { done(true); });")
        return self.driver.get_log("browser")

    def console_errors(self, entries=None) -> list[dict]:
        """Console entries of level SEVERE (JavaScript errors, failed loads) since the last call."""
        entries = self.driver.get_log("browser") if entries is None else entries
        return [e for e in entries if e.get("level") == "SEVERE"]

    def js(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def images(self) -> list[dict]:
        """Every ``<img>``: its ``src`` attribute and ``naturalWidth`` (0: it did not load)."""
        return self.js("return Array.from(document.images).map(function (i) {"
                       " return {src: i.getAttribute('src'), naturalWidth: i.naturalWidth}; });")

    def data_values(self, selector: str = "[data-value]") -> list[dict]:
        """Every element matching ``selector``: ``value`` (``json.loads`` of its ``data-value``),
        ``path`` (``json.loads`` of its ``data-json``, or None), ``text`` (as shown)."""
        raw = self.js("var sel = arguments[0]; return Array.from(document.querySelectorAll(sel)).map(function (e) {"
                      " return [e.getAttribute('data-value'), e.getAttribute('data-json'), e.textContent]; });",
                      selector)
        return [{"value": json.loads(v), "path": None if p is None else json.loads(p), "text": t} for v, p, t in raw]

    def select(self, select_id: str, value: str) -> None:
        """Choose ``value`` in the ``<select id=select_id>`` as a user would (fires ``change``)."""
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support.ui import Select

        Select(self.driver.find_element(By.ID, select_id)).select_by_value(value)

    def click(self, css: str) -> None:
        from selenium.webdriver.common.by import By

        self.driver.find_element(By.CSS_SELECTOR, css).click()

    def rows(self, table_id: str, attr: str = "data-clip") -> list[tuple[str, bool]]:
        """(``attr`` of each body row, shown) of table ``table_id``, in the page's order; shown is
        what the browser lays out (``offsetParent`` not null), not an attribute."""
        return [tuple(x) for x in self.js(
            "var attr = arguments[1];"
            "return Array.from(document.getElementById(arguments[0]).tBodies[0].rows).map(function (r) {"
            " return [r.getAttribute(attr), r.offsetParent !== null]; });", table_id, attr)]

    def screenshot(self, path=None, full_page: bool = False) -> np.ndarray:
        """The window (``full_page``: the whole page, resizing the window to it) as RGB uint8
        (H, W, 3); also written to ``path`` as PNG when given."""
        import cv2

        if full_page:
            w = self.js("return Math.max(document.documentElement.scrollWidth, window.innerWidth);")
            h = self.js("return document.documentElement.scrollHeight;")
            self.driver.set_window_size(int(w), int(min(h, 8000)) + 100)
        from selenium.common.exceptions import TimeoutException

        for attempt in range(5):  # a page busy drawing (WebGL on the CPU) may miss chromedriver's 10 s
            try:
                png = self.driver.get_screenshot_as_png()
                break
            except TimeoutException:
                if attempt == 4:
                    raise
        if path is not None:
            Path(path).write_bytes(png)
        bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


    def wait_for_drawing(self, timeout: float = 90.0, min_std: float = 5.0, region=None) -> np.ndarray:
        """Screenshots until one (or its ``region``, ``(y0, y1, x0, x1)``) has a pixel std above
        ``min_std`` (a canvas that has drawn); returns it, or raises ``TimeoutError``."""
        import time

        end = time.monotonic() + timeout
        while True:
            shot = self.screenshot()
            part = shot if region is None else shot[region[0]:region[1], region[2]:region[3]]
            if part.std() > min_std:
                return shot
            if time.monotonic() > end:
                raise TimeoutError(f"nothing drawn within {timeout} s (pixel std {part.std():.2f})")
            time.sleep(1.0)


@contextlib.contextmanager
def browser(width: int = 1280, height: int = 900, webgl: bool = False):
    """``with browser() as b: b.open(page)``."""
    b = Browser(width, height, webgl)
    try:
        yield b
    finally:
        b.close()


def json_at(data, path):
    """``data[path[0]][path[1]]...`` (the value a ``data-json`` path names)."""
    for k in path:
        data = data[k]
    return data


def wait_for_port(port: int, timeout: float = 60.0, host: str = "127.0.0.1") -> None:
    """Wait until a server accepts connections on ``host:port`` (raises ``TimeoutError``)."""
    import socket
    import time

    end = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, port), timeout=1):
                return
        except OSError:
            if time.monotonic() > end:
                raise TimeoutError(f"nothing listens on {host}:{port} after {timeout} s") from None
            time.sleep(0.2)
