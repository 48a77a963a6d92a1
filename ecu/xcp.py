"""XCP on CAN, the slave (ASAM MCD-1 XCP 1.x): one command packet in, its response packets out,
and the DAQ packets of one event after each ECU step.

Pure protocol logic: no bus, no clock. The node hands it each XCP_CMD frame's bytes and sends
what it returns as XCP_RES frames; after each step it calls :meth:`XcpSlave.event` with the
step's timestamp. The ECU's memory is a :class:`Memory` it is given (``ecu.xcp_memory``).

What it speaks: CONNECT, DISCONNECT, GET_STATUS, SYNCH, GET_COMM_MODE_INFO, GET_ID,
GET_SEED/UNLOCK, SET_MTA, UPLOAD, SHORT_UPLOAD, DOWNLOAD, and dynamic DAQ (FREE_DAQ, ALLOC_DAQ,
ALLOC_ODT, ALLOC_ODT_ENTRY, SET_DAQ_PTR, WRITE_DAQ, SET_DAQ_LIST_MODE, GET_DAQ_LIST_MODE,
START_STOP_DAQ_LIST, START_STOP_SYNCH, GET_DAQ_CLOCK, GET_DAQ_PROCESSOR_INFO,
GET_DAQ_RESOLUTION_INFO, GET_DAQ_EVENT_INFO), byte-addressed, Intel byte order, 8-byte packets,
slave block mode for UPLOAD (no master block mode). Anything else answers ERR_CMD_UNKNOWN; a
short or out-of-range command answers the error a master expects (ERR_CMD_SYNTAX,
ERR_OUT_OF_RANGE, ...), never an exception.

Security: calibration and DAQ are locked after CONNECT until GET_SEED/UNLOCK with the key
:func:`unlock_key` derives from a secret the slave is given. A wrong key answers
ERR_ACCESS_LOCKED and disconnects; the next GET_SEED is refused for ``lockout_events`` events
(1 s at 10 ms), so guessing a 48-bit key is hopeless on the bus.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from ecu.xcp_codes import (
    ERR,
    ERR_PID,
    PACKET_BYTES,
    RES,
    RESOURCE_CAL_PAG,
    RESOURCE_DAQ,
    error,
)
from ecu.xcp_daq import DAQ_COMMANDS, MAX_DAQ_LISTS, MAX_ENTRY_BYTES, TIMESTAMP_BYTES, DaqLists

__all__ = ["ERR", "RESOURCE_CAL_PAG", "RESOURCE_DAQ", "Memory", "XcpSlave", "unlock_key",
           "xcp_secret"]

_PROTOCOL_VERSION, _TRANSPORT_VERSION = 1, 1
KEY_BYTES = 6  # one UNLOCK packet: MAX_CTO - 2
SEED_BYTES = 6


class Memory(Protocol):
    """The ECU's address space as XCP sees it."""

    def read(self, address: int, length: int) -> bytes | None:
        """``length`` bytes from ``address``; None if any of them is not mapped."""

    def write(self, address: int, data: bytes) -> int:
        """Store ``data`` at ``address`` (between two steps); 0 or an :data:`ERR` code."""


def xcp_secret(key: object) -> bytes:
    """The unlock secret derived from a SecOC key (``dbc.secoc.SecOCKey``: its CMAC as the
    PRF of a one-block KDF), so a rig needs no second secret and whoever holds the key file
    can unlock; the SecOC key itself never leaves its object."""
    return key.cmac(b"\x01antishuffle XCP unlock\x00\x80")  # type: ignore[attr-defined]


def unlock_key(secret: bytes, seed: bytes, resource: int) -> bytes:
    """The key that unlocks ``resource`` for ``seed``: the first :data:`KEY_BYTES` of
    HMAC-SHA256(secret, "XCP" | resource | seed). A master needs the secret."""
    mac = hmac.new(secret, b"XCP" + bytes([resource]) + seed, hashlib.sha256).digest()
    return mac[:KEY_BYTES]


@dataclass
class XcpSlave:
    """One XCP slave. ``event_names``: the event channels, one per ECU task (index = channel);
    ``event_cycle_ms``: their cycle; ``ident``: GET_ID type 1's text (the A2L file's name)."""

    memory: Memory
    secret: bytes
    ident: bytes = b"antishuffle.a2l"
    event_names: tuple[str, ...] = ("task_10ms",)
    event_cycle_ms: int = 10
    lockout_events: int = 100
    random_bytes: Callable[[int], bytes] = os.urandom
    connected: bool = False
    protected: int = RESOURCE_CAL_PAG | RESOURCE_DAQ
    mta: int = 0
    daq: DaqLists = field(default_factory=DaqLists)
    _seed: tuple[int, bytes] | None = None
    _lockout: int = 0
    _id_text: bytes = b""
    _timestamp_us: int = 0
    unlock_failures: int = 0  # counted for the node's stats (an attack shows here)

    # -- the command side ----------------------------------------------------------------

    def command(self, packet: bytes) -> list[bytes]:
        """The response packets to one command packet (none to a command that has none)."""
        if not packet:
            return []
        pid = packet[0]
        if not self.connected and pid != 0xFF:
            return []  # a disconnected slave answers CONNECT only
        handler = _HANDLERS.get(pid)
        try:
            if pid in DAQ_COMMANDS:
                if self.protected & RESOURCE_DAQ and pid != 0xDF:  # GET_DAQ_LIST_MODE reads
                    return [error("ACCESS_LOCKED")]
                self.daq.events = len(self.event_names)
                return self.daq.command(packet, self.memory.read)
            if handler is None:
                return [error("CMD_UNKNOWN")]
            return handler(self, packet)
        except (struct.error, IndexError):
            return [error("CMD_SYNTAX")]

    def _connect(self, p: bytes) -> list[bytes]:
        if len(p) < 2:
            return [error("CMD_SYNTAX")]
        if p[1] not in (0, 1):
            return [error("OUT_OF_RANGE")]
        if not self.connected:
            self.protected = RESOURCE_CAL_PAG | RESOURCE_DAQ
        self.connected = True
        resources = RESOURCE_CAL_PAG | RESOURCE_DAQ
        # Intel byte order, byte granularity, slave block mode (UPLOAD), GET_COMM_MODE_INFO
        comm_mode_basic = 0x80 | 0x40
        return [bytes([RES, resources, comm_mode_basic, PACKET_BYTES])
                + struct.pack("<H", PACKET_BYTES) + bytes([_PROTOCOL_VERSION,
                                                          _TRANSPORT_VERSION])]

    def _disconnect(self, p: bytes) -> list[bytes]:
        self.connected = False
        self._seed = None
        self.daq.stop_all()
        return [bytes([RES])]

    def _get_status(self, p: bytes) -> list[bytes]:
        running = 0x40 if self.daq.running else 0
        return [bytes([RES, running, self.protected, 0]) + struct.pack("<H", 0)]

    def _synch(self, p: bytes) -> list[bytes]:
        return [error("CMD_SYNCH")]

    def _comm_mode_info(self, p: bytes) -> list[bytes]:
        return [bytes([RES, 0, 0, 0, 0, 0, 0, 0x10])]  # no master block mode, no interleaving

    def _get_id(self, p: bytes) -> list[bytes]:
        id_type = p[1]
        if id_type not in (0, 1):
            return [error("OUT_OF_RANGE")]
        self._id_text = self.ident if id_type == 1 else b"antishuffle clutch ECU"
        self.mta = _ID_ADDRESS
        return [bytes([RES, 0, 0, 0]) + struct.pack("<I", len(self._id_text))]

    def _get_seed(self, p: bytes) -> list[bytes]:
        mode, resource = p[1], p[2]
        if mode != 0 or resource not in (RESOURCE_CAL_PAG, RESOURCE_DAQ):
            return [error("OUT_OF_RANGE")]
        if self._lockout > 0:
            return [error("ACCESS_LOCKED")]
        if not self.protected & resource:
            return [bytes([RES, 0])]  # unprotected: a seed of length 0
        seed = self.random_bytes(SEED_BYTES)
        self._seed = (resource, seed)
        return [bytes([RES, SEED_BYTES]) + seed]

    def _unlock(self, p: bytes) -> list[bytes]:
        if self._seed is None:
            return [error("SEQUENCE")]
        length = p[1]
        key = bytes(p[2:2 + length])
        resource, seed = self._seed
        self._seed = None
        if length != KEY_BYTES or len(key) != KEY_BYTES or not hmac.compare_digest(
                key, unlock_key(self.secret, seed, resource)):
            self.unlock_failures += 1
            self._lockout = self.lockout_events
            self.connected = False
            self.daq.stop_all()
            return [error("ACCESS_LOCKED")]
        self.protected &= ~resource
        return [bytes([RES, self.protected])]

    def _set_mta(self, p: bytes) -> list[bytes]:
        if p[3] != 0:
            return [error("OUT_OF_RANGE")]  # one address extension
        self.mta = struct.unpack_from("<I", p, 4)[0]
        return [bytes([RES])]

    def _read(self, address: int, n: int) -> bytes | None:
        if _ID_ADDRESS <= address and address + n <= _ID_ADDRESS + len(self._id_text):
            off = address - _ID_ADDRESS
            return self._id_text[off:off + n]
        return self.memory.read(address, n)

    def _upload(self, p: bytes) -> list[bytes]:
        """Up to 255 bytes: more than a packet holds go in consecutive responses (slave
        block mode)."""
        n = p[1]
        if n < 1:
            return [error("OUT_OF_RANGE")]
        data = self._read(self.mta, n)
        if data is None:
            return [error("ACCESS_DENIED")]
        self.mta += n
        per = PACKET_BYTES - 1
        return [bytes([RES]) + data[i:i + per] for i in range(0, n, per)]

    def _short_upload(self, p: bytes) -> list[bytes]:
        n = p[1]
        if not 1 <= n <= PACKET_BYTES - 1 or p[3] != 0:
            return [error("OUT_OF_RANGE")]
        address = struct.unpack_from("<I", p, 4)[0]
        data = self._read(address, n)
        if data is None:
            return [error("ACCESS_DENIED")]
        self.mta = address + n
        return [bytes([RES]) + data]

    def _download(self, p: bytes) -> list[bytes]:
        if self.protected & RESOURCE_CAL_PAG:
            return [error("ACCESS_LOCKED")]
        n = p[1]
        if not 1 <= n <= PACKET_BYTES - 2 or len(p) < 2 + n:
            return [error("OUT_OF_RANGE")]
        code = self.memory.write(self.mta, bytes(p[2:2 + n]))
        if code:
            return [bytes([ERR_PID, code])]
        self.mta += n
        return [bytes([RES])]

    def _get_daq_clock(self, p: bytes) -> list[bytes]:
        return [bytes([RES, 0, 0, 0]) + struct.pack("<I", self._timestamp_us & 0xFFFFFFFF)]

    def _daq_processor_info(self, p: bytes) -> list[bytes]:
        properties = 0x01 | 0x02 | 0x10  # dynamic, prescaler, timestamps
        key_byte = 0x00  # absolute ODT numbers, no address extension, default optimisation
        return [bytes([RES, properties]) + struct.pack("<HH", MAX_DAQ_LISTS,
                                                        len(self.event_names))
                + bytes([0, key_byte])]

    def _daq_resolution_info(self, p: bytes) -> list[bytes]:
        timestamp_mode = TIMESTAMP_BYTES | (3 << 4)  # 4 bytes, unit 1 us
        return [bytes([RES, 1, MAX_ENTRY_BYTES, 1, 0, timestamp_mode])
                + struct.pack("<H", 1)]

    def _daq_event_info(self, p: bytes) -> list[bytes]:
        event = struct.unpack_from("<H", p, 2)[0]
        if event >= len(self.event_names):
            return [error("OUT_OF_RANGE")]
        self.mta, self._id_text = _ID_ADDRESS, self.event_names[event].encode()
        # DAQ direction, one list at most, the name (via UPLOAD), cycle in ms, priority 0
        return [bytes([RES, 0x04, 0xFF, len(self._id_text), self.event_cycle_ms, 6, 0])]

    # -- the DAQ side --------------------------------------------------------------------

    def event(self, channel: int, timestamp_us: int) -> list[bytes]:
        """The DTO packets of every running list on ``channel`` after a step (its time
        ``timestamp_us``), in ODT order: one sample per step."""
        self._timestamp_us = timestamp_us
        if channel == 0 and self._lockout > 0:
            self._lockout -= 1
        return self.daq.sample(channel, timestamp_us, self.memory.read)


_ID_ADDRESS = 0xFFFF0000  # GET_ID's and GET_DAQ_EVENT_INFO's text, read by UPLOAD

_HANDLERS: dict[int, Callable[[XcpSlave, bytes], list[bytes]]] = {
    0xFF: XcpSlave._connect, 0xFE: XcpSlave._disconnect, 0xFD: XcpSlave._get_status,
    0xFC: XcpSlave._synch, 0xFB: XcpSlave._comm_mode_info, 0xFA: XcpSlave._get_id,
    0xF8: XcpSlave._get_seed, 0xF7: XcpSlave._unlock, 0xF6: XcpSlave._set_mta,
    0xF5: XcpSlave._upload, 0xF4: XcpSlave._short_upload, 0xF0: XcpSlave._download,
    0xDC: XcpSlave._get_daq_clock, 0xDA: XcpSlave._daq_processor_info,
    0xD9: XcpSlave._daq_resolution_info, 0xD7: XcpSlave._daq_event_info,
}
