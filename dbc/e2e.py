"""AUTOSAR E2E Profile 1 protection for classic CAN frames, and the receive-side checker.

Layout (Profile 1, Data ID mode BOTH, the layout of Profile 11 on CAN): byte 0 is the CRC, the
low nibble of byte 1 the 4-bit alive counter, counting 0..14 and wrapping (15 is reserved and
never valid, as Profile 1 defines it). CRC-8 SAE J1850 (polynomial 0x1D, no reflection)
with start value 0 and no final XOR, computed over the Data ID's low byte, its high byte, then
payload bytes 1..n-1. Why Profile 1: it is the profile made for 8-byte classic CAN frames with a
4-bit counter and an 8-bit CRC; Profiles 2 and 5 (which cantools ships) use an 8-bit or 16-bit
layout of their own. The CRC engine is the ``autosar-e2e`` package's C implementation of the
AUTOSAR CRC library (0.1 us a frame; crccheck's pure-Python one, 6 us, is the cross-check
in the tests, with the AUTOSAR published vectors and the package's Profile 1).

The checker follows opendbc's CAN parser: time is passed in by the caller (``now_s``), counter
errors fill a leaky bucket, a message times out after ``timeout_cycles`` cycle times, and a
message becomes valid again only after ``ok_to_valid`` good frames in a row. It reports,
never raises.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from e2e.crc import calculate_crc8

__all__ = ["COUNTER_MODULO", "E2EChecker", "E2EConfig", "E2EStatus", "crc8_p01", "protect"]


def crc8_p01(data_id: int, body: bytes) -> int:
    """Profile 1 CRC over ``data_id`` (16-bit, low byte first) and ``body`` (bytes 1..n-1).

    AUTOSAR's Crc_CalculateCRC8 XORs a chained start value and its result with 0xFF; chaining
    from 0xFF therefore starts the register at 0, and one more XOR undoes the final one."""
    data = bytes((data_id & 0xFF, (data_id >> 8) & 0xFF)) + body
    return calculate_crc8(data, 0xFF, False) ^ 0xFF


COUNTER_MODULO = 15  # Profile 1: 0..14, then 0 again


def protect(data: bytearray, data_id: int, counter: int, covered: int | None = None) -> None:
    """Write ``counter`` (mod 15) into byte 1's low nibble and the CRC over bytes
    1..``covered``-1 (default: the whole frame) into byte 0, in place."""
    data[1] = (data[1] & 0xF0) | (counter % COUNTER_MODULO)
    data[0] = crc8_p01(data_id, bytes(data[1:covered or len(data)]))


class E2EStatus(Enum):
    """Result of one check (AUTOSAR's E2E_P01CheckStatusType, plus TIMEOUT)."""

    NO_DATA = "no_data"  # nothing received yet
    OK = "ok"  # counter +1 (mod 15), CRC good
    OK_SOME_LOST = "ok_some_lost"  # counter jumped by 2..max_delta: frames lost, tolerated
    REPEATED = "repeated"  # same counter as the last frame (frozen or duplicated)
    WRONG_SEQUENCE = "wrong_sequence"  # counter jumped beyond max_delta
    WRONG_CRC = "wrong_crc"
    WRONG_LENGTH = "wrong_length"
    TIMEOUT = "timeout"  # no frame for timeout_cycles cycle times


_GOOD = (E2EStatus.OK, E2EStatus.OK_SOME_LOST)


@dataclass(frozen=True)
class E2EConfig:
    """Per-message checking rules (from the DBC's E2E* attributes)."""

    data_id: int
    length: int
    cycle_s: float
    timeout_cycles: int = 3
    max_delta_counter: int = 2
    ok_to_valid: int = 2  # good frames in a row before valid again after an error
    bucket_step: int = 2  # added per counter/CRC error; one drained per good frame
    bucket_max: int = 8  # at or above: invalid until it drains
    covered: int = 0  # bytes the CRC covers (0: the whole frame); SecOC frames cover less


class E2EChecker:
    """Receive-side state of one message. ``check`` each frame; ``poll`` once per task cycle.

    ``valid`` is what the application uses: data received, not timed out, error bucket below
    its limit and at least ``ok_to_valid`` good frames since the last error.
    """

    def __init__(self, config: E2EConfig) -> None:
        self.config = config
        self.status = E2EStatus.NO_DATA
        self.last_counter: int | None = None
        self.last_rx_s: float | None = None
        self.bucket = 0
        self.ok_run = 0
        self.timed_out = False
        self.counts: dict[E2EStatus, int] = {s: 0 for s in E2EStatus}

    @property
    def errors(self) -> int:
        """CRC, length and counter errors so far (what a diagnostic frame reports)."""
        c = self.counts
        return (c[E2EStatus.WRONG_CRC] + c[E2EStatus.WRONG_LENGTH] + c[E2EStatus.REPEATED]
                + c[E2EStatus.WRONG_SEQUENCE])

    @property
    def valid(self) -> bool:
        return (self.last_counter is not None and not self.timed_out
                and self.bucket < self.config.bucket_max and self.ok_run >= self.config.ok_to_valid)

    def check(self, data: bytes, now_s: float) -> E2EStatus:
        """Check one received frame's bytes at time ``now_s``."""
        cfg = self.config
        if len(data) != cfg.length:
            return self._error(E2EStatus.WRONG_LENGTH)
        if data[0] != crc8_p01(cfg.data_id, bytes(data[1:cfg.covered or len(data)])):
            return self._error(E2EStatus.WRONG_CRC)
        counter = data[1] & 0x0F
        if counter >= COUNTER_MODULO:
            return self._error(E2EStatus.WRONG_SEQUENCE)
        self.last_rx_s = now_s
        self.timed_out = False
        if self.last_counter is None:
            status = E2EStatus.OK
        else:
            delta = (counter - self.last_counter) % COUNTER_MODULO
            if delta == 0:
                return self._error(E2EStatus.REPEATED)
            if delta == 1:
                status = E2EStatus.OK
            elif delta <= cfg.max_delta_counter:
                status = E2EStatus.OK_SOME_LOST
            else:
                self.last_counter = counter  # resynchronise on the new sequence
                return self._error(E2EStatus.WRONG_SEQUENCE)
        self.last_counter = counter
        self.bucket = max(0, self.bucket - 1)
        self.ok_run += 1
        self.status = status
        self.counts[status] += 1
        return status

    def poll(self, now_s: float) -> E2EStatus:
        """Advance time without a frame: detect the timeout. Returns the current status."""
        cfg = self.config
        limit = cfg.timeout_cycles * cfg.cycle_s
        ref = self.last_rx_s
        if ref is not None and not self.timed_out and now_s - ref > limit + 1e-9:
            self.timed_out = True
            self.ok_run = 0
            self.status = E2EStatus.TIMEOUT
            self.counts[E2EStatus.TIMEOUT] += 1
        return self.status

    def _error(self, status: E2EStatus) -> E2EStatus:
        self.bucket = min(self.bucket + self.config.bucket_step, 255)
        self.ok_run = 0
        self.status = status
        self.counts[status] += 1
        return status
