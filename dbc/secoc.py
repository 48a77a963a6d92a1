"""AUTOSAR-SecOC-style authentication of ``CLUTCH_REQ``, the one frame that can open the clutch.

Layout (DBC attributes ``SecOC*``): the authentic PDU is bytes 0-3 (E2E CRC, counter, force);
byte 4 carries the 8 low bits of a 64-bit freshness value, bytes 5-7 the first 24 bits of
AES-128-CMAC over (data ID, authentic PDU, full freshness). The MAC input has the layout of
cantools' SecOC helper (``cantools.autosar.secoc.compute_authenticator``: the same bitstruct
format, compiled once per node instead of parsed per frame, which was two thirds of a MAC's
cost; the tests check both give the same bytes, the one place that attaches cantools' SecOC
properties to a DBC message, which cantools reads only from ARXML) and the CMAC is the
``cryptography`` package's; MACs are compared with :func:`hmac.compare_digest`.

Freshness: the sender's counter starts at the microseconds since 1970 and counts frames, so
it only grows, across restarts too. The receiver rebuilds the full value from the 8 bits sent
and its last accepted value, or from the upper bits the sender publishes in
``CLUTCH_FRESHNESS`` (resynchronisation after a restart); it accepts a frame only if the MAC
verifies *and* the freshness is newer than the last accepted one (replays fail). The sync frame
itself is only a hint: a forged one can at worst make genuine frames fail (clutch closed).

A 24-bit MAC is forged once in 2^24 tries, so failures are counted and rate-limited: after
``max_failures`` in ``window_s`` the receiver rejects everything for ``lockout_s``.

Before the receiver knows any freshness (no frame accepted, no ``CLUTCH_FRESHNESS`` heard yet:
a receiver that starts after its sender) a frame cannot be verified at all. It is rejected and
counted as ``unsynchronised`` (AUTOSAR's freshness failure), not as a MAC failure: it says
nothing about an attacker, and counting it would lock a late-starting receiver out of the
genuine stream (a clean rig run used to report 6-7 MAC failures this way).

Key handling: one random 128-bit key per rig in a file (hex, mode 0600) given to both nodes;
it is never printed or logged (:class:`SecOCKey` has no useful repr).
"""

from __future__ import annotations

import hmac
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

from dbc.network import Network

try:  # the C build that ships in bitstruct's wheels; the pure-Python one packs the same
    import bitstruct.c as bitstruct
except ImportError:  # pragma: no cover
    import bitstruct  # type: ignore[no-redef]

__all__ = ["SecOCError", "SecOCKey", "SecOCReceiver", "SecOCSender", "auth_input",
           "secoc_layout"]

_REQ = "CLUTCH_REQ"


class SecOCError(Exception):
    """A key file or a SecOC declaration is not what is expected."""


class SecOCKey:
    """A 128-bit AES key. ``repr`` and ``str`` never show it."""

    def __init__(self, key: bytes) -> None:
        if len(key) != 16:
            raise SecOCError("SecOC key: expected 16 bytes (AES-128)")
        self._key = key

    def __repr__(self) -> str:
        return "SecOCKey(<hidden>)"

    __str__ = __repr__

    def cmac(self, data: bytes) -> bytes:
        c = CMAC(algorithms.AES(self._key))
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
class _Layout:
    payload_len: int  # bytes of the authentic PDU
    tx_bits: int  # freshness bits sent
    mac_bits: int  # MAC bits sent
    data_id: int
    freshness_bits: int  # the full freshness value's width
    auth_input: Any  # compiled bitstruct: data ID u16, authentic PDU, full freshness


def secoc_layout(net: Network, name: str = _REQ) -> _Layout:
    """The SecOC layout of message ``name`` from the DBC's ``SecOC*`` attributes. The MAC
    input has the format of cantools' ``compute_authenticator`` (data ID u16, authentic PDU,
    full freshness), compiled once; the tests check both give the same bytes."""
    msg = net.cantools_by_id[net.spec(name).frame_id]
    attrs = msg.dbc.attributes if msg.dbc else {}

    def attr(key: str) -> int:
        if key not in attrs:
            raise SecOCError(f"{name}: expected the DBC attribute {key}")
        return int(attrs[key].value)

    payload_len, fresh_bits = attr("SecOCPayloadLength"), attr("SecOCFreshnessBits")
    return _Layout(payload_len, attr("SecOCFreshnessTxBits"), attr("SecOCAuthTxBits"),
                   attr("SecOCDataID"), fresh_bits,
                   bitstruct.compile(f"u16r{payload_len * 8}u{fresh_bits}"))


def auth_input(layout: _Layout, payload: bytes, freshness: int) -> bytes:
    """The bytes the MAC is computed over (what ``compute_authenticator`` hands its MAC
    function)."""
    return layout.auth_input.pack(layout.data_id, payload[:layout.payload_len], freshness)


def _mac_bits(key: SecOCKey, layout: _Layout, payload: bytes, freshness: int) -> int:
    full = key.cmac(auth_input(layout, payload, freshness))
    return int.from_bytes(full, "big") >> (len(full) * 8 - layout.mac_bits)


class SecOCSender:
    """Adds freshness and MAC to each CLUTCH_REQ just before it goes out."""

    def __init__(self, key: SecOCKey, net: Network, start: int | None = None) -> None:
        self.key = key
        self.layout = secoc_layout(net)
        self.freshness = time.time_ns() // 1000 if start is None else start

    def secure(self, frame: bytes) -> bytes:
        lay = self.layout
        self.freshness += 1
        n = lay.payload_len
        mac = _mac_bits(self.key, lay, frame[:n], self.freshness)
        tail = ((self.freshness & ((1 << lay.tx_bits) - 1)) << lay.mac_bits) | mac
        return frame[:n] + tail.to_bytes(len(frame) - n, "big")

    def sync_value(self) -> int:
        """FreshnessHigh for CLUTCH_FRESHNESS: the next frame's freshness without the bits
        that frame transmits itself."""
        return (self.freshness + 1) >> self.layout.tx_bits


@dataclass
class SecOCStats:
    accepted: int = 0
    mac_failures: int = 0
    replays: int = 0
    locked_out: int = 0
    resyncs: int = 0
    unsynchronised: int = 0  # rejected before any freshness was known (not a MAC failure)


class SecOCReceiver:
    """Verifies CLUTCH_REQ frames; time is the caller's (``now_s``)."""

    def __init__(self, key: SecOCKey, net: Network, *, max_failures: int = 10,
                 window_s: float = 1.0, lockout_s: float = 1.0) -> None:
        self.key = key
        self.layout = secoc_layout(net)
        self.last: int | None = None
        self.hint: int | None = None
        self.stats = SecOCStats()
        self.max_failures = max_failures
        self.window_s = window_s
        self.lockout_s = lockout_s
        self._failures: list[float] = []
        self._locked_until = -1.0

    @property
    def synchronised(self) -> bool:
        """A freshness is known (a frame accepted or a hint heard): frames can be verified."""
        return self.last is not None or self.hint is not None

    def sync(self, high: int) -> None:
        """A CLUTCH_FRESHNESS hint: the sender's freshness bits above the transmitted ones."""
        self.hint = high

    def verify(self, frame: bytes, now_s: float) -> bool:
        if now_s < self._locked_until:
            self.stats.locked_out += 1
            return False
        lay = self.layout
        n, tx_bits, mac_bits = lay.payload_len, lay.tx_bits, lay.mac_bits
        if len(frame) * 8 != n * 8 + tx_bits + mac_bits:
            return self._fail(now_s)
        tail = int.from_bytes(frame[n:], "big")
        low = tail >> mac_bits
        mac = (tail & ((1 << mac_bits) - 1)).to_bytes((mac_bits + 7) // 8, "big")
        mask = (1 << tx_bits) - 1
        if not self.synchronised:
            self.stats.unsynchronised += 1
            return False
        candidates = []
        if self.last is not None:
            c = (self.last & ~mask) | low
            if c <= self.last:
                c += 1 << tx_bits
            candidates.append(c)
        if self.hint is not None:
            c = (self.hint << tx_bits) | low
            if c not in candidates:
                candidates.append(c)
        for fresh in candidates:
            expected = _mac_bits(self.key, lay, frame[:n], fresh).to_bytes(
                (mac_bits + 7) // 8, "big")
            if hmac.compare_digest(expected, mac):
                if self.last is not None and fresh <= self.last:
                    self.stats.replays += 1
                    return self._fail(now_s)
                if self.last is not None and fresh != candidates[0]:
                    self.stats.resyncs += 1
                self.last = fresh
                self.stats.accepted += 1
                return True
        return self._fail(now_s)

    def _fail(self, now_s: float) -> bool:
        self.stats.mac_failures += 1
        self._failures = [t for t in self._failures if now_s - t < self.window_s] + [now_s]
        if len(self._failures) >= self.max_failures:
            self._locked_until = now_s + self.lockout_s
            self._failures = []
        return False
