"""The command line, run as a user runs it: a separate process of the installed program."""

import json
import os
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
    lines = [ln for ln in r.stderr.strip().splitlines()  # the progress line is not a message
             if ln.strip() and not ln.replace("\r", "").strip().startswith("sim ")]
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
        assert "attach with  -i relay -c 127.0.0.1:" in line, line
        channel = line.split("-c ", 1)[1].split()[0]
        a = can.Bus(interface="relay", channel=channel)
        b = can.Bus(interface="relay", channel=channel)
        a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        assert b.recv(5.0).arbitration_id == 0x123
        a.shutdown()
        b.shutdown()
    finally:
        proc.terminate()
        code = proc.wait(10)
        assert code == 0, (code, proc.stderr.read())  # SIGTERM stops it as Ctrl-C does


def test_bus_outranks_the_rig_nodes_where_the_machine_allows_it():
    """``hil bus`` relays a real-time run: SCHED_FIFO above the plant, where allowed."""
    from canlink.realtime import fifo_priority

    with fifo_priority(1) as allowed:
        pass
    proc = subprocess.Popen([sys.executable, "-m", "hil", "bus"], stderr=subprocess.PIPE,
                            text=True)
    try:
        assert "attach with" in proc.stderr.readline()
        policy = os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority
        assert policy == ((os.SCHED_FIFO, 12) if allowed else (os.SCHED_OTHER, 0))
    finally:
        proc.terminate()
        assert proc.wait(10) == 0


@pytest.mark.parametrize(("args", "needle"), [
    (("--param", "task_period_ms=0"), "--param task_period_ms=0: expected one of 5, 10"),
    (("--param", "task_period_ms=7"), "--param task_period_ms=7: expected one of 5, 10"),
    (("--param", "law=paper", "--param", "gain=235"), "add --param schedule=constant"),
    (("--param", "law=feedforward", "--param", "schedule=paper"), "expected law=paper with it"),
    (("--param", "gain=0", "--param", "schedule=constant"), "gain=0: expected 20 to 2000"),
    (("--param", "mu_scale=-1"), "mu_scale=-1: expected 0.5 to 1.5"),
    (("--param", "mu_scale=0"), "mu_scale=0: expected 0.5 to 1.5"),
    (("--param", "grade_rad=2"), "--param grade_rad=2: expected -0.35 to 0.35"),
    (("--param", "torque_to_nm=9000"), "--param torque_to_nm=9000: expected -10 to 150"),
    (("--param", "duration_s=1e9"), "--param duration_s=1e9: expected 0.01 to 600"),
    (("--param", "duration_s=-1"), "--param duration_s=-1: expected 0.01 to 600"),
    (("--param", "event_s=6"), "field event_s = 6.0, expected less than duration_s (5)"),
])
def test_a_parameter_out_of_its_range_is_one_line_naming_it(args, needle):
    assert needle in one_error_line(hil("run", "tip-in", "--mil", *args))
    if "task_period" in args[1]:
        assert needle in one_error_line(hil("calibrate", *args))


def test_a_scenario_file_field_error_names_the_field_and_the_file(tmp_path):
    from importlib import resources

    text = (resources.files("plant") / "scenarios" / "tip-in.toml").read_text()
    bad = tmp_path / "mine.toml"
    bad.write_text(text.replace('expected_mode = "tip_in"', 'expected_mode = "tipin"'))
    line = one_error_line(hil("run", str(bad), "--mil"))
    assert "control.expected_mode = 'tipin'" in line and str(bad) in line
    assert "tip_in, tip_in_backlash, tip_out" in line
    bad.write_text(text.replace("torque_to_nm = 90.0", "torque_to_nm = 9000.0"))
    line = one_error_line(hil("run", str(bad), "--mil"))
    assert "field torque_to_nm = 9000.0, expected -10 to 150" in line and str(bad) in line


@pytest.mark.parametrize("gain", [20, 25, 50, 100, 500, 2000])
@pytest.mark.parametrize("scenario", ["tip-in", "tip-in-backlash"])
def test_reengagement_is_bounded_for_every_gain_the_calibration_accepts(scenario, gain):
    r = hil("run", scenario, "--mil", "--json", "--param", "schedule=constant",
            "--param", f"gain={gain}", "--param", "duration_s=8")
    assert r.returncode == 0, r.stderr
    relock = json.loads(r.stdout)["relock_s"]
    assert relock is not None and relock < 6.0  # measured worst: 5.71 s at gain 20


def test_an_unwritable_output_is_one_line_and_keeps_what_was_written(tmp_path):
    out = tmp_path / "run"
    (out / "trace.npz").mkdir(parents=True)  # the run cannot write its trace there
    (out / "notes.txt").write_text("mine")
    assert "--out" in one_error_line(hil("run", "tip-in", "--mil", "--out", str(out)))
    assert (out / "notes.txt").read_text() == "mine"
    assert "--out p.xyz: expected a .png" in one_error_line(
        hil("plot", str(out), "--out", "p.xyz"))


def test_relay_interface_without_a_channel_is_one_line():
    assert "-i relay: expected -c HOST:PORT" in one_error_line(hil("run", "tip-in", "-i", "relay"))


def test_version_and_help_say_the_default_mode_and_the_parameter_ranges():
    assert hil("--version").stdout.startswith("hil ")
    text = hil("run", "--help").stdout
    assert "Default mode: --realtime" in " ".join(text.split())
    assert "gain=20..2000 N m s/rad" in text and "task_period_ms=5|10 ms" in text


def test_json_piped_into_a_reader_that_stops_early_is_not_an_error():
    r = subprocess.run(f"{sys.executable} -m hil model --json | head -c 1", shell=True,
                       capture_output=True, text=True, timeout=60)
    assert r.stdout == "{" and "Error" not in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("content", [b"", b"not a log at all\n"])
def test_decode_of_an_empty_or_unreadable_log_is_an_error(tmp_path, content):
    log = tmp_path / "x.asc"
    log.write_bytes(content)
    assert f"log {log}:" in one_error_line(hil("decode", str(log)))


def test_decode_of_a_truncated_blf_says_so(tmp_path):
    out = tmp_path / "run"
    assert hil("run", "tip-in", "--lockstep", "-i", "virtual", "--param", "duration_s=2",
               "--log", str(tmp_path / "full.blf")).returncode == 0
    data = (tmp_path / "full.blf").read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(data[:len(data) // 2])
    assert "truncated" in one_error_line(hil("decode", str(cut)))
    assert hil("decode", str(tmp_path / "full.blf")).returncode == 0
    assert not out.exists()


@pytest.mark.parametrize("mode", [["--mil"], ["--lockstep"], ["--lockstep", "-i", "virtual"],
                                  pytest.param(["--realtime", "-i", "virtual"],
                                               marks=pytest.mark.realtime)])
def test_every_mode_shows_progress_on_stderr_and_ends_the_line(mode):
    r = hil("run", "tip-in", *mode, "--param", "duration_s=3")
    assert r.returncode == 0, r.stderr
    shown = [p for p in r.stderr.replace("\r", "\n").splitlines() if p.strip().startswith("sim")]
    assert shown and shown[-1].strip().endswith("/ 3 s")
    assert "sim" not in r.stdout
    assert r.stderr.endswith("\n")  # the progress line is ended


def test_the_fault_catalogue_shuts_every_bus_down():
    r = hil("faults", "--json")
    assert r.returncode == 0, r.stderr
    from hil.studies.fault_report import CATALOGUE

    assert [row["fault"] for row in json.loads(r.stdout)] == [c[0] for c in CATALOGUE]
    assert "not properly shut down" not in r.stderr


def test_the_plant_node_wants_a_scenario_or_a_run_description():
    r = subprocess.run([sys.executable, "-m", "plant", "-i", "virtual", "-c", "x"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "expected a SCENARIO or --run FILE" in r.stderr


def test_a_run_says_which_plant_ran_and_plant_chooses_it_for_every_process():
    import json

    runs = {choice: json.loads(hil("--plant", choice, "run", "tip-in", "--mil", "--param",
                                   "duration_s=1.5", "--json").stdout)
            for choice in ("python", "compiled")}
    assert runs["python"]["plant"] == "python"
    assert runs["compiled"]["plant"] == "compiled (numba)"
    assert runs["python"]["overshoot_pct"] == runs["compiled"]["overshoot_pct"]
    text = hil("--plant", "auto", "run", "tip-in", "--mil", "--param", "duration_s=1.5").stdout
    assert "plant: python;" in text  # auto: a short single run is not worth compiling
