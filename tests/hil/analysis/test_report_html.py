"""``report.html``: every ``hil run --out`` folder has one, self-contained (no script or style
fetched from anywhere), with every panel, the KPI table and, for a bus run, the bus
statistics; in a real browser (headless Chromium) it renders with no JavaScript error and
draws something, and the indexes the studies write open too."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from selenium.webdriver.support.ui import WebDriverWait

from hil.analysis.html_index import write_index
from hil.analysis.report_html import PANELS, mode_changes, write_report

NAMES = (*PANELS, "kpis")


def _hil(*args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True,
                          timeout=timeout)


def _run_dir(factory: pytest.TempPathFactory, mode: str) -> Path:
    """``hil run tip-in --MODE --out D`` as a user runs it."""
    d = factory.mktemp(mode) / "run"
    r = _hil("run", "tip-in", f"--{mode}", "--param", "duration_s=2", "--out", str(d))
    assert r.returncode == 0, r.stderr
    return d


@pytest.fixture(scope="module")
def mil_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _run_dir(tmp_path_factory, "mil")


@pytest.fixture(scope="module")
def bus_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _run_dir(tmp_path_factory, "lockstep")


def test_every_out_folder_has_a_report_and_says_so(mil_dir: Path, bus_dir: Path):
    for d in (mil_dir, bus_dir):
        assert (d / "report.html").stat().st_size > 100_000  # Bokeh's JavaScript is inside
        assert not list(d.glob("*.partial"))


def test_the_report_fetches_nothing(mil_dir: Path):
    page = (mil_dir / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", page)
    assert not re.search(r"<link[^>]+href=", page)
    assert "cdn.bokeh.org" not in page


def test_the_report_names_every_panel_and_the_kpis_and_the_bus_statistics(mil_dir: Path,
                                                                          bus_dir: Path):
    page = (bus_dir / "report.html").read_text(encoding="utf-8")
    for name in (*NAMES, "bus"):
        assert f'"name":"{name}"' in page.replace(" ", ""), name
    kpis = json.loads((bus_dir / "kpis.json").read_text())
    assert f"{kpis['overshoot_pct']:.4g}" in page
    assert "EMS_1" in page and "E2E errors" in page
    assert '"TipIn"' in page.replace(" ", "")  # the mode band, from the log's CLUTCH_STATUS
    assert '"name":"bus"' not in (mil_dir / "report.html").read_text().replace(" ", "")


def test_the_mode_band_has_one_span_per_stretch_of_a_mode():
    assert mode_changes([0.0, 0.1, 0.2, 0.3, 0.4], [1, 1, 2, 2, 4]) == ([0.0, 0.2, 0.4],
                                                                       [1, 2, 4])
    assert mode_changes([], []) == ([], [])


def test_a_run_folder_without_a_trace_is_refused_by_name(tmp_path: Path):
    with pytest.raises(Exception, match=r"expected trace.npz"):
        write_report(tmp_path)


def _open(browser, path: Path) -> None:
    browser.open(path.resolve().as_uri())
    WebDriverWait(browser.driver, 30).until(lambda d: d.execute_script(
        "return window.Bokeh !== undefined && Bokeh.documents.length > 0 "
        "&& Bokeh.documents[0].is_idle"))


def test_the_report_opens_from_disk_in_a_browser_with_every_panel_and_no_error(browser,
                                                                                bus_dir: Path):
    _open(browser, bus_dir / "report.html")
    assert browser.errors() == []
    found = browser.driver.execute_script(
        "return arguments[0].filter(n => Bokeh.documents[0].get_model_by_name(n) !== null)",
        [*NAMES, "bus"])
    assert found == [*NAMES, "bus"]
    # linked on time: every panel shares the first one's x range
    shared = browser.driver.execute_script(
        "const d = Bokeh.documents[0]; const x = d.get_model_by_name('accel').x_range;"
        "return arguments[0].every(n => d.get_model_by_name(n).x_range === x)", list(PANELS))
    assert shared


def test_the_reports_screenshot_is_drawn_not_blank(browser, mil_dir: Path):
    _open(browser, mil_dir / "report.html")
    rgb = browser.pixels()
    dark = (rgb.mean(axis=2) < 0.8).mean()  # axes, text, lines
    blue = ((rgb[..., 2] > 0.55) & (rgb[..., 0] < 0.3)).mean()  # the with-control line
    assert dark > 0.01 and blue > 0.0005, (dark, blue)
    assert browser.errors() == []


def test_a_studys_index_renders_its_tables_and_figures(browser, tmp_path: Path):
    (tmp_path / "README.md").write_text("# Study\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n"
                                        "![fig](fig.png)\n", encoding="utf-8")
    import matplotlib.pyplot as plt

    plt.imsave(tmp_path / "fig.png", [[0.0, 1.0], [1.0, 0.0]])
    page = write_index(tmp_path, "Study").read_text(encoding="utf-8")
    assert "<table>" in page and '<img alt="fig" src="fig.png"' in page
    browser.open((tmp_path / "index.html").as_uri())
    assert browser.driver.find_element("css selector", "td").text == "1"
    assert browser.driver.execute_script("return document.images[0].naturalWidth") == 2
    assert browser.errors() == []


def test_the_docs_screenshot_of_a_report_is_drawn(browser, mil_dir: Path, tmp_path: Path):
    """hil report's picture of report.html (Chromium's own --screenshot, no driver)."""
    import matplotlib.image as mpimg

    from hil.analysis.screenshot import screenshot

    png = screenshot(mil_dir / "report.html", tmp_path / "shot.png", width=900, height=700)
    rgb = mpimg.imread(png)[..., :3]
    assert rgb.shape[:2] == (700, 900)
    assert ((rgb[..., 2] > 0.55) & (rgb[..., 0] < 0.3)).mean() > 0.0005  # the lines drawn
