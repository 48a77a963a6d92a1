"""A headless Chromium for the browser tests: Debian's ``chromium`` and ``chromium-driver``
(``.ci/run`` installs them), driven by Selenium. Without them a local run skips those tests
and says why (``-ra``); under ``CI=true`` a missing browser fails them."""

from __future__ import annotations

import io
import os
import shutil
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

BROWSER_BINARIES = ("chromium", "chromedriver")


class Browser:
    """The driver, and what the tests read off a page."""

    def __init__(self, driver: Any) -> None:
        self.driver = driver

    def open(self, url: str) -> None:
        """Load ``url``; what an earlier page logged is dropped first, so :meth:`errors`
        speaks of this page only."""
        self.driver.get_log("browser")
        self.driver.get(url)

    def errors(self) -> list[str]:
        """The console's SEVERE messages (JavaScript errors) since the last call."""
        return [e["message"] for e in self.driver.get_log("browser") if e["level"] == "SEVERE"]

    def pixels(self) -> np.ndarray:
        """The viewport as an RGB array of 0-1 floats."""
        import matplotlib.image as mpimg

        png = self.driver.get_screenshot_as_png()
        return mpimg.imread(io.BytesIO(png), format="png")[..., :3]


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    missing = [b for b in BROWSER_BINARIES if shutil.which(b) is None]
    if missing:
        why = (f"{' and '.join(missing)} not found: the browser tests need Debian's chromium "
               f"and chromium-driver (apt-get install chromium chromium-driver; .ci/run "
               f"installs them)")
        if os.environ.get("CI") == "true":
            pytest.fail(why)
        pytest.skip(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = shutil.which("chromium") or ""
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1200,1600"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(shutil.which("chromedriver") or ""))
    try:
        yield Browser(driver)
    finally:
        driver.quit()
