"""Keyless intrusion detection on the receive side: injected frames give themselves away.

SecOC stops a forger who lacks the key; this catches one who only adds frames, with or without
it, as a real gateway's IDS does, from two facts a genuine periodic sender never breaks:

* **Rate.** Over the last ``window_periods`` task periods a message arrives at most once per
  DBC cycle, plus ``slack`` frames for a receiver that was late to read (a host stall queues
  a few). More is an injection: the forger's frames come on top of the genuine ones.
* **Sequence.** Its alive counter (E2E Profile 1, modulo 15) steps forward by 1, or by a few
  when frames are lost. A counter that repeats or runs backwards means a second source is
  interleaving with the first (the forged "counter + 1, + 2" after each genuine frame makes
  the next genuine frame run backwards). After a silence of ``resync_cycles`` any counter is
  accepted: the sender may have restarted.

An event makes the message suspect for ``hold_periods`` (the node treats its input as
invalid: the ECU goes to FAULT, no intervention, full clamp). Harness frames and frames
without a cycle are not watched. Time is the caller's: one :meth:`end_period` per task period.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from dbc.e2e import COUNTER_MODULO, crc8_p01
from dbc.network import MessageSpec

__all__ = ["IntrusionDetector", "IntrusionStats"]


@dataclass
class IntrusionStats:
    events: int = 0  # rate and sequence events together
    rate: int = 0
    sequence: int = 0
    by_message: dict[str, int] = field(default_factory=dict)


@dataclass
class _Watch:
    spec: MessageSpec
    allowed: int  # frames allowed in the window
    counts: deque[int]  # frames per period, newest last
    resync_periods: int  # silent this long, the sender may have restarted
    last_counter: int | None = None
    silent_periods: int = 0  # periods since the last CRC-valid frame
    hold: int = 0  # periods left as suspect


class IntrusionDetector:
    """Watches the periodic, E2E-protected messages ``specs`` of one receiver."""

    def __init__(self, specs: Iterable[MessageSpec], period_s: float, *,
                 window_periods: int = 10, slack: int = 3, hold_periods: int = 50,
                 resync_cycles: int = 7) -> None:
        self.stats = IntrusionStats()
        self.hold_periods = hold_periods
        self._watch: dict[int, _Watch] = {}
        for spec in specs:
            if spec.harness or spec.cycle_s <= 0.0 or spec.e2e is None:
                continue
            per_period = period_s / spec.cycle_s
            allowed = int(window_periods * per_period + 0.999) + slack
            self._watch[spec.frame_id] = _Watch(
                spec, allowed, deque([0] * window_periods, maxlen=window_periods),
                int(resync_cycles * spec.cycle_s / period_s))

    def on_frame(self, frame_id: int, data: bytes) -> None:
        """A frame arrived (before any other check)."""
        w = self._watch.get(frame_id)
        if w is None:
            return
        w.counts[-1] += 1
        if sum(w.counts) > w.allowed:
            w.counts[-1] = 0  # one event per excess, not one per frame after it
            self._event(w, "rate")
        e2e = w.spec.e2e
        assert e2e is not None
        if len(data) != e2e.length or data[0] != crc8_p01(e2e.data_id,
                                                          bytes(data[1:e2e.covered or len(data)])):
            return  # a corrupt frame is E2E's business, not evidence of a second sender
        counter = data[1] & 0x0F
        last, w.last_counter = w.last_counter, counter
        resync = w.silent_periods >= w.resync_periods
        w.silent_periods = 0
        if last is None or resync:
            return
        delta = (counter - last) % COUNTER_MODULO
        if delta == 0 or delta > COUNTER_MODULO // 2:
            self._event(w, "sequence")

    def end_period(self) -> None:
        """Close one task period: the rate window moves on, holds count down."""
        for w in self._watch.values():
            w.counts.append(0)
            w.silent_periods += 1
            if w.hold:
                w.hold -= 1

    def suspect(self, frame_id: int) -> bool:
        """The message had an intrusion event within the last ``hold_periods``."""
        w = self._watch.get(frame_id)
        return w is not None and w.hold > 0

    def _event(self, w: _Watch, kind: str) -> None:
        w.hold = self.hold_periods
        st = self.stats
        st.events += 1
        setattr(st, kind, getattr(st, kind) + 1)
        st.by_message[w.spec.name] = st.by_message.get(w.spec.name, 0) + 1
