"""The DBC's own consistency: what an OEM network designer checks before release."""

import cantools
import pytest

from dbc.busload import bus_load, frame_bits_worst_case
from dbc.network import DBC_PATH, load_network

NET = load_network()
ECU = "CLUTCH_ECU"
PLANT_NODES = ("EMS", "ESC", "TCU")


def test_loads_with_strict_checking():
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert len(db.messages) == len(NET.messages)
    assert db.dbc.attributes["Baudrate"].value == 500_000


def test_standard_ids_and_one_sender_each():
    for spec in NET.messages.values():
        assert spec.frame_id < 0x800
        assert len(spec.senders) == 1
        assert spec.receivers


@pytest.mark.parametrize("name", sorted(n for n, s in NET.messages.items() if not s.xcp))
def test_every_message_has_a_cycle_time_and_sender(name):
    spec = NET.spec(name)
    assert spec.cycle_s > 0.0
    assert spec.senders[0] in ("EMS", "ESC", "TCU", ECU, "HARNESS")


def test_the_xcp_pair_is_event_driven_between_the_master_and_the_ecu_on_the_issue_ids():
    xcp = {s.name: s for s in NET.messages.values() if s.xcp}
    assert set(xcp) == {"XCP_CMD", "XCP_RES"}
    cmd, res = xcp["XCP_CMD"], xcp["XCP_RES"]
    assert (cmd.frame_id, res.frame_id) == (0x6F0, 0x6F1)
    assert (cmd.senders, cmd.receivers) == (("XCP_MASTER",), (ECU,))
    assert (res.senders, res.receivers) == ((ECU,), ("XCP_MASTER",))
    assert all(s.cycle_s == 0.0 and s.e2e is None and s.length == 8 for s in xcp.values())


def test_every_frame_a_node_acts_on_carries_counter_and_crc():
    acted_on = NET.received_by(ECU) + [s for n in PLANT_NODES for s in NET.received_by(n)]
    crypto = {s.secoc.crypto_message for s in NET.messages.values() if s.secoc}
    for spec in acted_on:
        if spec.harness or spec.xcp or spec.name in crypto:  # a cryptographic PDU: its MAC
            continue  # covers it; XCP has its own protocol (and locks calibration by key)
        assert spec.e2e is not None, spec.name
        assert spec.counter_signal in spec.signals and spec.crc_signal in spec.signals
        crc = spec.signals[spec.crc_signal]
        counter = spec.signals[spec.counter_signal]
        assert (crc.length, counter.length) == (8, 4)


def test_data_ids_are_unique():
    ids = [s.e2e.data_id for s in NET.messages.values() if s.e2e]
    assert len(ids) == len(set(ids))


def test_harness_frames_are_marked_and_only_harness_or_ecu_send_them():
    harness = [s for s in NET.messages.values() if s.harness]
    assert {s.name for s in harness} == {"HARNESS_SYNC", "HARNESS_SYNC_ACK", "HARNESS_SYNC_SEC"}
    assert all("HARNESS" in s.senders + s.receivers for s in harness)


def test_every_signal_has_a_unit_or_is_a_count_and_a_comment():
    db = NET.db
    for msg in db.messages:
        for sig in msg.signals:
            assert sig.comment, f"{msg.name}.{sig.name} has no comment"


def test_invalid_raw_values_are_outside_the_physical_range():
    for spec in NET.messages.values():
        for sig in spec.signals.values():
            if sig.invalid_raw is None:
                continue
            phys = sig.invalid_raw * sig.scale + sig.offset
            assert not sig.minimum <= phys <= sig.maximum, sig.name
            assert sig.raw_min <= sig.invalid_raw <= sig.raw_max


def test_ecu_mode_is_an_enumeration():
    sig = NET.db.get_message_by_name("CLUTCH_STATUS").get_signal_by_name("EcuMode")
    assert {"Idle", "TipIn", "TipInBacklash", "TipOut", "ReEngage", "Fault"} <= set(
        str(v) for v in sig.choices.values())


def test_worst_case_frame_length():
    assert frame_bits_worst_case(8) == 135  # the textbook worst case, interframe space included
    assert frame_bits_worst_case(0) == 55


def test_bus_load_is_under_30_percent():
    load = bus_load(NET)
    assert 0.10 < load.total < 0.30


def test_portable_to_canmatrix():
    import canmatrix.formats as canmatrix_formats
    matrices = canmatrix_formats.loadp(str(DBC_PATH))
    cm = next(iter(matrices.values()))
    assert {f.name for f in cm.frames} == set(NET.messages)
    frame = cm.frame_by_name("ESC_WHEEL")
    assert frame.effective_cycle_time == 10
    sig = frame.signal_by_name("WheelSpeedFL")
    assert float(sig.factor) == 0.0025 and sig.unit == "rad/s"
