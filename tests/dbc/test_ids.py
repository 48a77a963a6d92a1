"""Keyless intrusion detection: a second source on a periodic ID shows in its rate or its
counters; losses, late reads and a restarted sender do not."""

from dbc.codec import Receiver, Transmitter
from dbc.ids import IntrusionDetector
from dbc.network import load_network

NET = load_network()
EMS = NET.spec("EMS_1")


def setup():
    ids = IntrusionDetector([EMS], 0.010)
    return Transmitter(NET), Receiver(NET, ["EMS_1"], ids=ids), ids


def period(tx, rx, ids, k, extra=(), send=True):
    if send:
        msg = tx.message("EMS_1", {"AccelPedalPos": 10}, raw=True)
        rx.receive(msg.arbitration_id, bytes(msg.data), 0.01 * k)
    for data in extra:
        rx.receive(EMS.frame_id, data, 0.01 * k)
    ids.end_period()


def test_a_genuine_stream_with_losses_and_late_reads_raises_nothing():
    tx, rx, ids = setup()
    for k in range(200):
        lost = k % 17 == 5
        if lost:
            tx.encode("EMS_1", {}, raw=True)  # sent, never received
        elif k % 40 == 20:  # a late read: three frames queued, read in one period
            for _ in range(3):
                msg = tx.message("EMS_1", {}, raw=True)
                rx.receive(msg.arbitration_id, bytes(msg.data), 0.01 * k)
            ids.end_period()
            continue
        period(tx, rx, ids, k, send=not lost)
    assert ids.stats.events == 0 and rx.message_valid("EMS_1")


def test_frames_injected_on_top_of_the_genuine_ones_are_a_rate_event():
    tx, rx, ids = setup()
    forger = Transmitter(NET)
    for k in range(30):
        forged = [forger.encode("EMS_1", {"AccelPedalPos": 200}, raw=True) for _ in range(2)]
        period(tx, rx, ids, k, extra=forged if k >= 10 else ())
    assert ids.stats.rate >= 1 and not rx.message_valid("EMS_1")


def test_counters_interleaving_with_the_genuine_sequence_are_a_sequence_event():
    """The attack: after each genuine frame, copies with counter + 1 and + 2."""
    tx, rx, ids = setup()
    for k in range(8):
        period(tx, rx, ids, k)
    assert rx.message_valid("EMS_1")
    forger = Transmitter(NET)
    forger.counters = {"EMS_1": tx.counters["EMS_1"]}
    forged = [forger.encode("EMS_1", {"AccelPedalPos": 200}, raw=True)]
    period(tx, rx, ids, 8, extra=forged)  # counter + 1 after the genuine frame
    period(tx, rx, ids, 9)  # the next genuine frame: the same counter again
    assert ids.stats.sequence >= 1 and not rx.message_valid("EMS_1")


def test_the_input_is_suspect_for_the_hold_then_valid_again():
    tx, rx, ids = setup()
    for k in range(5):
        period(tx, rx, ids, k)
    dup = tx.encode("EMS_1", {}, raw=True)
    period(tx, rx, ids, 5, extra=[dup], send=False)
    period(tx, rx, ids, 6, extra=[dup], send=False)  # the same counter twice: a repeat
    assert not rx.message_valid("EMS_1")
    for k in range(7, 7 + ids.hold_periods):
        period(tx, rx, ids, k)
    assert rx.message_valid("EMS_1")


def test_a_sender_back_after_a_silence_may_start_anywhere():
    tx, rx, ids = setup()
    for k in range(5):
        period(tx, rx, ids, k)
    for k in range(5, 20):
        period(tx, rx, ids, k, send=False)  # 150 ms silent: the sender restarted
    tx.counters["EMS_1"] = 9  # backwards from where it stopped
    for k in range(20, 25):
        period(tx, rx, ids, k)
    assert ids.stats.events == 0
