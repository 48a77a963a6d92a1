"""Raw signal values to payload bytes and back, precompiled from cantools' layout of each frame.

cantools' ``Message.encode``/``decode`` is general (scaling, choices, multiplexing, both byte
orders, floats) and costs 2.0 / 1.35 us per frame here; nodes exchange ~9 frames per 10 ms
period, so in lock-step it was a sixth of the rig's time. Every frame of ``powertrain.dbc`` is
plain integers in Intel order, so a frame is one little-endian integer with each signal at its
start bit: :class:`IntelPacker` packs and unpacks that with shifts and masks (opendbc's
CANPacker/CANParser do the same from the DBC in C). The layout is cantools' (start bit,
length, signedness of each signal as cantools parsed them); any frame it cannot express
(big-endian, float or multiplexed signals) falls back to cantools itself
(:class:`CantoolsPacker`). The tests check both give cantools' bytes and values.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from cantools.database.can import Message

__all__ = ["CantoolsPacker", "IntelPacker", "Packer", "packer_for"]


class Packer(Protocol):
    def pack(self, raw: Mapping[str, int]) -> bytes:
        """The payload; signals missing from ``raw`` are 0, values are masked to their field."""

    def unpack(self, data: bytes) -> dict[str, int]:
        """Every signal's raw value from a payload of the frame's length."""


class IntelPacker:
    """Integer signals in Intel (little-endian) order, no multiplexing."""

    def __init__(self, msg: Message) -> None:
        self.length = msg.length
        # name, start bit, field mask, sign bit (0 if unsigned)
        self.fields = tuple((s.name, s.start, (1 << s.length) - 1,
                             (1 << (s.length - 1)) if s.is_signed else 0) for s in msg.signals)

    @staticmethod
    def supports(msg: Message) -> bool:
        return not msg.is_multiplexed() and not msg.is_container and all(
            s.byte_order == "little_endian" and not s.is_float for s in msg.signals)

    def pack(self, raw: Mapping[str, int]) -> bytes:
        word = 0
        get = raw.get
        for name, start, mask, _ in self.fields:
            word |= (get(name, 0) & mask) << start
        return word.to_bytes(self.length, "little")

    def unpack(self, data: bytes) -> dict[str, int]:
        word = int.from_bytes(data[:self.length], "little")
        out = {}
        for name, start, mask, sign in self.fields:
            value = (word >> start) & mask
            out[name] = value - (value & sign) * 2 if sign else value
        return out


class CantoolsPacker:
    """Any frame, through cantools (raw values, no scaling)."""

    def __init__(self, msg: Message) -> None:
        self.msg = msg

    def pack(self, raw: Mapping[str, int]) -> bytes:
        values = {s.name: raw.get(s.name, 0) for s in self.msg.signals}
        return self.msg.encode(values, scaling=False, strict=False)

    def unpack(self, data: bytes) -> dict[str, int]:
        decoded = self.msg.decode(bytes(data), scaling=False, decode_choices=False)
        return {k: int(v) for k, v in decoded.items()}  # type: ignore[union-attr,arg-type]


def packer_for(msg: Message) -> Packer:
    """The fastest packer that reproduces cantools for ``msg``."""
    return IntelPacker(msg) if IntelPacker.supports(msg) else CantoolsPacker(msg)
