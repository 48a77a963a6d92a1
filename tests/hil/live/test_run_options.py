"""``hil run``'s options for watching a run: ``--pace`` holds lock-step to real time (so a
live view follows it), and ``--live``/``--pace`` where they cannot work are refused in one
line before anything starts."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _hil(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True,
                          text=True, timeout=180)


@pytest.mark.slow
def test_a_paced_lock_step_run_takes_at_least_its_simulated_time():
    r = _hil("run", "tip-in", "--lockstep", "--pace", "1.0", "--param", "duration_s=3",
             "--json")
    assert r.returncode == 0, r.stderr
    bus = json.loads(r.stdout)["bus"]
    assert bus["wall_s"] >= 3.0
    assert json.loads(r.stdout)["relock_s"] is not None  # the same run, only slower


@pytest.mark.parametrize("args, expected", [
    (("--mil", "--live"), "--live: expected a bus another process can attach to"),
    (("--lockstep", "-i", "virtual", "--live"), "--live: expected a bus another process"),
    (("--realtime", "--pace", "1"), "--pace 1: expected a positive factor with --lockstep"),
    (("--lockstep", "--pace", "-1"), "--pace -1: expected a positive factor"),
    (("--lockstep", "--live", "--live-port", "70000"), "--live-port 70000: expected 0"),
])
def test_what_cannot_work_is_refused_in_one_line(args, expected):
    r = _hil("run", "tip-in", *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"hil: error: {expected}")


def test_hil_live_refuses_a_bad_port_and_a_bus_it_cannot_open():
    r = _hil("live", "-i", "relay", "-c", "127.0.0.1:1", "--port", "99999")
    assert r.returncode == 2 and "--port 99999: expected 0" in r.stderr
    r = _hil("live", "-i", "nosuchbus", "-c", "x")
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("hil: error: --bus-interface/--channel")
