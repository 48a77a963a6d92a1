"""Lock-step logs on the bus's own clock, so any tool reads them at the DBC's cycle times.

A lock-step run goes as fast as the machine allows (5 s of S1 in 0.2-0.4 s of wall time), so
the wall-clock timestamps python-can gives its frames compress time: `cantools plot` and
`can.player` would show a 380 % bus load and 9.5 ms cycles with 2.5 ms of jitter. The harness
knows each frame's period: the plant sends a period's sensor frames, then ``HARNESS_SYNC``
(step k), the ECU answers with its frames and ``HARNESS_SYNC_ACK``. :class:`BusTimeStamper`
sits between the bus and the log writers, holds the frames that arrive after an ack until the
next sync says which period they open, and stamps every frame with

    start + k * period + its place in the period's burst at the DBC's bit rate

(worst-case stuffed frame lengths, :func:`dbc.busload.frame_bits_worst_case`), so frames
follow each other as on a real bus. ``k`` counts the pre-roll too: log time 0 is the
pre-roll's first period, as in a real-time log, and the scenario starts at pre-roll x period.
Real-time logs keep their wall-clock timestamps.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence

import can

from dbc.busload import frame_bits_worst_case
from dbc.contract import SYNC_END_OF_RUN, SYNC_PROBE
from dbc.network import Network

__all__ = ["BusTimeStamper"]


class BusTimeStamper(can.Listener):
    """Forwards every frame to ``targets`` (log writers) with its bus-time timestamp."""

    def __init__(self, targets: Sequence[can.Listener], net: Network, period_s: float,
                 start_s: float | None = None) -> None:
        self.targets = list(targets)
        self.period_s = period_s
        self.start_s = time.time() if start_s is None else start_s
        self.bit_s = 1.0 / net.bitrate_bit_s
        self._sync_id = net.spec("HARNESS_SYNC").frame_id
        self._sync_packer = net.packers[self._sync_id]
        self._sync_len = net.spec("HARNESS_SYNC").length
        self._ack_id = net.spec("HARNESS_SYNC_ACK").frame_id
        self._held: list[can.Message] = []
        self._holding = True  # frames after an ack open the next period: wait for its sync
        self._index = -1  # the latest period
        self._free_s = self.start_s  # when the bus is next free

    def on_message_received(self, msg: can.Message) -> None:
        aid = msg.arbitration_id
        if aid == self._sync_id and len(msg.data) == self._sync_len:
            step = self._sync_packer.unpack(bytes(msg.data))["SyncStep"]
            if step != SYNC_PROBE:
                self._index = self._index + 1 if step == SYNC_END_OF_RUN else step
                self._holding = False
                self._release()
        if self._holding:
            self._held.append(msg)
            return
        self._emit(msg)
        if aid == self._ack_id:
            self._holding = True

    def stop(self) -> None:
        """Write what is held (the run ended between an ack and a sync), then stop the
        writers."""
        self._release()
        for target in self.targets:
            target.stop()

    def _release(self) -> None:
        held, self._held = self._held, []
        for msg in held:
            self._emit(msg)

    def _emit(self, msg: can.Message) -> None:
        period_start = self.start_s + max(self._index, 0) * self.period_s
        stamp = max(period_start, self._free_s)
        self._free_s = stamp + frame_bits_worst_case(len(msg.data)) * self.bit_s
        out = copy.copy(msg)  # the other listeners keep the frame as received
        out.timestamp = stamp
        for target in self.targets:
            target.on_message_received(out)
