"""Codec: round trips through cantools, one rounding rule, clear send-side errors, and a receive
path that never raises."""

import math

import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from dbc.codec import EncodeError, Receiver, Transmitter, phys_to_raw, raw_to_phys
from dbc.e2e import E2EStatus
from dbc.network import load_network

NET = load_network()
NAMES = sorted(NET.messages)


def data_signals(name):
    spec = NET.spec(name)
    return {k: s for k, s in spec.signals.items() if k not in (spec.counter_signal,
                                                                spec.crc_signal)}


def extreme_raw(sig, which):
    lo = math.ceil((sig.minimum - sig.offset) / sig.scale - 1e-9)
    hi = math.floor((sig.maximum - sig.offset) / sig.scale + 1e-9)
    return lo if which == "min" else hi


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("which", ["min", "max"])
def test_round_trip_raw_at_range_ends(name, which):
    values = {k: extreme_raw(s, which) for k, s in data_signals(name).items()}
    tx = Transmitter(NET)
    rx = Receiver(NET, [name])
    for k in range(3):  # three frames: E2E valid from the second
        data = tx.encode(name, values, raw=True)
        assert rx.receive(NET.spec(name).frame_id, data, 0.01 * k).accepted
    got = rx.raw(name)
    for key, v in values.items():
        assert got[key] == v
        assert rx.signal(name, key) == (v, True)


@seed(20261214)
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_round_trip_physical_random(data):
    name = data.draw(st.sampled_from(NAMES))
    values = {}
    for key, sig in data_signals(name).items():
        lo, hi = extreme_raw(sig, "min"), extreme_raw(sig, "max")
        raw = data.draw(st.integers(lo, hi))
        values[key] = raw_to_phys(sig, raw)
    frame = Transmitter(NET).encode(name, values)
    decoded = NET.db.decode_message(NET.spec(name).frame_id, frame, decode_choices=False)
    for key, sig in data_signals(name).items():
        assert decoded[key] == pytest.approx(values[key], abs=sig.scale * 1e-6)


def test_exact_bytes_of_a_known_frame():
    frame = Transmitter(NET).encode("EMS_1", {"EngineSpeed": 1500.0, "EngineTorqueActual": 10.0,
                                               "AccelPedalPos": 12.4})
    # speed 6000 = 0x1770, torque (10+100)/0.1 = 1100 = 0x44C, pedal 31; counter 0
    assert frame[1:].hex() == "0070174c041f00"
    assert frame[0] == 0x06


class TestRounding:
    sig = NET.spec("EMS_1").signals["EngineSpeed"]  # 0.25 rpm per LSB

    def test_half_lsb_rounds_up(self):
        assert phys_to_raw(self.sig, 0.125) == 1
        assert phys_to_raw(self.sig, 0.375) == 2  # cantools' half-to-even would give 2 here
        assert phys_to_raw(self.sig, 0.625) == 3  # ...and 2 here

    def test_just_below_half_rounds_down(self):
        assert phys_to_raw(self.sig, 0.1249) == 0

    def test_negative_offset_signal_rounds_half_up_too(self):
        tq = NET.spec("EMS_1").signals["EngineTorqueActual"]
        assert phys_to_raw(tq, -99.95) == 1  # (−99.95+100)/0.1 = 0.5 -> 1
        grade = NET.spec("ESC_2").signals["RoadGradient"]
        assert phys_to_raw(grade, -0.00005) == 0  # -0.5 LSB -> floor(0) = 0


class TestSendSideErrors:
    def test_out_of_range_names_the_signal_and_range(self):
        with pytest.raises(EncodeError, match=r"EngineSpeed = 20000.0 rpm: expected 0.0 to"):
            Transmitter(NET).encode("EMS_1", {"EngineSpeed": 20000.0})

    def test_unknown_signal(self):
        with pytest.raises(EncodeError, match="unknown signal"):
            Transmitter(NET).encode("EMS_1", {"EngineSpeeed": 1.0})

    def test_raw_must_fit_the_bit_field(self):
        with pytest.raises(EncodeError, match="AccelPedalPos raw = 256"):
            Transmitter(NET).encode("EMS_1", {"AccelPedalPos": 256}, raw=True)


def test_a_sent_message_deep_copies_to_an_independent_equal_frame():
    import copy
    msg = Transmitter(NET).message("EMS_1", {"EngineSpeed": 1000.0})
    twin = copy.deepcopy(msg)
    assert twin.equals(msg) and twin.data == msg.data
    twin.data[2] ^= 0xFF
    assert twin.data != msg.data


class TestReceiveSide:
    def test_counter_and_crc_are_filled_per_message(self):
        tx = Transmitter(NET)
        frames = [tx.encode("EMS_1", {}) for _ in range(16)]
        assert [f[1] & 0x0F for f in frames] == list(range(15)) + [0]

    def test_invalid_value_is_flagged_not_used(self):
        tx, rx = Transmitter(NET), Receiver(NET, ["EMS_1"])
        for k in range(2):
            rx.receive(0x110, tx.encode("EMS_1", {"AccelPedalPos": 255}, raw=True), k * 0.01)
        assert rx.signal("EMS_1", "AccelPedalPos") == (255, False)
        assert rx.signal("EMS_1", "EngineSpeed")[1] is True

    def test_out_of_range_raw_is_flagged_and_counted(self):
        tx, rx = Transmitter(NET), Receiver(NET, ["ESC_2"])
        for k in range(2):  # gradient raw 20000 = 2 rad, beyond the DBC's 0.5 rad
            rx.receive(0x140, tx.encode("ESC_2", {"RoadGradient": 20000}, raw=True), k * 0.02)
        assert rx.signal("ESC_2", "RoadGradient") == (20000, False)
        assert rx.out_of_range["RoadGradient"] == 1

    def test_unknown_id_is_counted(self):
        rx = Receiver(NET, ["EMS_1"])
        assert rx.receive(0x7FF, b"\x00" * 8, 0.0).name is None
        assert rx.unknown_frames == 1

    def test_bad_crc_keeps_the_last_good_values(self):
        tx, rx = Transmitter(NET), Receiver(NET, ["EMS_1"])
        rx.receive(0x110, tx.encode("EMS_1", {"EngineSpeed": 1000.0}), 0.0)
        bad = bytearray(tx.encode("EMS_1", {"EngineSpeed": 3000.0}))
        bad[3] ^= 0x01
        r = rx.receive(0x110, bytes(bad), 0.01)
        assert r.status is E2EStatus.WRONG_CRC and not r.accepted
        assert rx.raw("EMS_1")["EngineSpeed"] == 4000


@seed(20261215)
@settings(max_examples=300, deadline=None)
@given(frames=st.lists(st.tuples(st.sampled_from(["EMS_1", "ESC_2"]), st.integers(0, 65535),
                                 st.booleans()), max_size=6),
       poll_s=st.floats(0.0, 0.2))
def test_all_signals_at_once_agree_with_one_by_one(frames, poll_s):
    """``signals(name)`` is ``signal(name, s)`` for every s: before the first frame, with
    invalid and out-of-range values, after a CRC error and after a timeout."""
    tx, rx = Transmitter(NET), Receiver(NET, ["EMS_1", "ESC_2"])
    for k, (name, value, corrupt) in enumerate(frames):
        sig = "AccelPedalPos" if name == "EMS_1" else "RoadGradient"
        bits = NET.spec(name).signals[sig].length
        data = bytearray(tx.encode(name, {sig: value % (1 << bits) -
                                          (1 << (bits - 1) if sig == "RoadGradient" else 0)},
                                   raw=True))
        if corrupt:
            data[3] ^= 0x10
        rx.receive(NET.spec(name).frame_id, bytes(data), k * 0.01)
    rx.poll(len(frames) * 0.01 + poll_s)
    for name in ("EMS_1", "ESC_2"):
        raw, valid = rx.signals(name)
        one_by_one = {s: rx.signal(name, s) for s in NET.spec(name).signals}
        assert {s: (raw[s], valid[s]) for s in raw} == one_by_one


ECU_RX = ["EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2", "HARNESS_SYNC"]


@seed(20261214)
@settings(max_examples=3000, deadline=None)
@given(frame_id=st.one_of(st.integers(0, 0x7FF),
                          st.sampled_from([s.frame_id for s in NET.messages.values()])),
       data=st.binary(min_size=0, max_size=64))
def test_receive_never_raises_on_any_frame(frame_id, data):
    rx = Receiver(NET, ECU_RX)
    result = rx.receive(frame_id, data, 0.0)
    rx.poll(1.0)
    for name in ECU_RX:
        for sig in NET.spec(name).signals:
            raw, ok = rx.signal(name, sig)
            assert isinstance(raw, int) and isinstance(ok, bool)
    assert result.accepted in (True, False)
