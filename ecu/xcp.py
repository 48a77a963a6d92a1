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
no block mode. Anything else answers ERR_CMD_UNKNOWN; a short or out-of-range command answers
the error a master expects (ERR_CMD_SYNTAX, ERR_OUT_OF_RANGE, ...), never an exception.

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

__all__ = ["ERR", "RESOURCE_CAL_PAG", "RESOURCE_DAQ", "Memory", "XcpSlave", "unlock_key",
           "xcp_secret"]

PACKET_BYTES = 8  # MAX_CTO = MAX_DTO: classic CAN
RES, ERR_PID, EV_PID = 0xFF, 0xFE, 0xFD
RESOURCE_CAL_PAG, RESOURCE_DAQ = 0x01, 0x04
_PROTOCOL_VERSION, _TRANSPORT_VERSION = 1, 1
KEY_BYTES = 6  # one UNLOCK packet: MAX_CTO - 2
SEED_BYTES = 6

#: the XCP error codes this slave answers with
ERR = {"CMD_SYNCH": 0x00, "CMD_BUSY": 0x10, "DAQ_ACTIVE": 0x11, "CMD_UNKNOWN": 0x20,
       "CMD_SYNTAX": 0x21, "OUT_OF_RANGE": 0x22, "WRITE_PROTECTED": 0x23,
       "ACCESS_DENIED": 0x24, "ACCESS_LOCKED": 0x25, "MODE_NOT_VALID": 0x27,
       "SEQUENCE": 0x29, "DAQ_CONFIG": 0x2A, "MEMORY_OVERFLOW": 0x30}

MAX_DAQ_LISTS = 4
MAX_ODTS = 16  # per list
MAX_ENTRIES = 7  # per ODT: one byte each at most fills a packet
MAX_ENTRY_BYTES = 4  # an ODT entry is 1, 2 or 4 bytes (the map's widest value)
TIMESTAMP_BYTES = 4  # DAQ timestamps: 32 bits of 1 us (the simulation time)
_DAQ_MODE_TIMESTAMP = 0x10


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
class _DaqList:
    odts: list[list[tuple[int, int]]]  # per ODT: (address, size) entries
    mode: int = 0
    event: int = 0
    prescaler: int = 1
    priority: int = 0
    selected: bool = False
    running: bool = False
    first_pid: int = 0
    countdown: int = 0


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
    daq: list[_DaqList] = field(default_factory=list)
    daq_ptr: tuple[int, int, int] | None = None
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
            return []  # a disconnected slave answers CONNECT only (XCP 1.x, 1.3.1)
        handler = _HANDLERS.get(pid)
        if handler is None:
            return [_err("CMD_UNKNOWN")]
        try:
            return handler(self, packet)
        except (struct.error, IndexError):
            return [_err("CMD_SYNTAX")]

    def _connect(self, p: bytes) -> list[bytes]:
        if len(p) < 2:
            return [_err("CMD_SYNTAX")]
        if p[1] not in (0, 1):
            return [_err("OUT_OF_RANGE")]
        if not self.connected:
            self.protected = RESOURCE_CAL_PAG | RESOURCE_DAQ
        self.connected = True
        resources = RESOURCE_CAL_PAG | RESOURCE_DAQ
        comm_mode_basic = 0x80  # Intel byte order, byte granularity, GET_COMM_MODE_INFO
        return [bytes([RES, resources, comm_mode_basic, PACKET_BYTES])
                + struct.pack("<H", PACKET_BYTES) + bytes([_PROTOCOL_VERSION,
                                                          _TRANSPORT_VERSION])]

    def _disconnect(self, p: bytes) -> list[bytes]:
        self.connected = False
        self._seed = None
        self._stop_all()
        return [bytes([RES])]

    def _get_status(self, p: bytes) -> list[bytes]:
        running = 0x40 if any(d.running for d in self.daq) else 0
        return [bytes([RES, running, self.protected, 0]) + struct.pack("<H", 0)]

    def _synch(self, p: bytes) -> list[bytes]:
        return [_err("CMD_SYNCH")]

    def _comm_mode_info(self, p: bytes) -> list[bytes]:
        return [bytes([RES, 0, 0, 0, 0, 0, 0, 0x10])]  # no block modes, no interleaving

    def _get_id(self, p: bytes) -> list[bytes]:
        id_type = p[1]
        if id_type not in (0, 1):
            return [_err("OUT_OF_RANGE")]
        self._id_text = self.ident if id_type == 1 else b"antishuffle clutch ECU"
        self.mta = _ID_ADDRESS
        return [bytes([RES, 0, 0, 0]) + struct.pack("<I", len(self._id_text))]

    def _get_seed(self, p: bytes) -> list[bytes]:
        mode, resource = p[1], p[2]
        if mode != 0 or resource not in (RESOURCE_CAL_PAG, RESOURCE_DAQ):
            return [_err("OUT_OF_RANGE")]
        if self._lockout > 0:
            return [_err("ACCESS_LOCKED")]
        if not self.protected & resource:
            return [bytes([RES, 0])]  # unprotected: a seed of length 0
        seed = self.random_bytes(SEED_BYTES)
        self._seed = (resource, seed)
        return [bytes([RES, SEED_BYTES]) + seed]

    def _unlock(self, p: bytes) -> list[bytes]:
        if self._seed is None:
            return [_err("SEQUENCE")]
        length = p[1]
        key = bytes(p[2:2 + length])
        resource, seed = self._seed
        self._seed = None
        if length != KEY_BYTES or len(key) != KEY_BYTES or not hmac.compare_digest(
                key, unlock_key(self.secret, seed, resource)):
            self.unlock_failures += 1
            self._lockout = self.lockout_events
            self.connected = False
            self._stop_all()
            return [_err("ACCESS_LOCKED")]
        self.protected &= ~resource
        return [bytes([RES, self.protected])]

    def _set_mta(self, p: bytes) -> list[bytes]:
        if p[3] != 0:
            return [_err("OUT_OF_RANGE")]  # one address extension
        self.mta = struct.unpack_from("<I", p, 4)[0]
        return [bytes([RES])]

    def _read(self, address: int, n: int) -> bytes | None:
        if _ID_ADDRESS <= address and address + n <= _ID_ADDRESS + len(self._id_text):
            off = address - _ID_ADDRESS
            return self._id_text[off:off + n]
        return self.memory.read(address, n)

    def _upload(self, p: bytes) -> list[bytes]:
        n = p[1]
        if not 1 <= n <= PACKET_BYTES - 1:
            return [_err("OUT_OF_RANGE")]
        data = self._read(self.mta, n)
        if data is None:
            return [_err("ACCESS_DENIED")]
        self.mta += n
        return [bytes([RES]) + data]

    def _short_upload(self, p: bytes) -> list[bytes]:
        n = p[1]
        if not 1 <= n <= PACKET_BYTES - 1 or p[3] != 0:
            return [_err("OUT_OF_RANGE")]
        address = struct.unpack_from("<I", p, 4)[0]
        data = self._read(address, n)
        if data is None:
            return [_err("ACCESS_DENIED")]
        self.mta = address + n
        return [bytes([RES]) + data]

    def _download(self, p: bytes) -> list[bytes]:
        if self.protected & RESOURCE_CAL_PAG:
            return [_err("ACCESS_LOCKED")]
        n = p[1]
        if not 1 <= n <= PACKET_BYTES - 2 or len(p) < 2 + n:
            return [_err("OUT_OF_RANGE")]
        code = self.memory.write(self.mta, bytes(p[2:2 + n]))
        if code:
            return [bytes([ERR_PID, code])]
        self.mta += n
        return [bytes([RES])]

    # -- DAQ configuration ---------------------------------------------------------------

    def _daq_allowed(self) -> bytes | None:
        return _err("ACCESS_LOCKED") if self.protected & RESOURCE_DAQ else None

    def _free_daq(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        self.daq, self.daq_ptr = [], None
        return [bytes([RES])]

    def _alloc_daq(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        count = struct.unpack_from("<H", p, 2)[0]
        if self.daq or any(d.running for d in self.daq):
            return [_err("SEQUENCE")]
        if count > MAX_DAQ_LISTS:
            return [_err("MEMORY_OVERFLOW")]
        self.daq = [_DaqList(odts=[]) for _ in range(count)]
        return [bytes([RES])]

    def _alloc_odt(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        lst, count = struct.unpack_from("<H", p, 2)[0], p[4]
        if lst >= len(self.daq):
            return [_err("OUT_OF_RANGE")]
        if self.daq[lst].odts:
            return [_err("SEQUENCE")]  # once per list, after ALLOC_DAQ
        if count > MAX_ODTS:
            return [_err("MEMORY_OVERFLOW")]
        self.daq[lst].odts = [[] for _ in range(count)]
        return [bytes([RES])]

    def _alloc_odt_entry(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        lst, odt, count = struct.unpack_from("<H", p, 2)[0], p[4], p[5]
        if lst >= len(self.daq) or odt >= len(self.daq[lst].odts):
            return [_err("OUT_OF_RANGE")]
        if count > MAX_ENTRIES:
            return [_err("MEMORY_OVERFLOW")]
        self.daq[lst].odts[odt] = [(0, 0)] * count
        return [bytes([RES])]

    def _set_daq_ptr(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        lst, odt, entry = struct.unpack_from("<H", p, 2)[0], p[4], p[5]
        if lst >= len(self.daq) or odt >= len(self.daq[lst].odts) \
                or entry >= len(self.daq[lst].odts[odt]):
            return [_err("OUT_OF_RANGE")]
        if self.daq[lst].running:
            return [_err("DAQ_ACTIVE")]
        self.daq_ptr = (lst, odt, entry)
        return [bytes([RES])]

    def _write_daq(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        if self.daq_ptr is None:
            return [_err("SEQUENCE")]
        bit_offset, size, ext = p[1], p[2], p[3]
        address = struct.unpack_from("<I", p, 4)[0]
        lst, odt, entry = self.daq_ptr
        entries = self.daq[lst].odts[odt]
        if bit_offset != 0xFF or ext != 0 or size not in (1, 2, 4):
            return [_err("OUT_OF_RANGE")]
        if self.memory.read(address, size) is None:
            return [_err("ACCESS_DENIED")]
        if sum(s for _, s in entries[:entry]) + size > PACKET_BYTES - 1:
            return [_err("DAQ_CONFIG")]  # (a timestamp's room is checked at the start)
        entries[entry] = (address, size)
        self.daq_ptr = (lst, odt, entry + 1) if entry + 1 < len(entries) else None
        return [bytes([RES])]

    def _set_daq_list_mode(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        mode, lst = p[1], struct.unpack_from("<H", p, 2)[0]
        event, prescaler, priority = struct.unpack_from("<H", p, 4)[0], p[6], p[7]
        if lst >= len(self.daq) or event >= len(self.event_names) or prescaler < 1:
            return [_err("OUT_OF_RANGE")]
        if mode & ~(_DAQ_MODE_TIMESTAMP | 0x02):  # timestamps; DIRECTION DAQ only
            return [_err("MODE_NOT_VALID")]
        d = self.daq[lst]
        d.mode, d.event, d.prescaler, d.priority = mode, event, prescaler, priority
        return [bytes([RES])]

    def _get_daq_list_mode(self, p: bytes) -> list[bytes]:
        lst = struct.unpack_from("<H", p, 2)[0]
        if lst >= len(self.daq):
            return [_err("OUT_OF_RANGE")]
        d = self.daq[lst]
        status = (0x40 if d.running else 0) | (0x01 if d.selected else 0) | d.mode
        return [bytes([RES, status, 0, 0]) + struct.pack("<H", d.event)
                + bytes([d.prescaler, d.priority])]

    def _start_stop_daq_list(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        mode, lst = p[1], struct.unpack_from("<H", p, 2)[0]
        if lst >= len(self.daq) or mode > 2:
            return [_err("OUT_OF_RANGE")]
        d = self.daq[lst]
        if not d.odts or any((0, 0) in odt or not odt for odt in d.odts) or (
                d.mode & _DAQ_MODE_TIMESTAMP and sum(s for _, s in d.odts[0])
                > PACKET_BYTES - 1 - TIMESTAMP_BYTES):
            return [_err("DAQ_CONFIG")]  # unset entries, or no room for the timestamp
        d.first_pid = sum(len(x.odts) for x in self.daq[:lst])
        if mode == 0:
            d.running = False
        elif mode == 1:
            d.running, d.countdown = True, 0
        else:
            d.selected = True
        return [bytes([RES, d.first_pid])]

    def _start_stop_synch(self, p: bytes) -> list[bytes]:
        if (e := self._daq_allowed()) is not None:
            return [e]
        mode = p[1]
        if mode > 2:
            return [_err("OUT_OF_RANGE")]
        if mode == 0:
            self._stop_all()
        for d in self.daq:
            if d.selected:
                d.running, d.selected, d.countdown = mode == 1, False, 0
        return [bytes([RES])]

    def _stop_all(self) -> None:
        for d in self.daq:
            d.running = d.selected = False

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
            return [_err("OUT_OF_RANGE")]
        self.mta, self._id_text = _ID_ADDRESS, self.event_names[event].encode()
        # DAQ direction, one list at most, the name (via UPLOAD), cycle in ms, priority 0
        return [bytes([RES, 0x04, 0xFF, len(self._id_text), self.event_cycle_ms, 6, 0])]

    # -- the DAQ side --------------------------------------------------------------------

    def event(self, channel: int, timestamp_us: int) -> list[bytes]:
        """The DTO packets of every running list on ``channel`` after a step (its time
        ``timestamp_us``, the simulation's), in ODT order; one sample per step."""
        self._timestamp_us = timestamp_us
        if channel == 0 and self._lockout > 0:
            self._lockout -= 1
        out = []
        for d in self.daq:
            if not d.running or d.event != channel:
                continue
            if d.countdown > 0:
                d.countdown -= 1
                continue
            d.countdown = d.prescaler - 1
            for i, odt in enumerate(d.odts):
                packet = bytearray([d.first_pid + i])
                if i == 0 and d.mode & _DAQ_MODE_TIMESTAMP:
                    packet += struct.pack("<I", timestamp_us & 0xFFFFFFFF)
                for address, size in odt:
                    packet += self.memory.read(address, size) or bytes(size)
                out.append(bytes(packet))
        return out


def _err(name: str) -> bytes:
    return bytes([ERR_PID, ERR[name]])


_ID_ADDRESS = 0xFFFF0000  # GET_ID's and GET_DAQ_EVENT_INFO's text, read by UPLOAD

_HANDLERS: dict[int, Callable[[XcpSlave, bytes], list[bytes]]] = {
    0xFF: XcpSlave._connect, 0xFE: XcpSlave._disconnect, 0xFD: XcpSlave._get_status,
    0xFC: XcpSlave._synch, 0xFB: XcpSlave._comm_mode_info, 0xFA: XcpSlave._get_id,
    0xF8: XcpSlave._get_seed, 0xF7: XcpSlave._unlock, 0xF6: XcpSlave._set_mta,
    0xF5: XcpSlave._upload, 0xF4: XcpSlave._short_upload, 0xF0: XcpSlave._download,
    0xD6: XcpSlave._free_daq, 0xD5: XcpSlave._alloc_daq, 0xD4: XcpSlave._alloc_odt,
    0xD3: XcpSlave._alloc_odt_entry, 0xE2: XcpSlave._set_daq_ptr, 0xE1: XcpSlave._write_daq,
    0xE0: XcpSlave._set_daq_list_mode, 0xDF: XcpSlave._get_daq_list_mode,
    0xDE: XcpSlave._start_stop_daq_list, 0xDD: XcpSlave._start_stop_synch,
    0xDC: XcpSlave._get_daq_clock, 0xDA: XcpSlave._daq_processor_info,
    0xD9: XcpSlave._daq_resolution_info, 0xD7: XcpSlave._daq_event_info,
}
