"""AUTOSAR-SecOC-style authentication of the frames the DBC declares secured (``CLUTCH_REQ``,
the one frame that can open the clutch).

Which frames and their layout come from the DBC's ``SecOC*`` message attributes, like E2E's
(:class:`SecOCConfig`, read by :mod:`dbc.network`); the codec applies it to every frame that
has one (:mod:`dbc.codec`), so no node names a secured message. For ``CLUTCH_REQ``: the
authentic PDU is bytes 0-3 (E2E CRC, counter, force); byte 4 carries the 8 low bits of a
64-bit freshness value, bytes 5-7 the first 24 bits of AES-128-CMAC over (data ID, authentic
PDU, full freshness). The MAC input has the layout of cantools' SecOC helper
(``cantools.autosar.secoc.compute_authenticator``: the same bitstruct format, compiled once
per layout because parsing it per frame dominates a MAC's cost; the tests check both give
the same bytes, the one place that attaches cantools' SecOC properties to a DBC message,
which cantools reads only from ARXML) and the CMAC is the ``cryptography`` package's; MACs
are compared with :func:`hmac.compare_digest`.

Freshness: a sender's counter starts at the microseconds since 1970 and counts the secured
frames it sends, so it only grows, across restarts too. The receiver rebuilds the full value
from the bits sent and its last accepted value of that message, or from the upper bits the
sender publishes in the message's ``SecOCSyncMessage`` (``CLUTCH_FRESHNESS``:
resynchronisation after a restart); it accepts a frame only if the MAC verifies *and* the
freshness is newer than the last accepted one (replays fail). The sync frame itself is only a
hint: a forged one can at worst make genuine frames fail (clutch closed).

A 24-bit MAC is forged once in 2^24 tries, so failures are counted and rate-limited: after
``max_failures`` in ``window_s`` the receiver rejects everything for ``lockout_s``.

Before the receiver knows any freshness (no frame accepted, no ``CLUTCH_FRESHNESS`` heard yet:
a receiver that starts after its sender) a frame cannot be verified at all. It is rejected and
counted as ``unsynchronised`` (AUTOSAR's freshness failure), not as a MAC failure: it says
nothing about an attacker, and counting it would lock a late-starting receiver out of the
genuine stream.

Key handling: one random 128-bit key per run, handed to both nodes through an inherited pipe
by the rig (or a file, hex, mode 0600, for nodes started by hand); it is never printed or
logged (:class:`SecOCKey` has no useful repr).
"""

from __future__ import annotations

import hmac
import os
import secrets
import time
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

try:  # the C build that ships in bitstruct's wheels; the pure-Python one packs the same
    import bitstruct.c as bitstruct
except ImportError:  # pragma: no cover
    import bitstruct  # type: ignore[no-redef]

__all__ = ["SecOCConfig", "SecOCError", "SecOCKey", "SecOCReceiver", "SecOCSender",
           "SecOCStatus", "auth_input"]


class SecOCError(Exception):
    """A key file or a SecOC declaration is not what is expected."""


class SecOCKey:
    """A 128-bit AES key. ``repr`` and ``str`` never show it."""

    def __init__(self, key: bytes) -> None:
        if len(key) != 16:
            raise SecOCError("SecOC key: expected 16 bytes (AES-128)")
        self._base = CMAC(algorithms.AES(key))  # keyed once; each MAC starts from a copy

    def __repr__(self) -> str:
        return "SecOCKey(<hidden>)"

    __str__ = __repr__

    def cmac(self, data: bytes) -> bytes:
        c = self._base.copy()  # a quarter of a fresh CMAC's cost (no key schedule)
        c.update(data)
        return c.finalize()

    @classmethod
    def generate(cls, path: str | Path) -> SecOCKey:
        """A new random key, written to a new file ``path`` readable by its owner only (an
        existing file is refused: its mode could let others read the key)."""
        key = secrets.token_bytes(16)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            raise SecOCError(f"SecOC key file {path}: exists; expected a new file") from None
        with os.fdopen(fd, "w") as fh:
            fh.write(key.hex() + "\n")
        return cls(key)

    @classmethod
    def load(cls, path: str | Path) -> SecOCKey:
        try:
            text = Path(path).read_text(encoding="ascii").strip()
            return cls(bytes.fromhex(text))
        except OSError as exc:
            raise SecOCError(f"SecOC key file {path}: {exc.strerror}") from None
        except (ValueError, UnicodeDecodeError):
            raise SecOCError(f"SecOC key file {path}: expected 32 hex digits") from None


@dataclass(frozen=True)
class SecOCConfig:
    """One secured message's layout, from its DBC attributes."""

    data_id: int  # SecOCDataID
    payload_len: int  # SecOCPayloadLength: bytes of the authentic PDU
    freshness_bits: int  # SecOCFreshnessBits: the full freshness value's width
    tx_bits: int  # SecOCFreshnessTxBits: freshness bits sent
    mac_bits: int  # SecOCAuthTxBits: MAC bits sent
    sync_message: str  # SecOCSyncMessage: the frame that carries the sender's upper bits
    sync_signal: str  # that frame's one data signal (its upper freshness bits)
    sync_bits: int  # that signal's width
    #: SecOCCryptoMessage: the MAC travels in this separate frame (AUTOSAR's cryptographic
    #: PDU), sent right after the authentic one; None: in the frame's own tail bytes
    crypto_message: str | None = None
    link_bits: int = 0  # SecOCMessageLinkBits: the authentic PDU's E2E counter, repeated
    #: compiled bitstruct of the MAC input: data ID u16, authentic PDU, full freshness
    auth_input: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "auth_input", bitstruct.compile(
            f"u16r{self.payload_len * 8}u{self.freshness_bits}"))


def auth_input(layout: SecOCConfig, payload: bytes, freshness: int) -> bytes:
    """The bytes the MAC is computed over (what cantools' ``compute_authenticator`` hands its
    MAC function; the tests check both give the same bytes)."""
    return layout.auth_input.pack(layout.data_id, payload[:layout.payload_len], freshness)


def _mac_bits(key: SecOCKey, layout: SecOCConfig, payload: bytes, freshness: int) -> int:
    full = key.cmac(auth_input(layout, payload, freshness))
    return int.from_bytes(full, "big") >> (len(full) * 8 - layout.mac_bits)


class SecOCSender:
    """Adds freshness and MAC to each secured frame just before it goes out; one freshness
    counter for all the frames this node secures."""

    def __init__(self, key: SecOCKey, start: int | None = None) -> None:
        self.key = key
        self.freshness = time.time_ns() // 1000 if start is None else start

    def secure(self, layout: SecOCConfig, frame: bytes) -> bytes:
        """``frame`` (E2E already filled) with its freshness bits and MAC."""
        self.freshness += 1
        n = layout.payload_len
        mac = _mac_bits(self.key, layout, frame[:n], self.freshness)
        tail = ((self.freshness & ((1 << layout.tx_bits) - 1)) << layout.mac_bits) | mac
        return frame[:n] + tail.to_bytes(len(frame) - n, "big")

    def authenticate(self, layout: SecOCConfig, frame: bytes, link: int) -> bytes:
        """The cryptographic PDU for authentic ``frame`` (E2E filled, alive counter ``link``):
        the link, the low freshness bits and the MAC, big-endian."""
        self.freshness += 1
        mac = _mac_bits(self.key, layout, frame[:layout.payload_len], self.freshness)
        low = self.freshness & ((1 << layout.tx_bits) - 1)
        tail = (((link & ((1 << layout.link_bits) - 1)) << (layout.tx_bits + layout.mac_bits))
                | (low << layout.mac_bits) | mac)
        return tail.to_bytes((layout.link_bits + layout.tx_bits + layout.mac_bits + 7) // 8,
                             "big")

    def sync_value(self, layout: SecOCConfig) -> int:
        """The upper bits for ``layout.sync_message``: the next frame's freshness without the
        bits that frame transmits itself.

        The next frame first moves to the start of a new block of ``2**tx_bits`` values: every
        frame sent before a hint is then older than any freshness that hint lets a receiver
        accept, so a receiver that restarted (and has only the hint) cannot be fed a frame
        recorded before it. Repeated calls before the next frame return the same value."""
        self.freshness |= (1 << layout.tx_bits) - 1
        return ((self.freshness + 1) >> layout.tx_bits) & ((1 << layout.sync_bits) - 1)


class SecOCStatus(Enum):
    """What verifying one frame found (AUTOSAR's verification results, by cause)."""

    AUTHENTIC = "authentic"
    UNSYNCHRONISED = "unsynchronised"  # no freshness known yet: cannot be verified
    MAC_FAILURE = "mac_failure"  # MAC wrong (or frame length wrong)
    REPLAY = "replay"  # MAC right, freshness not newer than the last accepted
    LOCKED_OUT = "locked_out"  # too many failures lately: everything rejected
    UNPAIRED = "unpaired"  # a cryptographic PDU without its authentic PDU (one was lost)


@dataclass
class SecOCStats:
    accepted: int = 0
    mac_failures: int = 0
    replays: int = 0
    locked_out: int = 0
    resyncs: int = 0
    unsynchronised: int = 0  # rejected before any freshness was known (not a MAC failure)
    unpaired: int = 0  # cryptographic PDUs whose authentic PDU was lost (not a MAC failure)


class SecOCReceiver:
    """Verifies secured frames; time is the caller's (``now_s``). Freshness, failures and
    lockouts are kept per message (a message that fails locks out only itself: a faulty or
    attacked sensor must not silence the others), the sender's hints per sync message."""

    def __init__(self, key: SecOCKey, *, max_failures: int = 10,
                 window_s: float = 1.0, lockout_s: float = 1.0) -> None:
        self.key = key
        self.last: dict[int, int] = {}  # data ID -> last accepted freshness
        self.hints: dict[str, int] = {}  # sync message -> the sender's upper bits
        self.stats = SecOCStats()
        self.max_failures = max_failures
        self.window_s = window_s
        self.lockout_s = lockout_s
        self._failures: dict[int, list[float]] = {}  # data ID -> recent failure times
        self._locked_until: dict[int, float] = {}  # data ID -> end of its lockout

    def synchronised(self, layout: SecOCConfig) -> bool:
        """A freshness is known (a frame accepted or a hint heard): frames can be verified."""
        return layout.data_id in self.last or layout.sync_message in self.hints

    def sync(self, sync_message: str, high: int) -> None:
        """A freshness hint heard in ``sync_message``: the sender's upper freshness bits."""
        self.hints[sync_message] = high

    def verify(self, layout: SecOCConfig, frame: bytes, now_s: float) -> bool:
        """The frame is authentic and fresh (:meth:`check` is ``AUTHENTIC``)."""
        return self.check(layout, frame, now_s) is SecOCStatus.AUTHENTIC

    def check(self, layout: SecOCConfig, frame: bytes, now_s: float) -> SecOCStatus:
        """Verify one secured frame (MAC in its own tail) received at ``now_s``.

        During a lockout every frame is rejected, but an authentic one still advances the
        accepted freshness: a genuine frame the receiver ignored can never be replayed
        after the lockout. A freshness is accepted once and only in increasing order,
        whatever state the receiver is in."""
        n = layout.payload_len
        if len(frame) * 8 != n * 8 + layout.tx_bits + layout.mac_bits:
            return self._malformed(layout, now_s)
        tail = int.from_bytes(frame[n:], "big")
        mac = (tail & ((1 << layout.mac_bits) - 1)).to_bytes((layout.mac_bits + 7) // 8, "big")
        return self._verdict(layout, frame[:n], tail >> layout.mac_bits, mac, now_s)

    def check_crypto(self, layout: SecOCConfig, authentic: bytes | None, crypto: bytes,
                     link: int, now_s: float) -> SecOCStatus:
        """Verify a cryptographic PDU against the authentic PDU it follows (``None``: none
        arrived) whose alive counter is ``link``; as :meth:`check` otherwise."""
        bits = layout.link_bits + layout.tx_bits + layout.mac_bits
        tail = int.from_bytes(crypto, "big")
        sent_link = tail >> (layout.tx_bits + layout.mac_bits)
        if len(crypto) != (bits + 7) // 8:
            return self._malformed(layout, now_s)
        if authentic is None or sent_link != link:  # its authentic PDU was lost or late
            self.stats.unpaired += 1
            return SecOCStatus.UNPAIRED
        mac = (tail & ((1 << layout.mac_bits) - 1)).to_bytes((layout.mac_bits + 7) // 8, "big")
        low = (tail >> layout.mac_bits) & ((1 << layout.tx_bits) - 1)
        return self._verdict(layout, authentic[:layout.payload_len], low, mac, now_s)

    def _is_locked(self, layout: SecOCConfig, now_s: float) -> bool:
        return now_s < self._locked_until.get(layout.data_id, -1.0)

    def _malformed(self, layout: SecOCConfig, now_s: float) -> SecOCStatus:
        """A frame of the wrong length: a failure, with no MAC to check."""
        if self._is_locked(layout, now_s):
            return self._locked()
        return self._fail(layout, now_s, SecOCStatus.MAC_FAILURE)

    def _verdict(self, layout: SecOCConfig, payload: bytes, low: int, mac: bytes,
                 now_s: float) -> SecOCStatus:
        locked = self._is_locked(layout, now_s)
        if not self.synchronised(layout):
            self.stats.unsynchronised += 1
            return SecOCStatus.UNSYNCHRONISED
        last = self.last.get(layout.data_id)
        found = self._freshness_of(layout, payload, low, mac)
        if found is None:
            return self._locked() if locked else self._fail(layout, now_s,
                                                            SecOCStatus.MAC_FAILURE)
        fresh, resync = found
        if last is not None and fresh <= last:
            if locked:
                return self._locked()
            self.stats.replays += 1
            return self._fail(layout, now_s, SecOCStatus.REPLAY)
        self.last[layout.data_id] = fresh
        if resync:  # adopted the sender's hint (a restarted sender), locked out or not
            self.stats.resyncs += 1
        if locked:
            return self._locked()
        self.stats.accepted += 1
        return SecOCStatus.AUTHENTIC

    def _freshness_of(self, layout: SecOCConfig, payload: bytes, low: int, mac: bytes
                      ) -> tuple[int, bool] | None:
        """The full freshness whose MAC the frame carries (and whether it came from the
        sender's hint rather than the last accepted value), or None: no candidate verifies."""
        tx_bits, mac_bits = layout.tx_bits, layout.mac_bits
        mask = (1 << tx_bits) - 1
        last = self.last.get(layout.data_id)
        hint = self.hints.get(layout.sync_message)
        candidates = []
        if last is not None:
            c = (last & ~mask) | low
            if c <= last:
                c += 1 << tx_bits
            candidates.append(c)
        if hint is not None:  # the hint is the next frame's upper bits; the sender may have
            for upper in (hint, hint + 1):  # crossed into the next block since
                c = (upper << tx_bits) | low
                if c not in candidates:
                    candidates.append(c)
        for fresh in candidates:
            expected = _mac_bits(self.key, layout, payload, fresh).to_bytes(
                (mac_bits + 7) // 8, "big")
            if hmac.compare_digest(expected, mac):
                return fresh, last is not None and fresh != candidates[0]
        return None

    def _locked(self) -> SecOCStatus:
        self.stats.locked_out += 1
        return SecOCStatus.LOCKED_OUT

    def _fail(self, layout: SecOCConfig, now_s: float, status: SecOCStatus) -> SecOCStatus:
        self.stats.mac_failures += 1
        key = layout.data_id
        recent = [t for t in self._failures.get(key, []) if now_s - t < self.window_s]
        recent.append(now_s)
        if len(recent) >= self.max_failures:
            self._locked_until[key] = now_s + self.lockout_s
            recent = []
        self._failures[key] = recent
        return status
