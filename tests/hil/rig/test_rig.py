"""The rig with real nodes on a real python-can bus: lock-step reproduces the in-process loop
bit for bit, real time keeps its cycle times, a dead ECU is caught. Separate processes over the
loopback broker where the product uses processes; no mocks of our own parts."""

import json
import os
import signal
import subprocess
import sys
import threading

import can
import pytest

from dbc.codec import raw_to_phys
from dbc.contract import SYNC_END_OF_RUN
from dbc.network import load_network
from ecu.calibration import calibrate
from hil.analysis.decode import decode_log
from hil.analysis.kpi import trace_kpis
from hil.rig import RigError, close_bus, run_rig
from hil.rig.broker import Broker
from hil.rig.mil import run
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.node import PROBE
from plant.params import default_params
from plant.scenario import load_scenario

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

CAL = calibrate(vehicle_data(default_params()), 0.010)
KPI_KEYS = ("overshoot_pct", "t_peak_s", "settling_s", "slip_area_rad", "slip_energy_j",
            "relock_s")


class AtSimTime:
    """A watcher on the broker that runs ``action`` once, when the plant's harness sync says
    the simulation has reached ``seconds`` (event-driven: no sleeping)."""

    def __init__(self, broker: Broker, seconds: float, action) -> None:
        self.bus = can.Bus(interface=broker.interface, channel=broker.channel)
        net = load_network()
        self.sync_id = net.spec("HARNESS_SYNC").frame_id
        self.unpack = net.packers[self.sync_id].unpack
        self.sim = net.spec("HARNESS_SYNC").signals["SimTime"]
        self.seconds = seconds
        self.action = action
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._watch, daemon=True)

    def _watch(self) -> None:
        while not self.done.is_set():
            try:
                msg = self.bus.recv(timeout=1.0)
            except Exception:  # noqa: BLE001 - the broker is gone
                return
            if msg is None or msg.arbitration_id != self.sync_id:
                continue
            values = self.unpack(bytes(msg.data))
            if values["SyncStep"] not in (SYNC_END_OF_RUN, PROBE) and \
                    raw_to_phys(self.sim, values["SimTime"]) >= self.seconds:
                self.done.set()
                self.action()

    def close(self) -> None:
        self.done.set()
        self.thread.join(5)
        close_bus(self.bus)


def mil_requests(name):
    return mil_requests_for(load_scenario(name))


@pytest.mark.parametrize("name", ["tip-in", "tip-in-backlash"])
@pytest.mark.parametrize("interface", ["virtual", None])  # None: broker, separate processes
def test_lockstep_is_bit_identical_to_the_in_process_loop(tmp_path, name, interface):
    requests, kpis = mil_requests(name)
    res = run_rig(RunSpec(load_scenario(name), CAL, "lockstep", bus=BusSpec(interface)))
    assert res.plant["clamp_requests_raw"] == requests
    rig_kpis = trace_kpis(res.trace)
    for key in KPI_KEYS:
        assert rig_kpis[key] == kpis[key], key
    assert res.plant["safe_default_periods"] == 0


def test_the_plant_process_runs_the_spec_it_is_given_model_options_included():
    """The scenario and the model options reach the plant process as the RunSpec says (a
    pipe, not argv strings): over the broker it is bit-identical to the in-process loop run
    with the same friction and actuator."""
    scen = load_scenario("tip-in").with_overrides(duration_s=1.5, gear=2)
    options = {"mu_scale": 1.2, "actuator_tau_s": 0.02}
    log = []
    run(scen, CAL, ecu_log=log, **options)
    res = run_rig(RunSpec(scen, CAL, "lockstep", options))
    assert res.plant["clamp_requests_raw"] == [out.clamp_force_req_raw for _, out in log]


def test_lockstep_waits_for_an_ecu_that_joins_after_the_plant(tmp_path):
    """The plant probes until an ECU answers: an ECU started only once the plant is already
    on the bus still gets every sync, and the run is still bit-identical to the loop."""
    scen = load_scenario("tip-in").with_overrides(duration_s=1.0)
    requests, _ = mil_requests_for(scen)
    cal_path = tmp_path / "cal.json"
    CAL.save(cal_path)
    with Broker() as broker:
        bus_args = ["-i", broker.interface, "-c", broker.channel]
        watch = can.Bus(interface=broker.interface, channel=broker.channel)
        plant = subprocess.Popen([sys.executable, "-m", "plant", "tip-in", "--lockstep",
                                  "--param", "duration_s=1.0", "--stats",
                                  str(tmp_path / "plant.json"), *bus_args],
                                 stderr=subprocess.DEVNULL)
        net = load_network()
        sync_id = net.spec("HARNESS_SYNC").frame_id
        ecu = None
        try:
            while True:  # the plant is up and probing: only now does the ECU start
                msg = watch.recv(timeout=30.0)
                assert msg is not None, "the plant never probed"
                if msg.arbitration_id == sync_id and \
                        net.packers[sync_id].unpack(bytes(msg.data))["SyncStep"] == PROBE:
                    break
            ecu = subprocess.Popen([sys.executable, "-m", "ecu", "--calibration",
                                    str(cal_path), "--lockstep", *bus_args],
                                   stderr=subprocess.DEVNULL)
            assert plant.wait(60) == 0 and ecu.wait(60) == 0
        finally:
            for proc in (plant, ecu):
                if proc is not None and proc.poll() is None:
                    proc.kill()
            close_bus(watch)
    stats = json.loads((tmp_path / "plant.json").read_text())
    assert stats["clamp_requests_raw"] == requests


def mil_requests_for(scenario):
    log = []
    trace = run(scenario, CAL, ecu_log=log)
    return [out.clamp_force_req_raw for _, out in log], trace_kpis(trace)


#: real time: every message's mean cycle within this of its DBC cycle time
CYCLE_TOLERANCE = 0.10
#: real time vs lock-step: overshoot within this many percentage points. How it was derived:
#: the ECU steps on the plant's period marker (sampling delay p50 0.05 ms, p99 0.1 ms) and the
#: request applies at the plant's next 1 ms step, so real time lags lock-step by ~1.05 ms.
#: Measured (`python bench/bench_realtime_kpis.py --runs 20` and `--runs 10`, and 12 runs of
#: `hil run tip-in --json`), 42 real-time runs on the 2-core VM: overshoot 9.81-9.90 % in 41,
#: 9.19 % in one (relock 0.42 s later), against 9.80 % in lock-step: the largest deviation is
#: 0.6 points; the bound is about three times that. (With the ECU on its own clock, phase
#: anywhere in 0-10 ms: 9.9-36.2 % in six runs.)
REALTIME_OVERSHOOT_POINTS = 2.0
#: ... and the slip area within this fraction: 18.2 rad in 41 of those runs (lock-step 18.2),
#: 26.2 rad (+44 %) in the run that relocked late (25.7 rad, +41 %, in an earlier one):
#: re-engagement's lock test (slip under 5 rpm for 30 ms) is crossed one escalation later
#: after a 1 ms shift, a sensitivity of the controller (the robust-control issue), not of
#: the rig
REALTIME_SLIP_AREA_REL = 0.5


#: a run in which a node was this late was stalled by the machine (the VM's host): the E2E
#: timeout is 3 cycles (30 ms), and frames due every 10 ms then miss it; such a run is run
#: again (at most twice), it is not a clean run of the rig. Seen: 1 run in 11 (plant late);
#: once in ~30 `make test` runs an ECU kept off the CPU ~40-70 ms (its requests missing for
#: 7 periods), which only the plant's measure of the ECU's answers (`reply_ms`) shows.
HOST_STALL_MS = 20.0


def _realtime_run_the_host_did_not_stall(tmp_path, scen, params, attempts=3):
    tmp_path.mkdir(parents=True, exist_ok=True)
    stalls = []
    for attempt in range(attempts):
        log = tmp_path / f"rt{attempt}.blf"
        res = run_rig(RunSpec(scen, CAL, "realtime", logs=(str(log),)))
        if res.host_stall_ms() < HOST_STALL_MS:
            return res, log
        stalls.append(round(res.host_stall_ms(), 1))
    pytest.fail(f"the machine stalled a node in every run: {stalls} ms")


#: real-time runs whose KPIs are compared with lock-step's: the median is, so one run in the
#: ~23 % re-engagement mode (about 1 in 25 runs, cause not established: see the README's
#: known gaps) cannot fail the test, while two in three (p < 1 %) still would
KPI_RUNS = 3


def test_a_clean_realtime_run_is_clean_and_keeps_cycle_times_and_kpis(tmp_path):
    """5 s of S1 in real time over the broker, no fault, three runs: every error counter is 0
    in every run (E2E of every kind, timeouts, SecOC, safe-default periods), every message
    keeps its DBC cycle, and the median KPIs are lock-step's within the bounds above."""
    scen = load_scenario("tip-in").with_overrides(duration_s=5.0)
    runs = []
    for i in range(KPI_RUNS):
        res, log = _realtime_run_the_host_did_not_stall(tmp_path / f"run{i}", scen,
                                                        ["duration_s=5.0"])
        assert {k: n for k, n in res.error_counts().items() if n} == {}
        assert res.plant["completed"] and res.ecu["steps"] > 500
        # the ECU steps on the period's own frames: the engine frame is fresh at every step
        assert res.ecu["sample_age_ms"]["p50"] < 1.0
        runs.append(trace_kpis(res.trace))
    dec = decode_log(log)
    net = load_network()
    for name in ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2", "CLUTCH_REQ", "CLUTCH_STATUS",
                 "CLUTCH_DIAG"):
        st = dec.stats[name]
        assert st.count > 200, name
        assert st.cycle_ms == pytest.approx(net.spec(name).cycle_s * 1e3,
                                            rel=CYCLE_TOLERANCE), name
    lock = trace_kpis(run(scen, CAL))
    overshoot = sorted(k["overshoot_pct"] for k in runs)[KPI_RUNS // 2]
    slip = sorted(k["slip_area_rad"] for k in runs)[KPI_RUNS // 2]
    print(f"real time: overshoot {[round(k['overshoot_pct'], 2) for k in runs]} % "
          f"(lock-step {lock['overshoot_pct']:.2f} %), slip area "
          f"{[round(k['slip_area_rad'], 1) for k in runs]} rad ({lock['slip_area_rad']:.1f})")
    assert abs(overshoot - lock["overshoot_pct"]) <= REALTIME_OVERSHOOT_POINTS
    assert slip == pytest.approx(lock["slip_area_rad"], rel=REALTIME_SLIP_AREA_REL)
    assert all(k["relock_s"] is not None for k in runs)


def test_killing_the_ecu_mid_run_gives_safe_default_and_no_orphans(tmp_path):
    pids = {}
    with Broker() as broker:
        watcher = AtSimTime(broker, 1.0, lambda: os.kill(pids["ecu"], signal.SIGKILL))
        try:
            with pytest.raises(RigError, match=r"ECU process died \(signal 9\)") as err:
                run_rig(RunSpec(load_scenario("tip-in"), CAL, "realtime",
                                bus=BusSpec(broker.interface, broker.channel)),
                        on_started=lambda p: (pids.update(p), watcher.thread.start()))
        finally:
            watcher.close()
    res = err.value.result
    assert res is not None and res.plant["safe_default_periods"] > 0
    t, cmd = res.trace["t_s"], res.trace["clamp_cmd_n"]
    after = (t > 1.0)
    # the actuator demand is back at full clamp within the request timeout (3 x 10 ms) plus
    # one ECU period of phase, and stays there
    full_from = next(i for i in range(len(t)) if after[i] and all(cmd[i:] == 4000.0))
    assert t[full_from] - 1.0 <= 0.10
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_cli_end_to_end_run_decode_plot_and_stock_tools(tmp_path):
    out = tmp_path / "run"

    def hil(*args):
        return subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True,
                              text=True, timeout=300)

    r = hil("run", "tip-in", "--lockstep", "--out", str(out))
    assert r.returncode == 0, r.stderr
    for f in ("run.blf", "run.asc", "run.log", "decoded.csv", "kpis.json", "plot.png"):
        assert (out / f).stat().st_size > 0, f
    r = hil("decode", str(out / "run.blf"), "--csv", str(tmp_path / "d.csv"))
    assert r.returncode == 0 and "CLUTCH_REQ" in r.stdout
    assert "EngineSpeed" in (tmp_path / "d.csv").read_text().splitlines()[0]
    r = hil("plot", str(out / "run.asc"), "--out", str(tmp_path / "p.png"))
    assert r.returncode == 0 and (tmp_path / "p.png").stat().st_size > 10_000
    with open(out / "run.log") as fh:
        r = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                            str(load_network().path)], stdin=fh, capture_output=True,
                           text=True, timeout=120)
    assert r.returncode == 0 and "CLUTCH_REQ(" in r.stdout and "HARNESS_SYNC(" in r.stdout
    r = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay",
                        str(out / "run.blf")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(list(can.LogReader(str(out / "run.asc")))) == \
        len(list(can.LogReader(str(out / "run.blf"))))


@pytest.mark.parametrize(("args", "needle"), [
    (("run", "tip-in", "--lockstep", "-i", "nosuchbus"), "interface 'nosuchbus'"),
    (("decode", "/nonexistent.blf"), "no such file"),
    (("run", "nope", "--lockstep"), "scenario 'nope'"),
])
def test_bad_rig_input_is_one_line(args, needle):
    r = subprocess.run([sys.executable, "-m", "hil", *args], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.strip().splitlines() if ln.startswith("hil: error")]
    assert len(err) == 1 and needle in err[0]


@pytest.mark.parametrize("node", ["plant", "ecu"])
def test_a_node_refuses_a_malformed_bus_option_in_one_line(node, tmp_path):
    first = ["tip-in"] if node == "plant" else ["--calibration", str(tmp_path / "cal.json")]
    CAL.save(tmp_path / "cal.json")
    r = subprocess.run([sys.executable, "-m", node, *first, "-i", "virtual", "-c", "x",
                        "--bus-option", "batch_tx"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.strip().splitlines() if "error" in ln]
    assert len(err) == 1 and "--bus-option 'batch_tx': expected NAME=VALUE" in err[0]


def test_stopping_the_broker_mid_run_stops_the_rig_cleanly(tmp_path):
    broker = Broker()
    watcher = AtSimTime(broker, 1.0, broker.close)
    pids = {}
    try:
        with pytest.raises(RigError, match="process"):
            run_rig(RunSpec(load_scenario("tip-in"), CAL, "realtime",
                            bus=BusSpec(broker.interface, broker.channel)),
                    on_started=lambda p: (pids.update(p), watcher.thread.start()))
    finally:
        broker.close()
        watcher.close()
    assert pids
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def _node_processes_of_this_test() -> list[int]:
    """Running children of this process that are rig nodes (``-m plant`` / ``-m ecu``)."""
    found = []
    for task in os.listdir(f"/proc/{os.getpid()}/task"):
        try:
            kids = open(f"/proc/{os.getpid()}/task/{task}/children").read().split()
        except OSError:
            continue
        for pid in kids:
            try:
                cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
                state = open(f"/proc/{pid}/stat").read().rpartition(")")[2].split()[0]
            except OSError:
                continue
            if state != "Z" and (b"ecu" in cmd or b"plant" in cmd):
                found.append(int(pid))
    return found


def test_a_restarted_ecu_resynchronises_its_freshness_and_takes_over():
    pids = {}
    with Broker() as broker:
        watcher = AtSimTime(broker, 1.0, lambda: os.kill(pids["ecu"], signal.SIGKILL))
        try:
            res = run_rig(RunSpec(load_scenario("tip-in"), CAL, "realtime",
                                  bus=BusSpec(broker.interface, broker.channel),
                                  restart_ecu=True),
                          on_started=lambda p: (pids.update(p), watcher.thread.start()))
        finally:
            watcher.close()
    assert res.plant["completed"]
    # the restart gap, in ECU periods: a new ECU process needs > 0.1 s to start and be valid
    assert res.plant["safe_default_periods"] > 10
    assert res.plant["secoc"]["resyncs"] >= 1  # the new ECU's freshness was adopted
    assert res.trace["clamp_cmd_n"][-1] == 4000.0
    assert res.ecu["steps"] > 100  # the second ECU ran the rest of the scenario
    assert _node_processes_of_this_test() == []


def _stalled_run(scen, pids, stall):
    with Broker(realtime=True) as broker:
        watcher = AtSimTime(broker, 0.6, stall)
        try:
            return run_rig(RunSpec(scen, CAL, "realtime",
                                   bus=BusSpec(broker.interface, broker.channel)),
                           on_started=lambda p: (pids.update(p), watcher.thread.start()))
        finally:
            watcher.close()


def test_a_stalled_plant_pauses_its_simulation_instead_of_catching_up():
    """SIGSTOP the plant for 10 ms in the middle of the tip-in (what a stall of the machine
    does): it pauses its simulation for the stall (reported) instead of running the missed
    steps in a burst the ECU cannot answer, and no error counter moves. 10 ms: a loaded
    machine may stretch the stall, and past the E2E timeout (30 ms) the ECU rightly faults.
    The KPIs are not asserted here: with the stall, S1 (3 s) gave 6.9-11.1 % against 8.1 %
    in lock-step over eight runs (catching up instead: 6.9, 14.8, 6.9 % in three), the
    re-engagement's sensitivity to a few ms of timing (the robust-control issue's)."""
    import time

    pids = {}
    scen = load_scenario("tip-in").with_overrides(duration_s=3.0)

    def stall() -> None:
        os.kill(pids["plant"], signal.SIGSTOP)
        end = time.monotonic() + 0.010  # the stall's length: the stimulus, not a sync
        while time.monotonic() < end:
            pass
        os.kill(pids["plant"], signal.SIGCONT)

    for _ in range(3):  # a machine that stretches the stall past HOST_STALL_MS: again
        res = _stalled_run(scen, pids, stall)
        if res.host_stall_ms() < HOST_STALL_MS:
            break
    assert res.plant["paused_ms"] >= 8.0
    assert any(8.0 <= late_ms for _, late_ms in res.plant["overrun_at"])
    assert {k: n for k, n in res.error_counts().items() if n} == {}
    assert res.plant["completed"] and trace_kpis(res.trace)["relock_s"] is not None
