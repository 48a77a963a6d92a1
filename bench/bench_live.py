"""Benchmark: what the live view costs the real-time rig. S1 in real time over the loopback
broker, alternately without and with ``--live`` (the page open in headless Chromium when
Selenium and Chromium are installed), printing the ECU's lateness p50/p99/max, missed ECU
periods and late plant steps of each run, and the medians per arm.

    python bench/bench_live.py [--seconds 20] [--pairs 3]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import threading
from typing import Any


def _browser() -> Any:
    if shutil.which("chromium") is None or shutil.which("chromedriver") is None:
        return None
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.options import Options
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        return None
    opts = Options()
    opts.binary_location = shutil.which("chromium") or ""
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1200,1600"):
        opts.add_argument(arg)
    return webdriver.Chrome(options=opts, service=Service(shutil.which("chromedriver") or ""))


def _run(seconds: float, live: bool, browser: Any) -> dict[str, float]:
    """One ``hil run`` as a user runs it; with ``--live`` the page is opened in ``browser``
    as soon as its URL is on stderr."""
    cmd = [sys.executable, "-m", "hil", "run", "tip-in", "--realtime", "--json", "--param",
           f"duration_s={seconds:g}", *(["--live"] if live else [])]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    opened = threading.Event()

    def watch() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            m = re.search(r"live view: (http://\S+)", line)
            if m and browser is not None:
                browser.get(m.group(1))
                opened.set()

    reader = threading.Thread(target=watch, daemon=True)
    reader.start()
    assert proc.stdout is not None
    out = proc.stdout.read()  # stderr is the watcher's
    proc.wait()
    reader.join(timeout=10)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {proc.returncode}")
    bus = json.loads(out)["bus"]
    jit = bus["ecu"]["jitter_ms"]
    return {"p50": jit["p50"], "p99": jit["p99"], "max": jit["max"],
            "missed": float(bus["ecu"]["overruns"]), "plant_late": float(bus["plant"]["overruns"]),
            "page": float(opened.is_set())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args()
    browser = _browser()
    print(f"real time S1, {args.seconds:g} s per run, {args.pairs} pairs; the page open in "
          f"a browser: {'yes (headless Chromium)' if browser else 'no (no Chromium/Selenium)'}")
    arms: dict[str, list[dict[str, float]]] = {"without --live": [], "with --live": []}
    try:
        for _ in range(args.pairs):
            for name, live in (("without --live", False), ("with --live", True)):
                r = _run(args.seconds, live, browser)
                arms[name].append(r)
                page = " (page open)" if r["page"] else ""
                print(f"  {name:15s}{page} ECU lateness p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} "
                      f"ms, max {r['max']:.2f} ms; missed ECU periods {r['missed']:.0f}; "
                      f"late plant steps {r['plant_late']:.0f}", flush=True)
    finally:
        if browser is not None:
            browser.quit()
    for name, rows in arms.items():
        med = {k: statistics.median(r[k] for r in rows) for k in ("p50", "p99", "max",
                                                                  "missed", "plant_late")}
        print(f"median {name:15s} p50 {med['p50']:.3f} ms, p99 {med['p99']:.3f} ms, max "
              f"{med['max']:.2f} ms, missed {med['missed']:.0f}, late plant steps "
              f"{med['plant_late']:.0f}")


if __name__ == "__main__":
    main()
