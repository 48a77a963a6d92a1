"""The command line, run as a user runs it: a separate process of the installed program."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # separate processes


def hil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True,
                          timeout=120)


def test_model_json_has_the_documented_keys():
    r = hil("model", "--gear", "2", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["gear"] == 2 and d["ratio"] == 7.65
    for key in ("ic_kg_m2", "tf_engine", "tf_load", "dc_gain_engine", "dc_gain_load",
                "natural_frequency_hz", "damped_frequency_hz", "damping_ratio"):
        assert key in d
    assert d["tf_load"]["num"][0] < 0
    assert 3.5 < d["natural_frequency_hz"] < 5.0


def test_open_loop_tip_in_json_kpis():
    r = hil("run", "tip-in", "--no-control", "--mil", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("overshoot_pct", "t_peak_s", "oscillation_hz", "settling_s"):
        assert key in d
    assert d["overshoot_pct"] > 20.0  # an uncontrolled tip-in shunts
    assert 2.3 < d["oscillation_hz"] < 2.9  # 1st-gear shuffle, design model 2.59 Hz


def test_higher_gear_on_the_command_line_rings_faster():
    f = [json.loads(hil("run", "tip-in", "--no-control", "--mil", "--gear", g, "--json")
                    .stdout)["oscillation_hz"] for g in ("1", "3")]
    assert f[1] > f[0]


@pytest.mark.parametrize(("args", "needle"), [
    (("model", "--gear", "9"), "gear 9"),
    (("run", "nope", "--no-control", "--mil"), "scenario 'nope'"),
    (("run", "tip-in", "--no-control", "--mil", "--param", "mu_scale=abc"), "mu_scale"),
    (("run", "tip-in", "--no-control", "--mil", "--param", "bogus=1"), "bogus"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle):
    r = hil(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_busload_command_prints_under_30_percent():
    r = hil("busload", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["bitrate_bit_s"] == 500_000
    assert 10.0 < d["total_pct"] < 30.0
    assert set(d["per_message_pct"]) >= {"CLUTCH_REQ", "EMS_1", "HARNESS_SYNC"}


def test_closed_loop_run_through_the_cli_beats_open_loop():
    ctrl = json.loads(hil("run", "tip-in", "--mil", "--param", "schedule=constant",
                          "--json").stdout)
    open_ = json.loads(hil("run", "tip-in", "--mil", "--no-control", "--json").stdout)
    assert ctrl["control"] is True and open_["control"] is False
    assert ctrl["overshoot_pct"] < 0.2 * open_["overshoot_pct"]
    assert ctrl["relock_s"] is not None
    for key in ("slip_area_rad", "slip_energy_j", "peak_jerk_m_s3", "relock_s"):
        assert key in ctrl


def test_calibration_file_round_trip_through_the_cli(tmp_path):
    path = tmp_path / "cal.json"
    r = hil("calibrate", "--param", "task_period_ms=5", "--out", str(path))
    assert r.returncode == 0, r.stderr
    assert json.loads(path.read_text())["task_period_us"] == 5000
    r = hil("run", "tip-out", "--mil", "--calibration", str(path), "--json")
    assert r.returncode == 0, r.stderr
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    r = hil("run", "tip-out", "--mil", "--calibration", str(bad))
    assert r.returncode == 2 and "--calibration" in r.stderr


def one_error_line(r: subprocess.CompletedProcess) -> str:
    """The run failed with exit 2 and said why in exactly one line."""
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize(("args", "needle"), [
    (("bus", "--host", "0.0.0.0"), "--host 0.0.0.0: expected a loopback address"),
    (("bus", "--port", "99999"), "--port 99999: expected 0 (a free port) to 65535"),
])
def test_bus_refuses_a_remote_host_or_a_bad_port(args, needle):
    assert needle in one_error_line(hil(*args))


def test_bus_prints_one_line_to_attach_with_and_serves_it():
    import can

    proc = subprocess.Popen([sys.executable, "-m", "hil", "bus"], stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stderr.readline()
        assert "attach with  -i hil -c 127.0.0.1:" in line, line
        channel = line.split("-c ", 1)[1].split()[0]
        a = can.Bus(interface="hil", channel=channel)
        b = can.Bus(interface="hil", channel=channel)
        a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        assert b.recv(5.0).arbitration_id == 0x123
        a.shutdown()
        b.shutdown()
    finally:
        proc.terminate()
        assert proc.wait(10) == 0  # SIGTERM stops it as Ctrl-C does
