"""SecOC on CLUTCH_REQ: genuine frames verify, forged, tampered and replayed ones do not,
freshness resynchronises after a sender restart, failures are rate-limited, the key hides."""

import copy
import os

import can
import pytest
from cantools.autosar.secoc import compute_authenticator
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.codec import Receiver, Transmitter
from dbc.network import load_network
from dbc.secoc import SecOCError, SecOCKey, SecOCReceiver, SecOCSender, SecOCStatus, auth_input

NET = load_network()
KEY = SecOCKey(bytes(range(16)))
LAY = NET.spec("CLUTCH_REQ").secoc  # the one secured message


def request(tx, force_raw=40000):
    return tx.encode("CLUTCH_REQ", {"ClampForceReq": force_raw}, raw=True)


def pair(start=1_000_000):
    s = SecOCSender(KEY, start=start)
    r = SecOCReceiver(KEY)
    r.sync(LAY.sync_message, s.sync_value(LAY))
    return Transmitter(NET), s, r


def test_genuine_stream_verifies_across_freshness_wraps():
    tx, s, r = pair(start=250)  # the 8 transmitted bits wrap after 6 frames
    for k in range(600):
        assert r.verify(LAY, s.secure(LAY, request(tx)), k * 0.01), k
    assert r.stats.accepted == 600 and r.stats.mac_failures == 0


def cantools_secured_request():
    """CLUTCH_REQ as cantools would have it from an ARXML file: its SecOC properties from the
    DBC's attributes. The one use of cantools' internals (its ARXML loader's classes and the
    ``_secoc`` slot it fills): if a cantools release moves them, this fails loudly, and only
    this cross-check is affected, never the product."""
    from cantools.database.can.formats.arxml.message_specifics import AutosarMessageSpecifics
    from cantools.database.can.formats.arxml.secoc_properties import AutosarSecOCProperties

    msg = copy.deepcopy(NET.cantools_by_id[NET.spec("CLUTCH_REQ").frame_id])
    lay = LAY
    props = AutosarSecOCProperties(
        auth_algorithm_name="AES-CMAC-128", freshness_algorithm_name="counter",
        payload_length=lay.payload_len, data_id=lay.data_id, auth_tx_bit_length=lay.mac_bits,
        freshness_bit_length=lay.freshness_bits, freshness_tx_bit_length=lay.tx_bits)
    specifics = AutosarMessageSpecifics()
    specifics._secoc = props  # what cantools' ARXML loader fills in
    msg.autosar = specifics
    assert msg.autosar.secoc is props  # the public property reads the slot we filled
    return msg


SECURED = cantools_secured_request()


@settings(max_examples=200, deadline=None)
@given(payload=st.binary(min_size=8, max_size=8), freshness=st.integers(0, (1 << 64) - 1))
def test_mac_input_is_the_one_cantools_builds(payload, freshness):
    seen = []
    compute_authenticator(payload, SECURED, lambda _m, data, _f: seen.append(data) or b"",
                          freshness)
    assert auth_input(LAY, payload, freshness) == bytes(seen[0])


def test_layout_keeps_the_authentic_pdu_and_fills_bytes_4_to_7():
    tx, s, _ = pair()
    plain = request(tx)
    sec = s.secure(LAY, plain)
    assert sec[:4] == plain[:4] and len(sec) == 8
    assert sec[4] == s.freshness & 0xFF


def test_every_single_bit_flip_fails():
    tx, s, r = pair()
    good = s.secure(LAY, request(tx))
    for bit in range(64):
        bad = bytearray(good)
        bad[bit // 8] ^= 1 << (bit % 8)
        fresh = SecOCReceiver(KEY)
        fresh.sync(LAY.sync_message, s.sync_value(LAY))
        assert not fresh.verify(LAY, bytes(bad), 0.0), bit
    assert r.verify(LAY, good, 0.0)


def test_wrong_key_fails():
    tx, s, _ = pair()
    other = SecOCReceiver(SecOCKey(bytes(16)))
    other.sync(LAY.sync_message, s.sync_value(LAY))
    assert not other.verify(LAY, s.secure(LAY, request(tx)), 0.0)


def test_replay_fails():
    tx, s, r = pair()
    frames = [s.secure(LAY, request(tx, 0)) for _ in range(3)]
    for k, f in enumerate(frames):
        assert r.verify(LAY, f, k * 0.01)
    for f in frames:
        assert not r.verify(LAY, f, 0.1)
    assert r.stats.replays + r.stats.mac_failures >= 3


def test_freshness_resynchronises_after_a_sender_restart():
    tx, s, r = pair(start=5_000_000)
    for k in range(5):
        assert r.verify(LAY, s.secure(LAY, request(tx)), k * 0.01)
    restarted = SecOCSender(KEY, start=9_000_000)  # later clock, far ahead
    frame = restarted.secure(LAY, request(tx))
    assert not r.verify(LAY, frame, 0.1)  # no hint yet: cannot rebuild the upper bits
    r.sync(LAY.sync_message, restarted.sync_value(LAY))
    assert r.verify(LAY, restarted.secure(LAY, request(tx)), 0.2)
    assert r.stats.resyncs == 1


def test_failures_are_rate_limited():
    tx, s, r = pair()
    junk = bytes(8)
    for k in range(10):
        r.verify(LAY, junk, 0.01 * k)
    assert not r.verify(LAY, s.secure(LAY, request(tx)), 0.2)  # locked out, even a genuine frame
    assert r.stats.locked_out == 1
    assert r.verify(LAY, s.secure(LAY, request(tx)), 1.5)  # lockout over


def test_frames_before_any_freshness_are_unsynchronised_not_failures():
    """A receiver that starts after its sender has no freshness to rebuild from: it rejects
    the frames, but they are no evidence of an attack and must not lock out the genuine
    stream once the first hint arrives."""
    tx = Transmitter(NET)
    s = SecOCSender(KEY, start=7_000_000)
    r = SecOCReceiver(KEY)
    for k in range(25):  # more than max_failures in one window
        assert not r.verify(LAY, s.secure(LAY, request(tx)), 0.001 * k)
    assert r.stats.unsynchronised == 25 and r.stats.mac_failures == 0
    r.sync(LAY.sync_message, s.sync_value(LAY))
    assert r.verify(LAY, s.secure(LAY, request(tx)), 0.03)  # not locked out


def test_key_file_is_private_and_never_shown(tmp_path):
    path = tmp_path / "k"
    key = SecOCKey.generate(path)
    assert os.stat(path).st_mode & 0o077 == 0
    assert path.read_text().strip() not in repr(key) + str(key)
    assert "hidden" in repr(key)
    assert SecOCKey.load(path).cmac(b"x") == key.cmac(b"x")
    path.write_text("nothex")
    with pytest.raises(SecOCError, match="32 hex digits"):
        SecOCKey.load(path)


# -- SecOC as a layer of the codec, chosen by the DBC's attributes ----------------------------

def test_the_dbc_declares_which_messages_are_secured_and_their_sync_message():
    secured = {name: spec.secoc for name, spec in NET.messages.items() if spec.secoc}
    # the request that can open the clutch, the sensor frames the ECU decides on, and the
    # harness's sync (which steps, probes and stops the ECU)
    assert set(secured) == {"CLUTCH_REQ", "EMS_1", "ESC_WHEEL", "HARNESS_SYNC"}
    assert LAY.sync_message == "CLUTCH_FRESHNESS" and LAY.sync_signal == "FreshnessHigh"
    assert (LAY.payload_len, LAY.tx_bits, LAY.mac_bits) == (4, 8, 24)
    for name in ("EMS_1", "ESC_WHEEL", "HARNESS_SYNC"):
        lay = secured[name]
        assert lay.crypto_message == f"{name}_SEC" and lay.sync_message == "PLANT_FRESHNESS"
        assert (lay.payload_len, lay.link_bits, lay.tx_bits, lay.mac_bits) == (8, 4, 4, 32)


def codec_pair():
    """A transmitter and a receiver with SecOC layers, and the frames between them."""
    tx = Transmitter(NET, SecOCSender(KEY, start=3_000_000))
    rx = Receiver(NET, ["CLUTCH_REQ"], SecOCReceiver(KEY))
    return tx, rx


def send(tx, rx, name, values, now_s):
    msg = tx.message(name, values, raw=True)
    return rx.receive(msg.arbitration_id, bytes(msg.data), now_s)


def test_codec_secures_and_verifies_every_secured_frame_after_the_sync_hint():
    tx, rx = codec_pair()
    first = send(tx, rx, "CLUTCH_REQ", {"ClampForceReq": 100}, 0.0)
    assert first.secoc is SecOCStatus.UNSYNCHRONISED and not rx.message_valid("CLUTCH_REQ")
    for name, values in tx.freshness_hints(["CLUTCH_REQ", "CLUTCH_STATUS"]).items():
        assert send(tx, rx, name, values, 0.005).accepted  # the receiver listens to it
    for k in range(1, 300):  # freshness bits wrap
        res = send(tx, rx, "CLUTCH_REQ", {"ClampForceReq": 100 + k}, 0.01 * k)
        assert res.secoc is SecOCStatus.AUTHENTIC, k
        assert rx.signal("CLUTCH_REQ", "ClampForceReq") == (100 + k, True)


def test_a_forged_frame_with_a_valid_crc_leaves_its_message_invalid():
    tx, rx = codec_pair()
    for name, values in tx.freshness_hints(["CLUTCH_REQ"]).items():
        send(tx, rx, name, values, 0.0)
    assert send(tx, rx, "CLUTCH_REQ", {"ClampForceReq": 100}, 0.01).secoc is SecOCStatus.AUTHENTIC
    forger = Transmitter(NET)  # no key: E2E right, MAC bits zero
    forger.counters = dict(tx.counters)  # the next counter the receiver expects
    res = send(forger, rx, "CLUTCH_REQ", {"ClampForceReq": 9999}, 0.02)
    assert res.accepted and res.status.value.startswith("ok")  # E2E passed...
    assert res.secoc is SecOCStatus.MAC_FAILURE  # ...SecOC did not
    assert rx.signal("CLUTCH_REQ", "ClampForceReq") == (9999, False)  # kept, not valid


def test_without_a_sender_key_no_hints_and_no_mac():
    tx = Transmitter(NET)
    assert tx.freshness_hints(["CLUTCH_REQ"]) == {}
    assert tx.encode("CLUTCH_REQ", {"ClampForceReq": 1}, raw=True)[4:] == bytes(4)


# -- freshness is accepted once and in order, whatever state the receiver is in ---------------

def test_genuine_frames_ignored_during_a_lockout_cannot_be_replayed_after_it():
    """The attack: 10 bad MACs lock the receiver out; the genuine requests it ignores
    meanwhile are recorded and replayed right after the lockout."""
    tx, s, r = pair()
    assert r.verify(LAY, s.secure(LAY, request(tx)), 0.0)
    for k in range(10):
        r.verify(LAY, bytes(8), 0.01 + 0.001 * k)
    recorded = [s.secure(LAY, request(tx, 5000)) for _ in range(3)]
    for k, frame in enumerate(recorded):
        assert not r.verify(LAY, frame, 0.1 + 0.01 * k)  # ignored: locked out
    for k, frame in enumerate(recorded):
        assert r.check(LAY, frame, 1.2 + 0.01 * k) is SecOCStatus.REPLAY
    assert r.verify(LAY, s.secure(LAY, request(tx)), 1.3)  # the genuine stream goes on


@settings(max_examples=300, deadline=None)
@given(script=st.lists(st.tuples(st.sampled_from(["genuine", "junk", "replay", "wait"]),
                                 st.integers(0, 50)), min_size=5, max_size=80))
def test_a_freshness_is_accepted_once_and_only_in_increasing_order(script):
    """Whatever the mix of genuine frames, junk (which locks the receiver out), replays and
    pauses: an accepted frame is newer than every genuine frame the receiver was shown
    before it, locked out or not."""
    tx, s, r = pair(start=1 << 40)
    sent: list[tuple[int, bytes]] = []
    shown_max = -1  # the newest genuine freshness shown to the receiver so far
    now = 0.0
    for action, n in script:
        now += 0.001 + (0.5 if action == "wait" else 0.0)
        if action == "genuine":
            frame = s.secure(LAY, request(tx))
            sent.append((s.freshness, frame))
            fresh = s.freshness
        elif action == "junk":
            for k in range(n % 12):  # a burst of bad MACs
                r.verify(LAY, bytes([k]) * 8, now)
            continue
        elif action == "replay" and sent:
            fresh, frame = sent[n % len(sent)]
        else:
            continue
        if r.verify(LAY, frame, now):
            assert fresh > shown_max, "accepted a frame older than one already shown"
        shown_max = max(shown_max, fresh)


# -- a MAC in its own frame (AUTOSAR's cryptographic PDU): EMS_1, ESC_WHEEL, HARNESS_SYNC ----

def sensor_pair():
    tx = Transmitter(NET, SecOCSender(KEY, start=5_000_000))
    rx = Receiver(NET, ["EMS_1", "ESC_WHEEL"], SecOCReceiver(KEY))
    for name, values in tx.freshness_hints(["EMS_1"]).items():
        msg = tx.message(name, values, raw=True)
        rx.receive(msg.arbitration_id, bytes(msg.data), 0.0)
    return tx, rx


def deliver(rx, frames, now_s):
    return [rx.receive(m.arbitration_id, bytes(m.data), now_s) for m in frames]


def test_an_authenticated_sensor_frame_is_used_only_once_its_mac_frame_verifies_it():
    tx, rx = sensor_pair()
    for k in range(1, 40):  # freshness's 4 transmitted bits wrap
        ems, sec = tx.frames("EMS_1", {"AccelPedalPos": k}, raw=True)
        assert sec.arbitration_id == NET.spec("EMS_1_SEC").frame_id and len(sec.data) == 5
        first, second = deliver(rx, [ems, sec], 0.01 * k)
        assert first.pending and not first.accepted  # held for its MAC
        assert second.name == "EMS_1" and second.secoc is SecOCStatus.AUTHENTIC, k
        assert second.accepted and rx.raw("EMS_1")["AccelPedalPos"] == k


def test_a_forged_sensor_frame_slipped_before_the_genuine_mac_is_never_used():
    """The attack: copy EMS_1, raise the pedal, recompute the public CRC with the next
    counter. Its MAC cannot be made, and the genuine MAC no longer fits."""
    tx, rx = sensor_pair()
    for k in range(1, 5):
        deliver(rx, tx.frames("EMS_1", {"AccelPedalPos": 10}, raw=True), 0.01 * k)
    assert rx.signal("EMS_1", "AccelPedalPos") == (10, True)
    ems, sec = tx.frames("EMS_1", {"AccelPedalPos": 10}, raw=True)
    forger = Transmitter(NET)
    forger.counters = {"EMS_1": tx.counters["EMS_1"] - 1}  # the same counter as the genuine
    forged = forger.message("EMS_1", {"AccelPedalPos": 200}, raw=True)
    results = deliver(rx, [ems, forged, sec], 0.05)
    assert results[-1].secoc is SecOCStatus.MAC_FAILURE
    raw, valid = rx.signal("EMS_1", "AccelPedalPos")
    assert raw != 200 and not valid  # the forged pedal never reached the ECU; input invalid


def test_a_lost_sensor_frame_is_a_loss_not_a_forgery():
    tx, rx = sensor_pair()
    for k in range(1, 30):
        ems, sec = tx.frames("EMS_1", {}, raw=True)
        frames = [sec] if k % 3 == 0 else [ems, sec]  # every third authentic PDU lost
        res = deliver(rx, frames, 0.01 * k)[-1]
        assert res.secoc in (SecOCStatus.AUTHENTIC, SecOCStatus.UNPAIRED)
    assert rx.secoc.stats.mac_failures == 0 and rx.secoc.stats.unpaired == 9


def test_a_lockout_of_one_message_leaves_the_others_verified():
    tx, rx = sensor_pair()
    sec_id = NET.spec("ESC_WHEEL_SEC").frame_id
    for k in range(12):  # ESC_WHEEL's MAC frames forged (with the right link): it locks out
        genuine = tx.frames("ESC_WHEEL", {}, raw=True)[0]
        link = tx.counters["ESC_WHEEL"]
        bad = can.Message(arbitration_id=sec_id, data=bytes([link << 4 | k % 16]) + bytes(4),
                          is_extended_id=False)
        deliver(rx, [genuine, bad], 0.001 * k)
    res = deliver(rx, tx.frames("EMS_1", {}, raw=True), 0.02)[-1]
    assert res.secoc is SecOCStatus.AUTHENTIC  # EMS_1 still verifies
    res = deliver(rx, tx.frames("ESC_WHEEL", {}, raw=True), 0.02)[-1]
    assert res.secoc is SecOCStatus.LOCKED_OUT


def test_a_first_frame_from_the_block_after_the_hint_verifies():
    """The hint carries the next frame's upper freshness bits (the block the sender starts);
    one sender secures several messages, so by a message's first frame the others may have
    used the whole block (it used to fail until the next hint, locking the message out at
    start-up in ~1 run in 13)."""
    lay = NET.spec("EMS_1").secoc
    s = SecOCSender(KEY, start=16 * 1000 + 5)
    r = SecOCReceiver(KEY)
    hint = s.sync_value(lay)
    r.sync(lay.sync_message, hint)
    tx = Transmitter(NET)
    for _ in range(16):  # ESC_WHEEL and the harness: the block the hint announced
        s.authenticate(lay, tx.encode("ESC_WHEEL", {}, raw=True), 0)
    frame = tx.encode("EMS_1", {}, raw=True)
    crypto = s.authenticate(lay, frame, tx.counters["EMS_1"])
    assert s.freshness >> lay.tx_bits == hint + 1  # the block after the hint
    assert r.check_crypto(lay, frame, crypto, tx.counters["EMS_1"], 0.0) is \
        SecOCStatus.AUTHENTIC


def test_a_restarted_sender_is_adopted_even_while_locked_out():
    """The receiver is locked out (its restarted sender's first frames failed before the
    new hint got through); the hint is adopted during the lockout and counted as a resync,
    and after the lockout the new stream verifies from its own freshness."""
    tx, s, r = pair(start=5_000_000)
    assert r.verify(LAY, s.secure(LAY, request(tx)), 0.0)
    restarted = SecOCSender(KEY, start=9_000_000)
    for k in range(10):
        r.verify(LAY, restarted.secure(LAY, request(tx)), 0.01 + 0.001 * k)  # no hint yet
    r.sync(LAY.sync_message, restarted.sync_value(LAY))
    assert r.check(LAY, restarted.secure(LAY, request(tx)), 0.1) is SecOCStatus.LOCKED_OUT
    assert r.stats.resyncs == 1
    assert r.verify(LAY, restarted.secure(LAY, request(tx)), 1.2)
