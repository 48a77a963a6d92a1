"""A page's screenshot, by the system's headless Chromium, for the docs' pictures.

* :func:`screenshot`: a self-contained page (``report.html``) by Chromium's own command line
  (``--headless --screenshot``, a virtual-time budget so its JavaScript has drawn);
* :func:`live_screenshot`: a Bokeh server page (the live view), through Selenium (the test
  extra), once its document holds data: a websocket's data does not arrive in virtual time.

A blank picture is an error, not a file.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from hil.errors import HilError

__all__ = ["browser_path", "live_screenshot", "screenshot"]

_NAMES = ("chromium", "chromium-browser", "google-chrome")


def browser_path() -> str | None:
    """The first Chromium on PATH, or None."""
    for name in _NAMES:
        if (path := shutil.which(name)) is not None:
            return path
    return None


def screenshot(page: str | Path, out_png: str | Path, width: int = 1100, height: int = 1500,
               budget_ms: int = 10_000) -> Path:
    """``out_png`` of ``page`` (a file or a URL) at ``width`` x ``height`` pixels."""
    chromium = browser_path()
    if chromium is None:
        raise HilError("a screenshot needs Chromium: apt-get install chromium")
    url = page if isinstance(page, str) and "://" in page else Path(page).resolve().as_uri()
    target = Path(out_png).resolve()
    with tempfile.TemporaryDirectory() as profile:  # no state shared with another run
        done = subprocess.run(
            [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
             f"--user-data-dir={profile}", f"--window-size={width},{height}",
             f"--virtual-time-budget={budget_ms}", f"--screenshot={target}", url],
            capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or not target.exists():
        raise HilError(f"screenshot of {url}: chromium failed ({done.stderr.strip()[-200:]})")
    _not_blank(target, url)
    return target


def live_screenshot(url: str, out_png: str | Path, ready_js: str, width: int = 1100,
                    height: int = 1900, timeout_s: float = 60.0) -> Path:
    """``out_png`` of the page at ``url`` once ``ready_js`` (a JavaScript expression)
    is true."""
    chromium = browser_path()
    driver_path = shutil.which("chromedriver")
    if chromium is None or driver_path is None:
        raise HilError("a live screenshot needs Chromium and its driver: apt-get install "
                       "chromium chromium-driver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.options import Options
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.support.ui import WebDriverWait
    except ImportError:
        raise HilError("a live screenshot needs Selenium: pip install "
                       "'antishuffle-hil[browser]'") from None
    opts = Options()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                f"--window-size={width},{height}"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(options=opts, service=Service(driver_path))
    target = Path(out_png).resolve()
    try:
        driver.get(url)
        guarded = f"try {{ return {ready_js}; }} catch (e) {{ return false; }}"
        WebDriverWait(driver, timeout_s, poll_frequency=0.1).until(
            lambda d: d.execute_script(guarded))
        driver.save_screenshot(str(target))
    finally:
        driver.quit()
    _not_blank(target, url)
    return target


def _not_blank(png: Path, url: str) -> None:
    import matplotlib.image as mpimg

    rgb = mpimg.imread(png)[..., :3]
    if float((rgb.mean(axis=2) < 0.8).mean()) < 0.005:
        png.unlink()
        raise HilError(f"screenshot of {url}: the page drew nothing")
