"""E2E Profile 1: the CRC against published vectors and an independent implementation, and the
receive checker against constructed frame sequences (time passed in, no sleeping)."""

import e2e.p01 as reference_p01
import pytest
from crccheck.crc import Crc8SaeJ1850
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from dbc.e2e import E2EChecker, E2EConfig, E2EStatus, crc8_p01, protect


class Crc8P01Reference(Crc8SaeJ1850):
    """CRC-8 SAE J1850 as E2E Profile 1 chains it (start 0x00, no final XOR), in crccheck:
    the slow, independent reference the tests compare :func:`crc8_p01` with."""

    _initvalue = 0x00
    _xor_output = 0x00


# AUTOSAR SWS CRC Library, Crc_CalculateCRC8 (SAE J1850) check values.
AUTOSAR_CRC8_VECTORS = [
    (bytes.fromhex("00000000"), 0x59),
    (bytes.fromhex("F20183"), 0x37),
    (bytes.fromhex("0FAA0055"), 0x79),
    (bytes.fromhex("00FF5511"), 0xB8),
    (bytes.fromhex("332255AABBCCDDEEFF"), 0xCB),
    (bytes.fromhex("926B55"), 0x8C),
    (bytes.fromhex("FFFFFFFF"), 0x74),
]

CFG = E2EConfig(data_id=0x1110, length=8, cycle_s=0.01, timeout_cycles=3, max_delta_counter=2)


def frame(counter: int, payload: bytes = b"\x11\x22\x33\x44\x55\x66", data_id: int = 0x1110):
    data = bytearray(b"\x00\x00" + payload)
    protect(data, data_id, counter)
    return bytes(data)


def test_crc_engine_matches_autosar_published_vectors():
    for data, crc in AUTOSAR_CRC8_VECTORS:
        assert Crc8SaeJ1850.calc(data) == crc


@seed(20261214)
@settings(max_examples=300)
@given(data_id=st.integers(0, 0xFFFF), counter=st.integers(0, 14),
       payload=st.binary(min_size=6, max_size=6), upper=st.integers(0, 15))
def test_protect_matches_the_autosar_e2e_package(data_id, counter, payload, upper):
    ours = bytearray(b"\x00" + bytes([upper << 4]) + payload)
    protect(ours, data_id, counter)
    theirs = bytearray(ours)
    theirs[0] = 0
    reference_p01.e2e_p01_protect(theirs, data_id, increment_counter=False)
    assert ours == theirs
    assert reference_p01.e2e_p01_check(bytearray(ours), data_id)


def test_every_single_bit_flip_is_detected():
    good = frame(5)
    for bit in range(64):
        checker = E2EChecker(CFG)
        checker.check(frame(4), 0.0)
        bad = bytearray(good)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert checker.check(bytes(bad), 0.01) is E2EStatus.WRONG_CRC, bit


@seed(20261214)
@settings(max_examples=300)
@given(data_id=st.integers(0, 0xFFFF), body=st.binary(min_size=1, max_size=7))
def test_fast_crc_equals_the_crccheck_reference(data_id, body):
    full = bytes((data_id & 0xFF, data_id >> 8)) + body
    assert crc8_p01(data_id, body) == Crc8P01Reference.calc(full)


def test_a_frame_protected_with_another_data_id_is_rejected():
    checker = E2EChecker(CFG)
    assert checker.check(frame(0, data_id=0x1120), 0.0) is E2EStatus.WRONG_CRC


class TestSequences:
    def run(self, counters, dt=0.01):
        checker = E2EChecker(CFG)
        out = [checker.check(frame(c), k * dt) for k, c in enumerate(counters)]
        return checker, out

    def test_no_data_before_the_first_frame(self):
        checker = E2EChecker(CFG)
        assert checker.poll(1.0) is E2EStatus.NO_DATA
        assert not checker.valid

    def test_good_stream_with_counter_wrap_is_valid(self):
        checker, out = self.run([12, 13, 14, 0, 1, 2])  # Profile 1 wraps 14 -> 0
        assert out == [E2EStatus.OK] * 6
        assert checker.valid and checker.errors == 0

    def test_becomes_valid_only_after_two_good_frames(self):
        checker = E2EChecker(CFG)
        checker.check(frame(0), 0.0)
        assert not checker.valid
        checker.check(frame(1), 0.01)
        assert checker.valid

    def test_one_lost_frame_is_tolerated(self):
        checker, out = self.run([0, 1, 3, 4])
        assert out[2] is E2EStatus.OK_SOME_LOST
        assert checker.valid

    def test_several_lost_frames_are_a_wrong_sequence(self):
        checker, out = self.run([0, 1, 2, 6])
        assert out[3] is E2EStatus.WRONG_SEQUENCE
        assert not checker.valid

    def test_repeated_counter_is_detected(self):
        checker, out = self.run([0, 1, 1])
        assert out[2] is E2EStatus.REPEATED
        assert not checker.valid

    def test_frozen_counter_fills_the_bucket_and_recovery_needs_it_to_drain(self):
        checker, out = self.run([0, 1] + [1] * 5)
        assert checker.bucket >= CFG.bucket_max
        assert not checker.valid
        t = 0.07
        for c in range(2, 12):
            checker.check(frame(c), t)
            t += 0.01
        assert checker.bucket < CFG.bucket_max and checker.valid

    def test_timeout_after_three_cycle_times_then_recovery(self):
        checker, _ = self.run([0, 1])
        assert checker.poll(0.01 + 0.03) is E2EStatus.OK  # exactly at the limit: not yet
        assert checker.poll(0.01 + 0.031) is E2EStatus.TIMEOUT
        assert not checker.valid
        checker.check(frame(2), 0.05)
        assert not checker.valid
        checker.check(frame(3), 0.06)
        assert checker.valid

    def test_counter_value_15_is_never_valid(self):
        checker, out = self.run([13, 14])
        bad = bytearray(frame(0))
        bad[1] = (bad[1] & 0xF0) | 0x0F
        bad[0] = crc8_p01(CFG.data_id, bytes(bad[1:]))  # a correct CRC over counter 15
        assert checker.check(bytes(bad), 0.02) is E2EStatus.WRONG_SEQUENCE

    def test_wrong_length_is_reported(self):
        checker = E2EChecker(CFG)
        assert checker.check(frame(0)[:7], 0.0) is E2EStatus.WRONG_LENGTH
        assert checker.counts[E2EStatus.WRONG_LENGTH] == 1


def test_protect_overwrites_the_counter_nibble_and_keeps_the_upper_one():
    data = bytearray(b"\x00\xaf\x11\x22\x33\x44\x55\x66")  # garbage in the counter nibble
    protect(data, CFG.data_id, 2)
    assert data[1] == 0xA2
    protect(data, CFG.data_id, 16)  # mod 15
    assert data[1] == 0xA1


class TestCountsAndRecovery:
    """The checker's numbers exactly: each frame counted once under its status, the error
    bucket filling by its step, draining by one, saturating at 255."""

    def feed(self, checker, counters, t0=0.0):
        return [checker.check(frame(c % 15), t0 + 0.01 * k) for k, c in enumerate(counters)]

    def good_frames_until_valid(self, checker, first, t0):
        for n in range(1, 400):
            checker.check(frame((first + n - 1) % 15), t0 + 0.01 * n)
            if checker.valid:
                return n
        raise AssertionError("never valid again")

    def test_every_frame_is_counted_once_under_its_status(self):
        checker = E2EChecker(CFG)
        self.feed(checker, [0, 1, 2, 4, 4, 4, 10, 11, 3, 4])
        c = checker.counts
        assert c[E2EStatus.OK] == 5 and c[E2EStatus.OK_SOME_LOST] == 1
        assert c[E2EStatus.REPEATED] == 2 and c[E2EStatus.WRONG_SEQUENCE] == 2
        assert checker.errors == 4

    def test_after_a_wrong_sequence_the_checker_follows_the_new_sequence(self):
        checker = E2EChecker(CFG)
        out = self.feed(checker, [0, 1, 9, 9, 10])
        assert out[2:] == [E2EStatus.WRONG_SEQUENCE, E2EStatus.REPEATED, E2EStatus.OK]

    def test_after_one_error_two_good_frames_are_needed_again(self):
        checker = E2EChecker(CFG)
        self.feed(checker, [0, 1, 2, 3])
        assert checker.valid
        assert checker.check(frame(3), 0.05) is E2EStatus.REPEATED
        assert checker.poll(0.05) is E2EStatus.REPEATED  # the status is the last verdict
        assert self.good_frames_until_valid(checker, 4, 0.05) == CFG.ok_to_valid

    @pytest.mark.parametrize(("errors", "frames"), [(5, 3), (10, 13)])
    def test_a_drained_bucket_refills_from_zero(self, errors, frames):
        """``errors`` repeats fill the bucket to 2 * errors; it drains one per good frame
        and the message is valid again once it is below 8."""
        checker = E2EChecker(CFG)
        self.feed(checker, list(range(40)))  # long good run: the bucket is empty
        assert checker.bucket == 0
        self.feed(checker, [39] * errors, t0=0.4)
        assert checker.bucket == 2 * errors
        assert self.good_frames_until_valid(checker, 40, 0.5) == frames

    def test_the_bucket_saturates_at_255(self):
        checker = E2EChecker(CFG)
        self.feed(checker, [0, 1] + [1] * 200)
        assert checker.bucket == 255
        assert self.good_frames_until_valid(checker, 2, 2.1) == 255 - CFG.bucket_max + 1

    def test_a_timeout_is_counted_once_however_often_it_is_polled(self):
        checker = E2EChecker(CFG)
        self.feed(checker, [0, 1])
        for k in range(5):
            assert checker.poll(0.1 + 0.01 * k) is E2EStatus.TIMEOUT
        assert checker.counts[E2EStatus.TIMEOUT] == 1 and not checker.valid
        self.feed(checker, [2, 3], t0=0.2)  # back, then silent again: a second timeout
        assert checker.poll(0.3) is E2EStatus.TIMEOUT
        assert checker.counts[E2EStatus.TIMEOUT] == 2

    def test_errors_before_the_first_good_frame_fill_the_bucket_from_zero(self):
        checker = E2EChecker(CFG)
        for k in range(5):
            assert checker.check(bytes(8), 0.01 * k) is E2EStatus.WRONG_CRC
        assert checker.bucket == 10
        assert self.good_frames_until_valid(checker, 0, 0.05) == 3
