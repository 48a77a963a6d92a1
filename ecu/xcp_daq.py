"""XCP dynamic DAQ: the lists a master allocates and fills, and the DTO packets they give after
each ECU step. Pure, like the slave that owns it (``ecu.xcp``): the commands' packets in, the
responses out; the samples read through the memory's ``read``.

Absolute ODT numbers as packet identifiers (the first list's ODTs 0.., the next list's after
them), ODT entries of 1, 2 or 4 bytes, an optional 4-byte timestamp (1 us ticks) at the start
of a list's first ODT, a prescaler per list.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from ecu.xcp_codes import PACKET_BYTES, RES, error

__all__ = ["DAQ_COMMANDS", "MAX_DAQ_LISTS", "MAX_ENTRY_BYTES", "TIMESTAMP_BYTES", "DaqLists"]

MAX_DAQ_LISTS = 4
MAX_ODTS = 16  # per list
MAX_ENTRIES = 7  # per ODT: one byte each at most fills a packet
MAX_ENTRY_BYTES = 4  # an ODT entry is 1, 2 or 4 bytes (the map's widest value)
TIMESTAMP_BYTES = 4  # DAQ timestamps: 32 bits of 1 us (the step's time)
_MODE_TIMESTAMP = 0x10
_OK = [bytes([RES])]


@dataclass
class _List:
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
class DaqLists:
    """The DAQ lists of one slave; ``events``: how many event channels it has."""

    events: int = 1
    lists: list[_List] = field(default_factory=list)
    ptr: tuple[int, int, int] | None = None  # SET_DAQ_PTR: (list, ODT, entry)

    @property
    def running(self) -> bool:
        return any(d.running for d in self.lists)

    def stop_all(self) -> None:
        for d in self.lists:
            d.running = d.selected = False

    def command(self, packet: bytes, read: Callable[[int, int], bytes | None]) -> list[bytes]:
        """One DAQ command (a PID of :data:`DAQ_COMMANDS`)."""
        return _HANDLERS[packet[0]](self, packet, read)

    def _free(self, p: bytes, read: Callable) -> list[bytes]:
        self.lists, self.ptr = [], None
        return _OK

    def _alloc(self, p: bytes, read: Callable) -> list[bytes]:
        count = struct.unpack_from("<H", p, 2)[0]
        if self.lists:
            return [error("SEQUENCE")]  # FREE_DAQ first
        if count > MAX_DAQ_LISTS:
            return [error("MEMORY_OVERFLOW")]
        self.lists = [_List(odts=[]) for _ in range(count)]
        return _OK

    def _alloc_odt(self, p: bytes, read: Callable) -> list[bytes]:
        lst, count = struct.unpack_from("<H", p, 2)[0], p[4]
        if lst >= len(self.lists):
            return [error("OUT_OF_RANGE")]
        if self.lists[lst].odts:
            return [error("SEQUENCE")]  # once per list, after ALLOC_DAQ
        if count > MAX_ODTS:
            return [error("MEMORY_OVERFLOW")]
        self.lists[lst].odts = [[] for _ in range(count)]
        return _OK

    def _alloc_entries(self, p: bytes, read: Callable) -> list[bytes]:
        lst, odt, count = struct.unpack_from("<H", p, 2)[0], p[4], p[5]
        if lst >= len(self.lists) or odt >= len(self.lists[lst].odts):
            return [error("OUT_OF_RANGE")]
        if count > MAX_ENTRIES:
            return [error("MEMORY_OVERFLOW")]
        self.lists[lst].odts[odt] = [(0, 0)] * count
        return _OK

    def _set_ptr(self, p: bytes, read: Callable) -> list[bytes]:
        lst, odt, entry = struct.unpack_from("<H", p, 2)[0], p[4], p[5]
        if lst >= len(self.lists) or odt >= len(self.lists[lst].odts) \
                or entry >= len(self.lists[lst].odts[odt]):
            return [error("OUT_OF_RANGE")]
        if self.lists[lst].running:
            return [error("DAQ_ACTIVE")]
        self.ptr = (lst, odt, entry)
        return _OK

    def _write(self, p: bytes, read: Callable) -> list[bytes]:
        if self.ptr is None:
            return [error("SEQUENCE")]
        bit_offset, size, ext = p[1], p[2], p[3]
        address = struct.unpack_from("<I", p, 4)[0]
        lst, odt, entry = self.ptr
        entries = self.lists[lst].odts[odt]
        if bit_offset != 0xFF or ext != 0 or size not in (1, 2, 4):
            return [error("OUT_OF_RANGE")]
        if read(address, size) is None:
            return [error("ACCESS_DENIED")]
        if sum(s for _, s in entries[:entry]) + size > PACKET_BYTES - 1:
            return [error("DAQ_CONFIG")]  # (a timestamp's room is checked at the start)
        entries[entry] = (address, size)
        self.ptr = (lst, odt, entry + 1) if entry + 1 < len(entries) else None
        return _OK

    def _set_mode(self, p: bytes, read: Callable) -> list[bytes]:
        mode, lst = p[1], struct.unpack_from("<H", p, 2)[0]
        event, prescaler, priority = struct.unpack_from("<H", p, 4)[0], p[6], p[7]
        if lst >= len(self.lists) or event >= self.events or prescaler < 1:
            return [error("OUT_OF_RANGE")]
        if mode & ~(_MODE_TIMESTAMP | 0x02):  # timestamps; DIRECTION DAQ only
            return [error("MODE_NOT_VALID")]
        d = self.lists[lst]
        d.mode, d.event, d.prescaler, d.priority = mode, event, prescaler, priority
        return _OK

    def _get_mode(self, p: bytes, read: Callable) -> list[bytes]:
        lst = struct.unpack_from("<H", p, 2)[0]
        if lst >= len(self.lists):
            return [error("OUT_OF_RANGE")]
        d = self.lists[lst]
        status = (0x40 if d.running else 0) | (0x01 if d.selected else 0) | d.mode
        return [bytes([RES, status, 0, 0]) + struct.pack("<H", d.event)
                + bytes([d.prescaler, d.priority])]

    def _start_stop_list(self, p: bytes, read: Callable) -> list[bytes]:
        mode, lst = p[1], struct.unpack_from("<H", p, 2)[0]
        if lst >= len(self.lists) or mode > 2:
            return [error("OUT_OF_RANGE")]
        d = self.lists[lst]
        if not d.odts or any((0, 0) in odt or not odt for odt in d.odts) or (
                d.mode & _MODE_TIMESTAMP and sum(s for _, s in d.odts[0])
                > PACKET_BYTES - 1 - TIMESTAMP_BYTES):
            return [error("DAQ_CONFIG")]  # unset entries, or no room for the timestamp
        d.first_pid = sum(len(x.odts) for x in self.lists[:lst])
        if mode == 0:
            d.running = False
        elif mode == 1:
            d.running, d.countdown = True, 0
        else:
            d.selected = True
        return [bytes([RES, d.first_pid])]

    def _start_stop_synch(self, p: bytes, read: Callable) -> list[bytes]:
        mode = p[1]
        if mode > 2:
            return [error("OUT_OF_RANGE")]
        if mode == 0:
            self.stop_all()
        for d in self.lists:
            if d.selected:
                d.running, d.selected, d.countdown = mode == 1, False, 0
        return _OK

    def sample(self, channel: int, timestamp_us: int,
               read: Callable[[int, int], bytes | None]) -> list[bytes]:
        """The DTO packets of every running list on ``channel``, in ODT order."""
        out = []
        for d in self.lists:
            if not d.running or d.event != channel:
                continue
            if d.countdown > 0:
                d.countdown -= 1
                continue
            d.countdown = d.prescaler - 1
            for i, odt in enumerate(d.odts):
                packet = bytearray([d.first_pid + i])
                if i == 0 and d.mode & _MODE_TIMESTAMP:
                    packet += struct.pack("<I", timestamp_us & 0xFFFFFFFF)
                for address, size in odt:
                    packet += read(address, size) or bytes(size)
                out.append(bytes(packet))
        return out


_HANDLERS: dict[int, Callable[[DaqLists, bytes, Callable], list[bytes]]] = {
    0xD6: DaqLists._free, 0xD5: DaqLists._alloc, 0xD4: DaqLists._alloc_odt,
    0xD3: DaqLists._alloc_entries, 0xE2: DaqLists._set_ptr, 0xE1: DaqLists._write,
    0xE0: DaqLists._set_mode, 0xDF: DaqLists._get_mode, 0xDE: DaqLists._start_stop_list,
    0xDD: DaqLists._start_stop_synch,
}
#: the DAQ configuration commands, by PID (all but GET_DAQ_LIST_MODE need DAQ unlocked)
DAQ_COMMANDS = frozenset(_HANDLERS)
