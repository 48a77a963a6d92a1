"""Worst-case bus load of the network at its designed cycle times.

Frame length with worst-case bit stuffing for classic CAN (Davis, Burns, Bril & Lukkien 2007):
``8n + g + 13 + floor((g + 8n - 1) / 4)`` bits, with ``g = 34`` for 11-bit identifiers and
``n`` data bytes; the 13 include the 3-bit interframe space. Event frames (the harness sync)
are counted at their declared cycle, as in lock-step where they go out once per ECU period.
"""

from __future__ import annotations

from dataclasses import dataclass

from dbc.network import Network

__all__ = ["BusLoad", "bus_load", "frame_bits_worst_case"]

_G_STANDARD = 34


def frame_bits_worst_case(data_bytes: int) -> int:
    """Bits on the wire of one standard-ID classic frame, worst-case stuffing, with IFS."""
    n8 = 8 * data_bytes
    return n8 + _G_STANDARD + 13 + (_G_STANDARD + n8 - 1) // 4


@dataclass(frozen=True)
class BusLoad:
    bitrate_bit_s: int
    per_message: dict[str, float]  # fraction of the bus per message
    total: float


def bus_load(network: Network, bitrate_bit_s: int | None = None) -> BusLoad:
    """Load of every cyclic message at its ``GenMsgCycleTime``."""
    if bitrate_bit_s is None:
        bitrate_bit_s = network.bitrate_bit_s
    per = {}
    for spec in network.messages.values():
        if spec.cycle_s > 0:
            per[spec.name] = frame_bits_worst_case(spec.length) / spec.cycle_s / bitrate_bit_s
    return BusLoad(bitrate_bit_s, per, sum(per.values()))
