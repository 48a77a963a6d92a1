"""The live view in a real browser (headless Chromium): ``hil run tip-in --realtime --live``
prints a URL on 127.0.0.1; the page's acceleration and message table update while the run
goes, what it drew equals the decoded log at the same simulation time, and when the run ends
the page says so and keeps what it drew; ``hil live`` on a bus that goes away says that."""

from __future__ import annotations

import csv
import queue
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
from selenium.common.exceptions import TimeoutException
from selenium.webdriver.support.ui import WebDriverWait

from plant.params import default_params

pytestmark = pytest.mark.slow

URL = re.compile(r"live view: (http://127\.0\.0\.1:\d+/)")
READY_JS = ("return window.Bokeh !== undefined && Bokeh.documents.length > 0 && "
            "Bokeh.documents[0].get_model_by_name('status') !== null")


def _lines(stream: Any, into: queue.Queue[str]) -> None:
    for line in iter(stream.readline, ""):
        into.put(line)
    into.put("")


def _url(proc: subprocess.Popen[str], lines: queue.Queue[str]) -> str:
    while True:
        line = lines.get(timeout=120)
        assert line, "the command ended before printing the live view's URL"
        if m := URL.search(line):
            return m.group(1)


def _js(browser: Any, script: str) -> Any:
    return browser.driver.execute_script("const d = Bokeh.documents[0]; " + script)


def _points(browser: Any, name: str) -> int:
    return int(_js(browser, f"return d.get_model_by_name('{name}').data.t.length"))


def _table(browser: Any) -> str:
    return str(_js(browser, "return d.get_model_by_name('messages').text"))


def _count(table: str, message: str) -> int:
    m = re.search(rf"<td>{message}</td><td>(\d+)</td>", table)
    return int(m.group(1)) if m else 0


def _status(browser: Any) -> str:
    return str(_js(browser, "return d.get_model_by_name('status').text"))


def _until(wait: WebDriverWait, what: str, condition: Any, browser: Any) -> None:
    """``wait`` for ``condition``; on a timeout, say what the page showed."""
    try:
        wait.until(lambda _d: condition())
    except TimeoutException:
        pytest.fail(f"timed out waiting for {what}; the page says: {_status(browser)}, "
                    f"{_points(browser, 'accel_m_s2')} acceleration points")


def test_the_live_page_follows_a_real_time_run_and_outlives_it(browser, tmp_path: Path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "run", "tip-in", "--realtime",
                             "--live", "--param", "duration_s=10", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_lines, args=(proc.stderr, lines), daemon=True).start()
    try:
        url = _url(proc, lines)
        assert url.startswith("http://127.0.0.1:")
        browser.open(url)
        wait = WebDriverWait(browser.driver, 60, poll_frequency=0.05)
        wait.until(lambda _d: browser.driver.execute_script(READY_JS))
        _until(wait, "the first points", lambda: _points(browser, "accel_m_s2") > 20, browser)
        first, before = _points(browser, "accel_m_s2"), _count(_table(browser), "EMS_1")
        seen: list[str] = []
        _until(wait, "more points and frames",
               lambda: _points(browser, "accel_m_s2") > first
               and _count(_table(browser), "EMS_1") > before  # both move on their own
               and not seen.append(_status(browser)), browser)
        assert "<b>live</b>" in seen[-1]  # ... while the run goes
        # any DBC signal, picked by name, gets a line with what arrived so far
        _js(browser, "d.get_model_by_name('signals').value = ['EMS_1.AccelPedalPos']")
        wait.until(lambda _d: _js(browser, "const r = d.get_model_by_name('picked').renderers;"
                                  " return r.length > 0 && r[0].data_source.data.t.length > 10"))
        assert browser.errors() == []
        assert proc.wait(timeout=120) == 0
        wait.until(lambda _d: "stopped" in _status(browser))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
    assert "run ended" in _status(browser)
    # what the page drew is the log, sample for sample, on simulation time
    t, v = _js(browser, "const s = d.get_model_by_name('accel_m_s2').data; return [Array.from("
                        "s.t), Array.from(s.v)]")
    rw = default_params().wheel_radius_m
    rows = [(float(r["sim_time_s"]), float(r["AccelMeasured"]) * rw)
            for r in csv.DictReader((out / "decoded.csv").open()) if r["message"] == "CLUTCH_DIAG"]
    page = [(a, b) for a, b in zip(t, v, strict=True) if a > 0.05]
    log = [(a, b) for a, b in rows if a > 0.05]
    assert len(page) > 300 and abs(len(page) - len(log)) <= 1
    gaps = []
    for (tp, vp), (tl, vl) in zip(page, log, strict=False):
        assert vp == pytest.approx(vl, abs=1e-9)
        gaps.append(abs(tp - tl))  # two listeners' receive times of the same frame
    assert max(gaps) < 0.05 and sorted(gaps)[len(gaps) // 2] < 0.005
    modes = _js(browser, "return Array.from(d.get_model_by_name('mode_band').data.mode)")
    assert modes[:3] == ["Idle", "TipIn", "ReEngage"]  # the band, as the run went


def test_hil_live_says_when_its_bus_goes_away(browser):
    bus = subprocess.Popen([sys.executable, "-m", "hil", "bus"], stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    bus_lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_lines, args=(bus.stderr, bus_lines), daemon=True).start()
    live = None
    try:
        while not (m := re.search(r"-c (127\.0\.0\.1:\d+)", bus_lines.get(timeout=60))):
            pass
        live = subprocess.Popen([sys.executable, "-m", "hil", "live", "-i", "relay", "-c",
                                 m.group(1)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
        live_lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=_lines, args=(live.stderr, live_lines), daemon=True).start()
        browser.open(_url(live, live_lines))
        wait = WebDriverWait(browser.driver, 60, poll_frequency=0.05)
        wait.until(lambda _d: browser.driver.execute_script(READY_JS))
        wait.until(lambda _d: "waiting" in _status(browser))
        bus.send_signal(signal.SIGINT)
        assert bus.wait(timeout=30) == 0
        wait.until(lambda _d: "went away" in _status(browser))
        assert live.poll() is None  # the server stays up: the page keeps telling
    finally:
        for p in (live, bus):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.wait(timeout=30)
