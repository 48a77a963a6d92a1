"""SecOC at its edges, each layout built inside the test from the values the DBC declares:
the MAC is the leading bits of AES-CMAC (AUTOSAR's truncation), freshness counts by one,
hints are the next frame's upper bits, malformed frames are failures that count toward the
lockout, every counter counts by one, and the lockout and failure windows end when stated."""

import time

import pytest
from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

from dbc.secoc import (
    SecOCConfig,
    SecOCError,
    SecOCKey,
    SecOCReceiver,
    SecOCSender,
    SecOCStatus,
    auth_input,
)

RAW_KEY = bytes(range(16))


def in_payload():
    """CLUTCH_REQ's layout (the DBC's SecOC* attributes): MAC in the frame's tail."""
    return SecOCConfig(data_id=0x2100, payload_len=4, freshness_bits=64, tx_bits=8,
                       mac_bits=24, sync_message="CLUTCH_FRESHNESS", sync_signal="FreshnessHigh",
                       sync_bits=48)


def crypto_pdu():
    """EMS_1's layout: MAC in the separate EMS_1_SEC frame, linked by the E2E counter."""
    return SecOCConfig(data_id=0x2110, payload_len=8, freshness_bits=64, tx_bits=4,
                       mac_bits=32, sync_message="PLANT_FRESHNESS",
                       sync_signal="PlantFreshnessHigh", sync_bits=48,
                       crypto_message="EMS_1_SEC", link_bits=4)


def reference_mac(layout, payload, freshness):
    """The leading ``mac_bits`` of AES-128-CMAC over (data ID, payload, freshness), computed
    here with the cryptography package directly, independent of ``SecOCKey``."""
    c = CMAC(algorithms.AES(RAW_KEY))
    c.update(layout.data_id.to_bytes(2, "big") + payload[:layout.payload_len]
             + freshness.to_bytes(layout.freshness_bits // 8, "big"))
    return int.from_bytes(c.finalize(), "big") >> (128 - layout.mac_bits)


def test_the_mac_input_is_data_id_payload_and_full_freshness():
    lay = in_payload()
    assert auth_input(lay, b"\x01\x02\x03\x04", 0x0102030405060708) == \
        b"\x21\x00\x01\x02\x03\x04\x01\x02\x03\x04\x05\x06\x07\x08"


def test_an_in_payload_mac_is_the_truncated_cmac_and_the_freshness_counts_by_one():
    lay, payload = in_payload(), b"\xaa\xbb\xcc\xdd"
    s = SecOCSender(SecOCKey(RAW_KEY), start=0x1FE)
    for fresh in (0x1FF, 0x200, 0x201):  # across a block of the 8 transmitted bits
        frame = s.secure(lay, payload + bytes(4))
        assert s.freshness == fresh
        assert frame[:4] == payload and frame[4] == fresh & 0xFF
        assert int.from_bytes(frame[5:], "big") == reference_mac(lay, payload, fresh)


def test_a_crypto_pdu_carries_the_link_the_freshness_and_the_truncated_cmac():
    lay, payload = crypto_pdu(), bytes(range(8))
    s = SecOCSender(SecOCKey(RAW_KEY), start=0x2E)
    pdu = s.authenticate(lay, payload, link=0x13)  # the link keeps its 4 bits only
    assert len(pdu) == 5 and s.freshness == 0x2F
    tail = int.from_bytes(pdu, "big")
    assert tail >> 36 == 0x3 and (tail >> 32) & 0xF == 0xF
    assert tail & 0xFFFFFFFF == reference_mac(lay, payload, 0x2F)


@pytest.mark.parametrize("start", [0x0FE, 0x0FF, 0x100, (1 << 56) + 5])
def test_the_hint_is_the_upper_bits_of_the_next_frames_freshness(start):
    lay = in_payload()
    s = SecOCSender(SecOCKey(RAW_KEY), start=start)
    hint = s.sync_value(lay)
    s.secure(lay, bytes(8))
    assert hint == (s.freshness >> lay.tx_bits) & ((1 << lay.sync_bits) - 1)
    assert 0 <= hint < 1 << lay.sync_bits
    assert s.freshness & ((1 << lay.tx_bits) - 1) == 0  # the first frame of a new block


def test_a_sender_without_a_start_counts_from_the_microsecond_clock():
    """So a restarted sender is ahead of every freshness it used before."""
    before = time.time_ns() // 1000
    s = SecOCSender(SecOCKey(RAW_KEY))
    assert before <= s.freshness <= time.time_ns() // 1000


def synced(layout, start=5000):
    s, r = SecOCSender(SecOCKey(RAW_KEY), start=start), SecOCReceiver(SecOCKey(RAW_KEY))
    r.sync(layout.sync_message, s.sync_value(layout))
    return s, r


@pytest.mark.parametrize("length", [0, 7, 9])
def test_a_malformed_frame_is_a_mac_failure_that_counts_toward_the_lockout(length):
    lay = in_payload()
    s, r = synced(lay)
    for k in range(9):
        assert r.check(lay, bytes(length), 0.01 * k) is SecOCStatus.MAC_FAILURE
        assert r.stats.mac_failures == k + 1
    assert r.check(lay, bytes(length), 0.09) is SecOCStatus.MAC_FAILURE  # the tenth locks
    assert r.check(lay, bytes(length), 0.10) is SecOCStatus.LOCKED_OUT
    assert r.check(lay, s.secure(lay, bytes(8)), 0.11) is SecOCStatus.LOCKED_OUT
    assert r.stats.locked_out == 2 and r.stats.mac_failures == 10


@pytest.mark.parametrize("length", [0, 4, 6])
def test_a_malformed_crypto_pdu_is_a_mac_failure(length):
    lay = crypto_pdu()
    _, r = synced(lay)
    for k in range(3):
        assert r.check_crypto(lay, bytes(8), bytes(length), 0, 0.01 * k) is \
            SecOCStatus.MAC_FAILURE
    assert r.stats.mac_failures == 3 and r.stats.unpaired == 0


def test_a_crypto_pdu_without_its_authentic_pdu_is_unpaired():
    lay = crypto_pdu()
    s, r = synced(lay)
    payload = bytes(range(8))
    pdu = s.authenticate(lay, payload, link=6)
    assert r.check_crypto(lay, None, pdu, 6, 0.0) is SecOCStatus.UNPAIRED  # authentic lost
    assert r.check_crypto(lay, payload, pdu, 7, 0.0) is SecOCStatus.UNPAIRED  # another's
    assert r.stats.unpaired == 2 and r.stats.mac_failures == 0
    pdu = s.authenticate(lay, payload, link=8)
    assert r.check_crypto(lay, payload, pdu, 8, 0.01) is SecOCStatus.AUTHENTIC


def test_each_counter_counts_by_one():
    lay = in_payload()
    s, r = synced(lay)
    first = s.secure(lay, bytes(8))
    assert r.check(lay, first, 0.0) is SecOCStatus.AUTHENTIC
    assert r.check(lay, first, 0.01) is SecOCStatus.REPLAY
    assert r.check(lay, first, 0.02) is SecOCStatus.REPLAY
    assert (r.stats.accepted, r.stats.replays, r.stats.mac_failures) == (1, 2, 2)
    restarted = SecOCSender(SecOCKey(RAW_KEY), start=9_000_000)  # far ahead: a resync
    for k in range(2):
        r.sync(lay.sync_message, restarted.sync_value(lay))
        assert r.check(lay, restarted.secure(lay, bytes(8)), 0.03 + k) is SecOCStatus.AUTHENTIC
    assert r.stats.resyncs == 1


def test_failures_older_than_the_window_no_longer_count():
    """Ten failures lock a message out only within one window (1 s): nine, then one just
    after the first has left the window, do not."""
    lay = in_payload()
    s, r = synced(lay)
    for k in range(9):
        r.check(lay, bytes(8), 0.1 * k)  # 0.0 .. 0.8 s
    r.check(lay, bytes(8), 1.0)  # the first failure is exactly 1 s old: out of the window
    assert r.check(lay, s.secure(lay, bytes(8)), 1.01) is SecOCStatus.AUTHENTIC


def test_failures_spread_wider_than_the_default_window_never_lock_out():
    lay = in_payload()
    s, r = synced(lay)
    for k in range(30):
        r.check(lay, bytes(8), 0.15 * k)  # 6.7 failures per second
    assert r.check(lay, s.secure(lay, bytes(8)), 4.6) is SecOCStatus.AUTHENTIC
    assert r.stats.locked_out == 0


def test_the_lockout_ends_exactly_lockout_s_after_it_began():
    lay = in_payload()
    s, r = synced(lay)
    for _ in range(10):
        r.check(lay, bytes(8), 2.0)
    assert r.check(lay, s.secure(lay, bytes(8)), 2.999) is SecOCStatus.LOCKED_OUT
    assert r.check(lay, s.secure(lay, bytes(8)), 3.0) is SecOCStatus.AUTHENTIC


def test_a_freshness_equal_to_the_last_accepted_is_a_replay_even_via_the_hint():
    lay = in_payload()
    s, r = synced(lay, start=0x3FF)
    frame = s.secure(lay, bytes(8))  # freshness 0x400: the first of a block
    assert r.check(lay, frame, 0.0) is SecOCStatus.AUTHENTIC
    r.sync(lay.sync_message, 0x4)
    assert r.check(lay, frame, 0.01) is SecOCStatus.REPLAY


def test_the_key_must_be_16_bytes_and_says_so():
    with pytest.raises(SecOCError) as err:
        SecOCKey(bytes(15))
    assert str(err.value) == "SecOC key: expected 16 bytes (AES-128)"
    key = SecOCKey(RAW_KEY)
    assert repr(key) == "SecOCKey(<hidden>)"
    assert key.cmac(b"abc") == _cmac(b"abc")


def _cmac(data):
    c = CMAC(algorithms.AES(RAW_KEY))
    c.update(data)
    return c.finalize()


def test_key_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "none"
    with pytest.raises(SecOCError, match=f"SecOC key file {missing}: No such file"):
        SecOCKey.load(missing)
    path = tmp_path / "k"
    SecOCKey.generate(path)
    with pytest.raises(SecOCError, match=f"SecOC key file {path}: exists; expected a new"):
        SecOCKey.generate(path)


@pytest.mark.parametrize("recorded_n", [1, 2, 3, 4])
@pytest.mark.parametrize("layout", [in_payload, crypto_pdu], ids=["in-payload", "crypto-pdu"])
def test_a_restarted_receiver_never_accepts_a_frame_sent_before_the_hint_it_syncs_on(
        layout, recorded_n):
    """A receiver reset loses its freshness; the frames an attacker recorded before the first
    hint the new receiver hears are rejected, the genuine ones after it verify."""
    lay, payload = layout(), bytes(range(8))
    s = SecOCSender(SecOCKey(RAW_KEY), start=0x5000)

    def send():
        return (s.secure(lay, payload) if lay.crypto_message is None
                else s.authenticate(lay, payload, link=0))

    def check(r, frame, t):
        return (r.check(lay, frame, t) if lay.crypto_message is None
                else r.check_crypto(lay, payload, frame, 0, t))

    hint = s.sync_value(lay)
    recorded = [send() for _ in range(recorded_n)]  # in the block the hint announced
    restarted = SecOCReceiver(SecOCKey(RAW_KEY))
    restarted.sync(lay.sync_message, s.sync_value(lay))  # the next hint: a new block
    assert s.sync_value(lay) == restarted.hints[lay.sync_message] > hint  # idempotent
    for k, frame in enumerate(recorded):
        assert check(restarted, frame, 0.01 * k) is SecOCStatus.MAC_FAILURE
    assert check(restarted, send(), 0.05) is SecOCStatus.AUTHENTIC


def test_bad_macs_during_a_lockout_neither_count_nor_extend_it():
    lay = in_payload()
    s, r = synced(lay)
    for _ in range(10):
        r.check(lay, bytes(8), 2.0)
    forged = bytearray(s.secure(lay, bytes(8)))
    forged[7] ^= 1
    for k in range(20):
        assert r.check(lay, bytes(forged), 2.1 + 0.01 * k) is SecOCStatus.LOCKED_OUT
    assert r.stats.mac_failures == 10 and r.stats.locked_out == 20
    assert r.check(lay, s.secure(lay, bytes(8)), 3.0) is SecOCStatus.AUTHENTIC


def test_every_adopted_restart_counts_as_a_resync():
    lay = in_payload()
    s, r = synced(lay)
    assert r.check(lay, s.secure(lay, bytes(8)), 0.0) is SecOCStatus.AUTHENTIC
    for n, start in enumerate((9_000_000, 20_000_000, 31_000_000), start=1):
        restarted = SecOCSender(SecOCKey(RAW_KEY), start=start)
        r.sync(lay.sync_message, restarted.sync_value(lay))
        assert r.check(lay, restarted.secure(lay, bytes(8)), float(n)) is SecOCStatus.AUTHENTIC
        assert r.stats.resyncs == n


def test_the_receiver_follows_its_sender_across_blocks_without_hints():
    """Hints stale by several blocks (none sent since), and 255 frames lost: the next frame,
    whose transmitted bits equal the last accepted one's, is the next block's and verifies."""
    lay = in_payload()
    s, r = synced(lay, start=0x10000)
    for k in range(3 * 256):  # three blocks of genuine frames, no hint
        assert r.check(lay, s.secure(lay, bytes(8)), 0.01 * k) is SecOCStatus.AUTHENTIC
    last = s.freshness
    for _ in range(255):
        s.secure(lay, bytes(8))  # lost
    frame = s.secure(lay, bytes(8))
    assert s.freshness & 0xFF == last & 0xFF
    assert r.check(lay, frame, 8.0) is SecOCStatus.AUTHENTIC
