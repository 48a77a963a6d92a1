"""The A2L file: written from the memory map and the DBC, it parses in two third-party A2L
tools (pya2ldb, which pyXCP uses, and a2ltool's strict check), and what they read back is the
memory map: every address, type, scaling, unit and limit."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dbc.network import load_network
from ecu.a2l import a2l_text
from ecu.xcp_memory import XcpMemory
from hil.params import build_calibration

CAL = build_calibration({})
NET = load_network()


@pytest.fixture(scope="module")
def a2l_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("a2l") / "clutch_ecu.a2l"
    done = subprocess.run([sys.executable, "-m", "hil", "a2l", "--out", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert path.read_text(encoding="latin-1") == a2l_text(CAL, NET)
    return path


def test_a2ltool_finds_no_problem_in_strict_mode(a2l_file):
    beside = Path(sys.executable).with_name("a2ltool")  # the venv's, not on PATH in make test
    exe = str(beside) if beside.exists() else shutil.which("a2ltool")
    assert exe is not None, "a2ltool (the test extra) is not installed"
    done = subprocess.run([exe, "--check", "--strict", str(a2l_file)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "No problems found" in done.stdout


def test_pya2ldb_reads_back_the_memory_map(a2l_file, monkeypatch):
    import pya2l
    from pya2l import model

    monkeypatch.chdir(a2l_file.parent)
    session = pya2l.import_a2l(a2l_file.name, progress_bar=False, remove_existing=True,
                               loglevel="ERROR")
    mem = XcpMemory(CAL, NET)
    measurements = {m.name: m for m in session.query(model.Measurement).all()}
    assert set(measurements) == {m.name for m in mem.meas}
    methods = {c.name: c for c in session.query(model.CompuMethod).all()}
    for m in mem.meas:
        got = measurements[m.name]
        assert got.ecu_address.address == m.address
        assert got.datatype == {1: "BYTE", 2: "WORD", 4: "LONG"}[m.size].join(
            ("S" if m.signed else "U", ""))
        method = methods[got.conversion]
        assert method.unit == m.unit
        assert (method.coeffs_linear.a, method.coeffs_linear.b) == pytest.approx(
            (m.factor, m.offset))
    chars = {c.name: c for c in session.query(model.Characteristic).all()}
    assert set(chars) == {c.name for c in mem.chars}
    for c in mem.chars:
        got = chars[c.name]
        assert (got.address, got.lowerLimit, got.upperLimit) == (c.address, c.low, c.high)
        assert bool(got.read_only) == (not c.writable)
    session.close()


def test_the_xcp_on_can_ids_and_baud_rate_are_the_dbcs():
    text = a2l_text(CAL, NET)
    assert f"CAN_ID_MASTER 0x{NET.spec('XCP_CMD').frame_id:X}" in text
    assert f"CAN_ID_SLAVE 0x{NET.spec('XCP_RES').frame_id:X}" in text
    assert f"BAUDRATE {NET.bitrate_bit_s}" in text
    assert "BYTE_ORDER MSB_LAST" in text  # Intel, as the slave's CONNECT says


def test_a_bad_out_path_is_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, "-m", "hil", "a2l", "--out",
                           str(tmp_path / "no" / "x.a2l")], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"hil: error: --out {tmp_path / 'no' / 'x.a2l'}: No such file or directory"]
