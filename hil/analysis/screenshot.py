"""A page's screenshot, by the system's headless Chromium (its command line, no driver).

For the docs' pictures of ``report.html`` and the live view: ``chromium --headless
--screenshot`` with a virtual-time budget, so the page's JavaScript has drawn before the shot.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from hil.errors import HilError

__all__ = ["browser_path", "screenshot"]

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
    return target
