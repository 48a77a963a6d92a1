"""The XCP slave, packet by packet (ASAM MCD-1 XCP 1.x on CAN): what a master sends, what it
must get back, and that no packet, however malformed, raises or unlocks anything."""

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.network import load_network
from ecu.core import EcuOutputs
from ecu.io import outputs_to_raw
from ecu.state import initial_state
from ecu.xcp import ERR, RESOURCE_CAL_PAG, RESOURCE_DAQ, XcpSlave, unlock_key
from ecu.xcp_memory import CHARACTERISTIC_BASE, GEAR_BASE, XcpMemory
from hil.params import build_calibration

CAL = build_calibration({})
SECRET = b"s" * 16
SEED = bytes(range(1, 7))


def slave(**kw) -> XcpSlave:
    return XcpSlave(XcpMemory(CAL, load_network()), SECRET, random_bytes=lambda n: SEED[:n],
                    **kw)


def connected(unlock: int = 0) -> XcpSlave:
    s = slave()
    assert s.command(bytes([0xFF, 0]))[0][0] == 0xFF
    for resource in (RESOURCE_CAL_PAG, RESOURCE_DAQ):
        if unlock & resource:
            s.command(bytes([0xF8, 0, resource]))
            key = unlock_key(SECRET, SEED, resource)
            assert s.command(bytes([0xF7, len(key)]) + key)[0][0] == 0xFF
    return s


def err(name: str) -> list[bytes]:
    return [bytes([0xFE, ERR[name]])]


def address_of(mem: XcpMemory, name: str) -> int:
    return next(c.address for c in mem.chars if c.name == name)


def test_connect_states_intel_order_byte_granularity_and_8_byte_packets():
    s = slave()
    assert s.command(bytes([0xF5, 4])) == []  # disconnected: only CONNECT is answered
    (res,) = s.command(bytes([0xFF, 0]))
    assert res[0] == 0xFF and res[1] == RESOURCE_CAL_PAG | RESOURCE_DAQ
    assert res[2] & 0x01 == 0  # Intel byte order
    assert res[3] == 8 and struct.unpack_from("<H", res, 4)[0] == 8  # MAX_CTO, MAX_DTO
    assert s.command(bytes([0xFD]))[0][2] == RESOURCE_CAL_PAG | RESOURCE_DAQ  # both locked


def test_synch_and_unknown_commands_answer_the_errors_a_master_expects():
    s = connected()
    assert s.command(bytes([0xFC])) == err("CMD_SYNCH")
    for pid in (0xF3, 0xF1, 0xEF, 0xC0, 0x10):
        assert s.command(bytes([pid, 0, 0, 0])) == err("CMD_UNKNOWN")
    assert s.command(bytes([0xF4])) == err("CMD_SYNTAX")  # SHORT_UPLOAD without its fields


def test_get_id_sets_the_mta_to_the_identification_for_upload():
    s = connected()
    (res,) = s.command(bytes([0xFA, 1]))
    n = struct.unpack_from("<I", res, 4)[0]
    packets = s.command(bytes([0xF5, n]))  # slave block mode: 7 bytes per response
    assert len(packets) == -(-n // 7) and all(p[0] == 0xFF for p in packets)
    assert b"".join(p[1:] for p in packets) == s.ident


def test_calibration_stays_locked_without_the_key_and_a_wrong_key_locks_out():
    s = connected()
    mem = s.memory
    s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", address_of(mem, "gain_tip_in")))
    assert s.command(bytes([0xF0, 4]) + struct.pack("<i", 200)) == err("ACCESS_LOCKED")
    assert s.command(bytes([0xF7, 6]) + bytes(6)) == err("SEQUENCE")  # UNLOCK before a seed
    s.command(bytes([0xF8, 0, RESOURCE_CAL_PAG]))
    assert s.command(bytes([0xF7, 6]) + bytes(6)) == err("ACCESS_LOCKED")
    assert not s.connected and s.unlock_failures == 1  # a wrong key disconnects
    s.command(bytes([0xFF, 0]))
    assert s.command(bytes([0xF8, 0, RESOURCE_CAL_PAG])) == err("ACCESS_LOCKED")  # rate limit
    for _ in range(s.lockout_events):
        s.event(0, 0)
    assert s.command(bytes([0xF8, 0, RESOURCE_CAL_PAG]))[0][:2] == bytes([0xFF, 6])
    assert mem.pending is None


def test_a_download_is_range_checked_and_staged_until_the_node_takes_it():
    s = connected(RESOURCE_CAL_PAG)
    mem = s.memory
    gain = address_of(mem, "gain_tip_in")
    s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", gain))
    assert s.command(bytes([0xF0, 4]) + struct.pack("<i", 200)) == [bytes([0xFF])]
    assert mem.cal.gain_tip_in == CAL.gain_tip_in  # not yet: between two steps
    assert s.command(bytes([0xF4, 4, 0, 0]) + struct.pack("<I", gain))[0][1:] == \
        struct.pack("<i", 200)  # reads what will apply
    assert mem.take_pending().gain_tip_in == 200 and mem.take_pending() is None
    s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", gain))
    assert s.command(bytes([0xF0, 4]) + struct.pack("<i", -5)) == err("OUT_OF_RANGE")
    assert mem.pending is None and mem.cal.gain_tip_in == 200


def test_what_sizes_the_histories_cannot_change_and_partial_values_are_refused():
    s = connected(RESOURCE_CAL_PAG)
    mem = s.memory
    for name in ("accel_window_steps", "task_period_us", "gear1_gear"):
        s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", address_of(mem, name)))
        assert s.command(bytes([0xF0, 4]) + struct.pack("<i", 3)) == err("WRITE_PROTECTED")
    s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", CHARACTERISTIC_BASE + 1))
    assert s.command(bytes([0xF0, 2, 1, 2])) == err("OUT_OF_RANGE")
    s.command(bytes([0xF6, 0, 0, 0]) + struct.pack("<I", GEAR_BASE + 0x1000))
    assert s.command(bytes([0xF0, 4, 0, 0, 0, 0])) == err("ACCESS_DENIED")


def test_measurements_read_back_the_steps_raw_values_in_the_dbcs_types():
    s = connected()
    mem = s.memory
    out = EcuOutputs(12345, 1, 2, 0, 0, 0, 0, 0, 0, 155, 4000, -250, 1500, -3, 0)
    mem.update(outputs_to_raw(out), initial_state(CAL)._replace(integ=-70000))
    by = {m.name: m for m in mem.meas}
    for name, fmt, want in (("ClampForceReq", "<H", 12345), ("AccelDesired", "<h", -250),
                            ("SlipSpeed", "<h", -3), ("EcuMode", "<B", 2),
                            ("state_integ", "<i", -70000)):
        m = by[name]
        data = s.command(bytes([0xF4, m.size, 0, 0]) + struct.pack("<I", m.address))[0][1:]
        assert struct.unpack(fmt, data)[0] == want, name


def _daq(s: XcpSlave, entries: list[list[tuple[int, int]]], mode: int = 0) -> None:
    assert s.command(bytes([0xD6])) == [bytes([0xFF])]
    assert s.command(bytes([0xD5, 0]) + struct.pack("<H", 1)) == [bytes([0xFF])]
    assert s.command(bytes([0xD4, 0, 0, 0, len(entries)])) == [bytes([0xFF])]
    for i, odt in enumerate(entries):
        assert s.command(bytes([0xD3, 0, 0, 0, i, len(odt)])) == [bytes([0xFF])]
    for i, odt in enumerate(entries):
        s.command(bytes([0xE2, 0, 0, 0, i, 0]))
        for address, size in odt:
            assert s.command(bytes([0xE1, 0xFF, size, 0]) + struct.pack("<I", address)) == \
                [bytes([0xFF])]
    assert s.command(bytes([0xE0, mode, 0, 0, 0, 0, 1, 0])) == [bytes([0xFF])]


def test_a_daq_list_samples_once_per_event_with_the_simulation_timestamp():
    s = connected(RESOURCE_DAQ)
    by = {m.name: m for m in s.memory.meas}
    req, mode = by["ClampForceReq"], by["EcuMode"]
    _daq(s, [[(mode.address, 1), (req.address, 2)], [(by["state_integ"].address, 4)]],
         mode=0x10)
    assert s.command(bytes([0xDE, 2, 0, 0]))[0] == bytes([0xFF, 0])  # select: first PID 0
    assert s.event(0, 10_000) == []  # selected, not running yet
    assert s.command(bytes([0xDD, 1])) == [bytes([0xFF])]
    s.memory.update(outputs_to_raw(EcuOutputs(777, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)),
                    initial_state(CAL)._replace(integ=42))
    odt0, odt1 = s.event(0, 20_000)
    assert odt0 == bytes([0]) + struct.pack("<I", 20_000) + bytes([5]) + struct.pack("<H", 777)
    assert odt1 == bytes([1]) + struct.pack("<i", 42)
    assert s.event(1, 30_000) == []  # another event channel: nothing
    assert s.command(bytes([0xFD]))[0][1] & 0x40  # DAQ running
    s.command(bytes([0xDD, 0]))
    assert s.event(0, 40_000) == []


def test_daq_refuses_what_does_not_fit_a_packet_and_unmapped_addresses():
    s = connected(RESOURCE_DAQ)
    s.command(bytes([0xD5, 0]) + struct.pack("<H", 1))
    s.command(bytes([0xD4, 0, 0, 0, 1]))
    s.command(bytes([0xD3, 0, 0, 0, 0, 3]))
    s.command(bytes([0xE2, 0, 0, 0, 0, 0]))
    base = s.memory.meas[0].address
    assert s.command(bytes([0xE1, 0xFF, 4, 0]) + struct.pack("<I", 0x5000_0000)) == \
        err("ACCESS_DENIED")
    assert s.command(bytes([0xE1, 0xFF, 3, 0]) + struct.pack("<I", base)) == err("OUT_OF_RANGE")
    assert s.command(bytes([0xE1, 0xFF, 4, 0]) + struct.pack("<I", base)) == [bytes([0xFF])]
    assert s.command(bytes([0xDE, 1, 0, 0])) == err("DAQ_CONFIG")  # entries left unset
    assert s.command(bytes([0xE1, 0xFF, 2, 0]) + struct.pack("<I", base + 4)) == [bytes([0xFF])]
    # 4 + 2 + 4 bytes cannot fit the packet's 7
    assert s.command(bytes([0xE1, 0xFF, 4, 0]) + struct.pack("<I", base + 8)) == \
        err("DAQ_CONFIG")
    s.command(bytes([0xE2, 0, 0, 0, 0, 2]))
    assert s.command(bytes([0xE1, 0xFF, 1, 0]) + struct.pack("<I", base + 8)) == [bytes([0xFF])]
    s.command(bytes([0xE0, 0x10, 0, 0, 0, 0, 1, 0]))  # with timestamps: 7 bytes leave no room
    assert s.command(bytes([0xDE, 1, 0, 0])) == err("DAQ_CONFIG")
    s.command(bytes([0xE0, 0x00, 0, 0, 0, 0, 1, 0]))  # without: they fit
    assert s.command(bytes([0xDE, 1, 0, 0]))[0][0] == 0xFF


def test_daq_stays_locked_without_the_key():
    s = connected(RESOURCE_CAL_PAG)
    assert s.command(bytes([0xD5, 0]) + struct.pack("<H", 1)) == err("ACCESS_LOCKED")


@settings(max_examples=600, deadline=None)
@given(st.lists(st.binary(min_size=0, max_size=8), min_size=1, max_size=40))
def test_no_packet_sequence_raises_answers_more_than_a_packet_or_unlocks(packets):
    s = connected()
    for p in packets:
        for res in s.command(p):
            assert 1 <= len(res) <= 8 and res[0] in (0xFF, 0xFE)
        assert len(s.command(p)) <= 37  # an UPLOAD of 255 bytes at most
        s.event(0, 0)
        assert s.protected == RESOURCE_CAL_PAG | RESOURCE_DAQ  # never unlocked by chance
    assert s.memory.pending is None  # nothing written: calibration stayed locked


@pytest.mark.parametrize("pid", range(256))
def test_every_command_code_alone_is_answered_or_refused_cleanly(pid):
    s = connected(RESOURCE_CAL_PAG | RESOURCE_DAQ)
    for res in s.command(bytes([pid])):
        assert 1 <= len(res) <= 8
