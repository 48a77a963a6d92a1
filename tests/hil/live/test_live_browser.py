"""The live view in a real browser (headless Chromium). Open on ``hil live`` before a
real-time run on its bus, the page's acceleration and message table update while the run goes
and what it drew equals the decoded log at the same simulation time; ``hil run --live``
prints its URL on 127.0.0.1 and, when the run ends, the page says so and keeps what it drew;
``hil live`` on a bus that goes away says that."""

from __future__ import annotations

import csv
import queue
import re
import signal
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from children import default_sigint
from selenium.common.exceptions import TimeoutException
from selenium.webdriver.support.ui import WebDriverWait

from plant.params import default_params

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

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


def _rest(lines: queue.Queue[str]) -> list[str]:
    """What a process that has ended wrote on stderr after what was read of it."""
    out = []
    while line := lines.get(timeout=30):
        out.append(line)
    return out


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


class _Relay:
    """``hil bus`` and ``hil live`` attached to it, as a user starts them (stopped on exit)."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []
        self.lines: list[queue.Queue[str]] = []  # each process's stderr lines
        bus = self._start("bus")
        while not (m := re.search(r"-c (127\.0\.0\.1:\d+)", self.lines[0].get(timeout=60))):
            pass
        self.channel = m.group(1)
        self._start("live", "-i", "relay", "-c", self.channel)
        self.url = _url(self.procs[1], self.lines[1])
        self.bus = bus

    def _start(self, *args: str) -> subprocess.Popen[str]:
        proc = subprocess.Popen([sys.executable, "-m", "hil", *args],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_sigint)
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=_lines, args=(proc.stderr, lines), daemon=True).start()
        self.procs.append(proc)
        self.lines.append(lines)
        return proc

    def close(self) -> None:
        """SIGINT to each, as Ctrl-C; one that has not stopped in 30 s is killed (and the
        test fails): a failed test leaves no process behind either."""
        hung = []
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
                    hung.append(" ".join(p.args[2:]))
        assert not hung, f"did not stop on SIGINT within 30 s: {hung}"


def _open_live(browser: Any, url: str) -> WebDriverWait:
    browser.open(url)
    wait = WebDriverWait(browser.driver, 60, poll_frequency=0.05)
    wait.until(lambda _d: browser.driver.execute_script(READY_JS))
    return wait


def test_the_live_page_follows_a_real_time_run(browser, tmp_path: Path):
    """The page open first (``hil live`` on ``hil bus``), then a real-time S1 on that bus."""
    relay = _Relay()
    out = tmp_path / "run"
    try:
        wait = _open_live(browser, relay.url)
        _until(wait, "the page", lambda: "waiting" in _status(browser), browser)
        run = subprocess.Popen([sys.executable, "-m", "hil", "run", "tip-in", "--realtime",
                                "-i", "relay", "-c", relay.channel, "--param", "duration_s=10",
                                "--out", str(out)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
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
        _until(wait, "the picked signal", lambda: _js(
            browser, "const r = d.get_model_by_name('picked').renderers;"
            " return r.length > 0 && r[0].data_source.data.t.length > 10"), browser)
        assert browser.errors() == []
        assert run.wait(timeout=120) == 0
        _until(wait, "the end of the run", lambda: "run ended" in _status(browser), browser)
    finally:
        relay.close()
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
    # the live process stamps on receipt and is no real-time process: up to 120 ms seen
    assert max(gaps) < 0.25 and sorted(gaps)[len(gaps) // 2] < 0.005
    modes = _js(browser, "return Array.from(d.get_model_by_name('mode_band').data.mode)")
    # the band, as the run went (the ECU's start-up before the first sync, drawn before it)
    assert modes[modes.index("Idle"):][:3] == ["Idle", "TipIn", "ReEngage"]


def test_hil_run_live_serves_its_run_and_stops_with_it(browser):
    """``hil run --live``: the URL on stderr, the page fills, and when the run ends the page
    says so and that the server stopped, and keeps what it drew."""
    proc = subprocess.Popen([sys.executable, "-m", "hil", "run", "tip-in", "--realtime",
                             "--live", "--param", "duration_s=6"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_lines, args=(proc.stderr, lines), daemon=True).start()
    try:
        url = _url(proc, lines)
        assert url.startswith("http://127.0.0.1:")
        wait = _open_live(browser, url)
        assert proc.wait(timeout=120) == 0
        _until(wait, "the server's last word", lambda: "stopped" in _status(browser), browser)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
    assert "run ended" in _status(browser)
    assert _points(browser, "accel_m_s2") > 300  # kept after the server went
    with pytest.raises(Exception):  # noqa: B017 - the server is gone, whatever the error
        urllib.request.urlopen(url, timeout=5)


def test_hil_live_says_when_its_bus_goes_away(browser):
    relay = _Relay()
    try:
        wait = _open_live(browser, relay.url)
        _until(wait, "the page", lambda: "waiting" in _status(browser), browser)
        relay.bus.send_signal(signal.SIGINT)
        assert relay.bus.wait(timeout=30) == 0
        _until(wait, "the bus gone", lambda: "went away" in _status(browser), browser)
        assert relay.procs[1].poll() is None  # the server stays up: the page keeps telling
    finally:
        relay.close()
    # the page opened without a warning (an empty picked-signals panel is by design)
    assert not [line for line in _rest(relay.lines[1]) if "WARNING" in line or "Error" in line]
