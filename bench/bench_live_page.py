"""Benchmark: how well the live page keeps up with a real-time run on a busy machine. ``hil
bus``, ``hil live`` on it and the page open in headless Chromium, then a real-time S1 on that
bus beside ``--busy N`` spinning processes; the page is sampled every 0.2 s. Prints the page's
lag behind the run (the run's simulation time, real time since its start, minus the newest
point drawn), how long WebDriver calls into the page took, the updates the page drew, and
Chromium's CPU time.

    python bench/bench_live_page.py [--seconds 10] [--busy 2]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
from bench_live import _browser  # noqa: E402 - the same headless Chromium

_NEWEST = ("const d = Bokeh.documents[0]; const t = d.get_model_by_name('accel_m_s2').data.t;"
           " return [t.length ? t[t.length - 1] : null, d.get_model_by_name('pushed').data.n[0]]")
_READY = ("return window.Bokeh !== undefined && Bokeh.documents.length > 0 && "
          "Bokeh.documents[0].get_model_by_name('pushed') !== null")


def _spin() -> None:
    while True:
        pass


def _hil(*args: str, log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "hil", *args], stdout=subprocess.DEVNULL,
                            stderr=log.open("w"))


def _wait_for(log: Path, pattern: str) -> str:
    for _ in range(600):
        if m := re.search(pattern, log.read_text()):
            return m.group(1)
        time.sleep(0.1)
    raise SystemExit(f"{log}: no {pattern!r} within 60 s")


def _cpu_s(name: str) -> float:
    """CPU seconds of every process whose command line names ``name``."""
    pids = subprocess.run(["pgrep", "-f", name], capture_output=True, text=True).stdout.split()
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


def _sample(browser: Any, run: subprocess.Popen[bytes]) -> tuple[list[tuple[float, float]],
                                                                 list[float], int]:
    """(wall s, newest simulation time drawn) pairs, WebDriver call times (s), pushes between
    the first and the last sample that showed the run."""
    points: list[tuple[float, float]] = []
    calls: list[float] = []
    pushes: list[int] = []
    while run.poll() is None:
        t0 = time.monotonic()
        newest, pushed = browser.execute_script(_NEWEST)
        calls.append(time.monotonic() - t0)
        if newest is not None and newest > 0.0:
            points.append((t0, float(newest)))
            pushes.append(int(pushed))
        time.sleep(0.2)
    return points, calls, pushes[-1] - pushes[0] if pushes else 0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--busy", type=int, default=2, help="spinning processes beside the rig")
    args = ap.parse_args()
    browser = _browser()
    if browser is None:
        raise SystemExit("bench_live_page needs chromium, chromedriver and selenium")
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_live_page.{os.getpid()}"
    tmp.mkdir(exist_ok=True)
    bus = _hil("bus", log=tmp / "bus.log")
    channel = _wait_for(tmp / "bus.log", r"-c (127\.0\.0\.1:\d+)")
    live = _hil("live", "-i", "relay", "-c", channel, log=tmp / "live.log")
    spinners = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(args.busy)]
    try:
        browser.get(_wait_for(tmp / "live.log", r"live view: (http://\S+/)"))
        while not browser.execute_script(_READY):
            time.sleep(0.1)
        for s in spinners:
            s.start()
        cpu0 = _cpu_s("chromium")
        run = _hil("run", "tip-in", "--realtime", "-i", "relay", "-c", channel, "--param",
                   f"duration_s={args.seconds:g}", log=tmp / "run.log")
        points, calls, pushed = _sample(browser, run)
        cpu = _cpu_s("chromium") - cpu0
    finally:
        for s in spinners:
            s.terminate()
        browser.quit()
        for p in (live, bus):
            p.send_signal(signal.SIGINT)
            p.wait(timeout=30)
    if not points:
        raise SystemExit("the page drew no point during the run")
    start = min(w - t for w, t in points)  # the sample where the page was most current
    lag = [w - start - t for w, t in points]
    print(f"real-time S1 {args.seconds:g} s beside {args.busy} spinning processes, the page "
          f"in headless Chromium, sampled {len(calls)} times:")
    print(f"  page behind the run: median {statistics.median(lag):.2f} s, max {max(lag):.2f} s")
    print(f"  WebDriver call: median {1e3 * statistics.median(calls):.0f} ms, max "
          f"{1e3 * max(calls):.0f} ms")
    span_s = points[-1][0] - points[0][0]
    print(f"  updates pushed to the page while the run showed: {pushed / span_s:.1f}/s; "
          f"Chromium CPU {cpu:.1f} s")


if __name__ == "__main__":
    main()
