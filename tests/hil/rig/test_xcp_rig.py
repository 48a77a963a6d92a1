"""A real XCP master (pyXCP, none of ours) on the running rig, attached as a user would: a relay
bus, `hil run --realtime -i relay -c ... --xcp-key K`, the master on the same bus. What it reads
is what the ECU sent in the same step; calibration stays locked without the key; a download
outside the limits is refused with the XCP error; a wrong key locks the master out."""

from __future__ import annotations

import contextlib
import json
import struct
import subprocess
import sys
import threading
import time

import can
import numpy as np
import pytest

from dbc.network import load_network
from dbc.secoc import SecOCKey
from ecu.xcp import ERR, RESOURCE_CAL_PAG, unlock_key, xcp_secret
from ecu.xcp_memory import XcpMemory
from hil.params import build_calibration
from hil.rig.broker import Broker

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

NET = load_network()
MEM = XcpMemory(build_calibration({}), NET)
MEAS = {m.name: m for m in MEM.meas}
CHARS = {c.name: c for c in MEM.chars}
DIAG, RES = NET.spec("CLUTCH_DIAG").frame_id, NET.spec("XCP_RES").frame_id


class Recorder:
    """Every frame on the bus, in the order the relay delivers it (per sender, sent order)."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus, self.frames, self.lock = bus, [], threading.Lock()
        self.first_diag = threading.Event()
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop:
            msg = self.bus.recv(0.1)
            if msg is None:
                continue
            with self.lock:
                self.frames.append((msg.arbitration_id, bytes(msg.data)))
            if msg.arbitration_id == DIAG:
                self.first_diag.set()

    def snapshot(self) -> list[tuple[int, bytes]]:
        with self.lock:
            return list(self.frames)


@contextlib.contextmanager
def _s1_on(broker: Broker, key_file, duration_s: float, event_s: float = 0.5):
    """A real-time S1 run of ``duration_s`` (tip-in at ``event_s``) on ``broker`` with XCP
    keys from ``key_file``, and a recorder of the bus, once the ECU is sending."""
    rec_bus = can.Bus(interface=broker.interface, channel=broker.channel)
    rec = Recorder(rec_bus)
    run = subprocess.Popen(
        [sys.executable, "-m", "hil", "run", "tip-in", "--realtime", "-i", broker.interface,
         "-c", broker.channel, "--xcp-key", str(key_file), "--param",
         f"duration_s={duration_s:g}", "--param", f"event_s={event_s:g}", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert rec.first_diag.wait(60), "the ECU never sent CLUTCH_DIAG"
        yield run, rec
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
        rec.stop = True
        rec.thread.join()
        rec_bus.shutdown()


def _pyxcp_app():
    """pyXCP's configuration for the DBC's XCP IDs. Its error handling retries or calls a
    seed-and-key DLL; off, a negative response raises XcpResponseError with its code, as a
    test wants."""
    from pyxcp.config import create_application_from_config

    return create_application_from_config({
        "Transport": {"CAN": {"can_id_master": NET.spec("XCP_CMD").frame_id,
                              "can_id_slave": RES}},
        "General": {"disable_error_handling": True}})


@contextlib.contextmanager
def _master(new_bus):
    """A pyXCP master on a bus of its own (its receive thread owns the bus it is given)."""
    from pyxcp.master import Master

    app = _pyxcp_app()
    bus = new_bus()
    try:
        with Master("can", config=app, transport_layer_interface=bus) as master:
            yield master
    finally:
        bus.shutdown()


def _refused(call, *args) -> int:
    """The XCP error code a command is refused with."""
    from pyxcp.types import XcpResponseError

    with pytest.raises(XcpResponseError) as exc:
        call(*args)
    return int(exc.value.get_error_code())


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """A relay, the rig's real-time run of S1 on it (ECU with its XCP slave), the key file."""
    tmp = tmp_path_factory.mktemp("xcp")
    key_file = tmp / "xcp.key"
    with Broker() as broker:
        run = subprocess.Popen(
            [sys.executable, "-m", "hil", "run", "tip-in", "--realtime", "-i", broker.interface,
             "-c", broker.channel, "--xcp-key", str(key_file), "--param", "duration_s=6",
             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        rec_bus = can.Bus(interface=broker.interface, channel=broker.channel)
        rec = Recorder(rec_bus)
        ended: list[tuple[int, str, str]] = []

        def finish() -> tuple[int, str, str]:
            if not ended:
                out, err = run.communicate(timeout=120)
                ended.append((run.returncode, out, err))
            return ended[0]

        try:
            assert rec.first_diag.wait(60), "the ECU never sent CLUTCH_DIAG"
            yield {"finish": finish, "rec": rec, "secret": xcp_secret(SecOCKey.load(key_file)),
                   "bus": lambda: can.Bus(interface=broker.interface, channel=broker.channel)}
        finally:
            finish()
            rec.stop = True
            rec.thread.join()
            rec_bus.shutdown()


def test_a_master_reads_what_the_ecu_sent_in_the_same_step(rig):
    accel = MEAS["AccelMeasured"]
    assert MEAS["SlipSpeed"].address == accel.address + 2  # one 4-byte upload reads both
    read = []
    with _master(rig["bus"]) as x:
        assert x.connect().maxCto == 8
        ident = x.getId(1)
        x.setMta(0xFFFF0000)  # GET_ID left the MTA on the text
        assert bytes(x.upload(ident.length)) == b"antishuffle.a2l"
        for _ in range(30):
            read.append(bytes(x.shortUpload(4, accel.address)))
            time.sleep(0.02)
        x.disconnect()
    frames = rig["rec"].snapshot()
    spec = NET.db.get_message_by_frame_id(DIAG)
    matched = 0
    last_diag = None
    responses = iter(read)
    for frame_id, data in frames:
        if frame_id == DIAG:
            last_diag = spec.decode(data, decode_choices=False, scaling=False)
        elif frame_id == RES and len(data) == 5 and data[0] == 0xFF:
            got = next(responses)
            assert data[1:] == got  # the recorder saw what the master got
            a, s = struct.unpack("<hh", got)
            assert (a, s) == (last_diag["AccelMeasured"], last_diag["SlipSpeed"])
            matched += 1
    assert matched == len(read) == 30


def test_calibration_is_locked_without_the_key_and_range_checked_with_it(rig):
    gain = CHARS["gain_tip_in"]
    with _master(rig["bus"]) as x:
        x.connect()
        x.setMta(gain.address)
        assert _refused(x.download, struct.pack("<i", 300)) == ERR["ACCESS_LOCKED"]
        seed = x.getSeed(0, RESOURCE_CAL_PAG)
        key = unlock_key(rig["secret"], bytes(seed.seed), RESOURCE_CAL_PAG)
        assert not x.unlock(len(key), key).calpag  # CAL/PAG no longer protected
        x.setMta(gain.address)  # above ecu.limits' bound:
        assert _refused(x.download, struct.pack("<i", gain.high + 1)) == ERR["OUT_OF_RANGE"]
        before = struct.unpack("<i", bytes(x.shortUpload(4, gain.address)))[0]
        x.setMta(gain.address)
        x.download(struct.pack("<i", before + 10))
        assert struct.unpack("<i", bytes(x.shortUpload(4, gain.address)))[0] == before + 10
        x.disconnect()


def test_a_wrong_key_disconnects_and_locks_the_next_seed_out(rig):
    with _master(rig["bus"]) as x:
        x.connect()
        x.getSeed(0, RESOURCE_CAL_PAG)
        assert _refused(x.unlock, 6, bytes(6)) == ERR["ACCESS_LOCKED"]
        x.connect()  # the wrong key disconnected us
        # within the lock-out (1 s of ECU events) no new seed, so no second guess
        assert _refused(x.getSeed, 0, RESOURCE_CAL_PAG) == ERR["ACCESS_LOCKED"]
        x.disconnect()


def test_the_run_ends_clean_with_the_master_attached(rig):
    """Last (module order): the run finishes, its ECU counted the one wrong key."""
    code, out, err = rig["finish"]()
    assert code == 0, err
    report = json.loads(out)
    assert report["bus"]["ecu"]["xcp"]["unlock_failures"] == 1


#: pyXCP's names for the memory map's types
_PYXCP_TYPES = {(1, False): "U8", (1, True): "I8", (2, False): "U16", (2, True): "I16",
                (4, False): "U32", (4, True): "I32"}
#: five measurements and the frame each is sent in (state_integ: the core's, in no frame)
DAQ_SIGNALS = {"EcuMode": "CLUTCH_STATUS", "ClampForceReq": "CLUTCH_REQ",
               "AccelMeasured": "CLUTCH_DIAG", "SlipSpeed": "CLUTCH_DIAG", "state_integ": None}


def _five_on_the_ecu_event():
    from pyxcp.daq_stim import DaqList

    return DaqList(name="five", event_num=0, stim=False, enable_timestamps=True, priority=0,
                   prescaler=1, measurements=[
                       (n, MEAS[n].address, 0, _PYXCP_TYPES[(MEAS[n].size, MEAS[n].signed)])
                       for n in DAQ_SIGNALS])


def _daq_of_a_whole_run(tmp_path, policy_for) -> list[tuple[int, bytes]]:
    """A real-time S1 run of 2.5 s measured from its pre-roll to its end by pyXCP's DAQ with
    the policy ``policy_for(daq_list)``; the bus's frames."""
    key_file = tmp_path / "xcp.key"
    SecOCKey.generate(key_file)
    from pyxcp.config import reset_application, set_application
    from pyxcp.master import Master

    with Broker() as broker, _s1_on(broker, key_file, 2.5) as (run, rec):
        try:
            app = _pyxcp_app()
            set_application(app)  # else pyXCP's DAQ processor parses pytest's command line
            policy = policy_for(_five_on_the_ecu_event())
            bus = can.Bus(interface=broker.interface, channel=broker.channel)
            with Master("can", config=app, transport_layer_interface=bus,
                        policy=policy) as x:
                x.connect()
                seed = x.getSeed(0, 0x04)
                key = unlock_key(xcp_secret(SecOCKey.load(key_file)), bytes(seed.seed), 0x04)
                x.unlock(len(key), key)
                policy.setup()
                policy.start()
                out, err = run.communicate(timeout=120)  # the whole run: the ECU is gone
            bus.shutdown()
        finally:
            reset_application()
    assert run.returncode == 0, err
    return rec.snapshot()


def _assert_one_sample_per_step(rows: list[dict[str, int]], frames) -> None:
    """Each DAQ sample equals what the ECU sent in its step's frames, one per step, none
    missing, the tip-in among them."""
    steps: list[dict[str, int]] = []  # each step sends CLUTCH_REQ, STATUS, DIAG, its DTOs
    current: dict[str, int] = {}
    dto_steps = []
    names = {NET.spec(m).frame_id: m for m in ("CLUTCH_REQ", "CLUTCH_STATUS", "CLUTCH_DIAG")}
    for frame_id, data in frames:
        if frame_id in names:
            msg = NET.db.get_message_by_frame_id(frame_id)
            current.update(msg.decode(data, decode_choices=False, scaling=False))
            if names[frame_id] == "CLUTCH_DIAG":
                steps.append(dict(current))
        elif frame_id == RES and data[0] == 0x00:  # a sample's first ODT (absolute PID 0)
            dto_steps.append(len(steps) - 1)
    assert len(rows) == len(dto_steps) > 150  # pre-roll and 2.5 s of run at 10 ms
    assert dto_steps == list(range(dto_steps[0], dto_steps[0] + len(dto_steps)))  # none lost
    assert any(r["EcuMode"] == 2 for r in rows)  # the tip-in is in the record
    for row, k in zip(rows, dto_steps, strict=True):
        for name, frame in DAQ_SIGNALS.items():
            if frame is not None:
                assert row[name] == steps[k][name], (k, name)


def test_a_daq_list_of_five_measurements_samples_every_step_of_a_whole_run(tmp_path):
    """pyXCP sets up a DAQ list on the ECU's task event (with timestamps) and records S1 from
    the pre-roll to the end: one sample per ECU step, none missing, each equal to what the
    ECU sent in that step's frames, stamped with that step's time."""
    from pyxcp.daq_stim import DaqOnlinePolicy

    class Collect(DaqOnlinePolicy):
        def initialize(self) -> None:
            self.rows: list[tuple[int, list[int]]] = []

        def on_daq_list(self, daq_list, timestamp0, timestamp1, payload) -> None:
            self.rows.append((timestamp1, list(payload)))

        def finalize(self) -> None:
            pass

    made: list[Collect] = []

    def collect_for(daq) -> Collect:
        made.append(Collect([daq]))
        return made[0]

    frames = _daq_of_a_whole_run(tmp_path, collect_for)
    collect = made[0]
    order = [h[0] for h in collect.daq_lists[0].headers]
    _assert_one_sample_per_step(
        [dict(zip(order, values, strict=True)) for _, values in collect.rows], frames)
    stamps = [ts for ts, _ in collect.rows]
    gaps = [b - a for a, b in zip(stamps[:-1], stamps[1:], strict=True)]
    assert min(gaps) > 0 and sorted(gaps)[len(gaps) // 2] == pytest.approx(10e6, rel=0.05)


def test_a_pyxcp_recording_converts_to_mdf4_with_every_step_in_it(tmp_path):
    """pyXCP's own recorder (``.xmraw``) and its MDF4 converter: the file asammdf opens has
    the five measurements by name, one sample per step as the ECU sent them."""
    asammdf = pytest.importorskip("asammdf", reason="the mdf extra (in the test extra)")
    from pyxcp.daq_stim import DaqRecorder
    from pyxcp.recorder.converter import MdfConverter

    recording = tmp_path / "s1.xmraw"
    frames = _daq_of_a_whole_run(tmp_path, lambda daq: DaqRecorder([daq], str(recording)))
    MdfConverter(str(recording)).run()
    with asammdf.MDF(str(recording.with_suffix(".mf4"))) as mdf:
        columns = {name: mdf.get(name).samples.tolist() for name in DAQ_SIGNALS}
        stamps = mdf.get("EcuMode").timestamps
    _assert_one_sample_per_step(
        [dict(zip(columns, values, strict=True)) for values in zip(*columns.values(),
                                                                  strict=True)], frames)
    assert sorted(np.diff(stamps))[len(stamps) // 2] == pytest.approx(0.01, rel=0.2)


def test_a_download_in_real_time_changes_the_run_as_the_new_value_does_in_process(tmp_path):
    """The planned closing's end downloaded during the pre-roll (150 -> 100 periods after the
    event, 1.5 -> 1.0 s): the real-time run's slip energy is the in-process run's with the new
    value (the rig follows the in-process loop closely), not the shipped value's. The pre-roll
    is 2 s, so that pyXCP's start-up fits in it on a loaded machine; that the download came
    before the tip-in is read back from the ECU itself (its mode, uploaded after the
    download)."""
    from hil.analysis.kpi import trace_kpis
    from hil.rig.mil import run as run_mil
    from plant.scenario import load_scenario

    cal = build_calibration({})
    event_s, duration_s = 2.0, 4.5  # the tip-in's 2.5 s as in a 3 s S1
    scenario = load_scenario("tip-in").with_overrides(duration_s=duration_s, event_s=event_s)
    shipped = trace_kpis(run_mil(scenario, cal))["slip_energy_j"]
    expected = trace_kpis(run_mil(scenario, cal.with_changes(close_plan_steps=100)))[
        "slip_energy_j"]
    assert expected < 0.8 * shipped  # the change is one the KPI shows (783 J against 1174)
    key_file = tmp_path / "xcp.key"
    SecOCKey.generate(key_file)
    target, mode = CHARS["close_plan_steps"], MEAS["EcuMode"]
    with Broker() as broker, _s1_on(broker, key_file, duration_s, event_s) as (run, rec):
        new_bus = lambda: can.Bus(interface=broker.interface,  # noqa: E731
                                  channel=broker.channel)
        with _master(new_bus) as x:
            x.connect()
            seed = x.getSeed(0, RESOURCE_CAL_PAG)
            key = unlock_key(xcp_secret(SecOCKey.load(key_file)), bytes(seed.seed),
                             RESOURCE_CAL_PAG)
            x.unlock(len(key), key)
            x.setMta(target.address)
            x.download(struct.pack("<i", 100))
            mode_after = bytes(x.shortUpload(mode.size, mode.address))[0]
            x.disconnect()
        out, err = run.communicate(timeout=120)
    assert run.returncode == 0, err
    assert mode_after in (0, 1), mode_after  # still idle: downloaded before the tip-in
    got = json.loads(out)["slip_energy_j"]
    assert abs(got - expected) < 0.05 * expected, (got, expected, shipped)
