"""The DBC works with the stock cantools command line, as a user would open it."""

import subprocess
import sys

import pytest

from dbc.codec import Transmitter
from dbc.network import DBC_PATH, load_network

pytestmark = pytest.mark.slow  # separate processes


def cantools(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cantools", *args], input=stdin,
                          capture_output=True, text=True, timeout=60)


def test_cantools_dump_lists_every_message():
    r = cantools("dump", str(DBC_PATH))
    assert r.returncode == 0, r.stderr
    for name in load_network().messages:
        assert name in r.stdout
    assert "Cycle time:     10 ms" in r.stdout


def test_cantools_decode_reads_a_candump_log_we_generated():
    tx = Transmitter(load_network())
    lines = []
    for k in range(3):
        data = tx.encode("EMS_1", {"EngineSpeed": 1500.0 + k, "EngineTorqueActual": 10.0,
                                    "AccelPedalPos": 12.4})
        lines.append(f"({k * 0.01:.6f}) vcan0 110#{data.hex().upper()}")
        data = tx.encode("ESC_WHEEL", {"WheelSpeedFL": 12.1, "WheelSpeedFR": 12.1})
        lines.append(f"({k * 0.01:.6f}) vcan0 120#{data.hex().upper()}")
    r = cantools("decode", "--single-line", str(DBC_PATH), stdin="\n".join(lines) + "\n")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "EMS_1(" in out and "EngineSpeed: 1502.0 rpm" in out
    assert "WheelSpeedFL: 12.1 rad/s" in out
