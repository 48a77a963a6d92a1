"""The precompiled packers give exactly cantools' bytes and values, for every frame."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.network import load_network
from dbc.packing import CantoolsPacker, IntelPacker, packer_for

NET = load_network()
MESSAGES = sorted(NET.db.messages, key=lambda m: m.frame_id)


def raw_values(msg):
    return st.fixed_dictionaries({
        s.name: st.integers(-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.is_signed
        else st.integers(0, (1 << s.length) - 1) for s in msg.signals})


def test_every_frame_of_the_dbc_gets_the_fast_packer():
    assert all(isinstance(packer_for(m), IntelPacker) for m in MESSAGES)


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: m.name)
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_pack_is_cantools_encode(msg, data):
    raw = data.draw(raw_values(msg))
    expected = msg.encode(raw, scaling=False, strict=False)
    assert IntelPacker(msg).pack(raw) == expected == CantoolsPacker(msg).pack(raw)


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: m.name)
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_unpack_is_cantools_decode(msg, data):
    payload = data.draw(st.binary(min_size=msg.length, max_size=msg.length))
    expected = msg.decode(payload, scaling=False, decode_choices=False)
    assert IntelPacker(msg).unpack(payload) == expected == CantoolsPacker(msg).unpack(payload)


def test_missing_signals_pack_as_zero():
    msg = NET.cantools_by_id[NET.spec("EMS_1").frame_id]
    assert IntelPacker(msg).pack({}) == bytes(msg.length)
