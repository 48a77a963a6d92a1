"""What the live page has not drawn yet: decoded signals and per-message statistics, bounded.

Pure and thread-safe: the bus listener adds every decoded frame, each page's periodic callback
reads what arrived since its own cursor. At most ``maxlen`` samples are kept: a page that falls
behind loses the oldest, never the listener (nor the run, which does not know the feed
exists).
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import deque
from dataclasses import dataclass

__all__ = ["LiveFeed", "MessageTally"]

_ERROR_FIELDS = {"e2e": "e2e_errors", "intrusion": "intrusions"}


@dataclass
class MessageTally:
    """One message's counts since the feed started (times in s on the feed's clock)."""

    count: int = 0
    last_s: float | None = None
    gaps: int = 0  # gaps measured (count - 1 once two frames arrived)
    gap_mean_s: float = 0.0
    gap_m2: float = 0.0  # Welford's sum of squares, for the jitter
    e2e_errors: int = 0
    intrusions: int = 0

    def add_frame(self, t_s: float) -> None:
        if self.last_s is not None:
            gap = t_s - self.last_s
            self.gaps += 1
            delta = gap - self.gap_mean_s
            self.gap_mean_s += delta / self.gaps
            self.gap_m2 += delta * (gap - self.gap_mean_s)
        self.count += 1
        self.last_s = t_s

    @property
    def cycle_ms(self) -> float | None:
        return 1000.0 * self.gap_mean_s if self.gaps else None

    @property
    def jitter_ms(self) -> float | None:
        """Standard deviation of the gaps between frames."""
        return 1000.0 * math.sqrt(self.gap_m2 / self.gaps) if self.gaps > 1 else None


class LiveFeed:
    """A bounded log of decoded samples (``"MESSAGE.Signal"`` names), each with a sequence
    number, and per-message tallies. Every reader keeps its own cursor (:meth:`since`), so
    several pages read the same samples; one that falls more than ``maxlen`` samples behind
    loses the oldest (counted), never the listener."""

    def __init__(self, maxlen: int = 200_000) -> None:
        self._ring: deque[tuple[str, float, float]] = deque(maxlen=maxlen)
        self._last = 0  # sequence number of the newest sample (the first is 1)
        self.tallies: dict[str, MessageTally] = {}
        self._lock = threading.Lock()

    def add(self, t_s: float, message: str, values: dict[str, float],
            bus_s: float | None = None, plot: bool = True, count: bool = True) -> None:
        """One decoded frame of ``message`` at ``t_s`` (simulation time when known); its
        cycle and jitter on ``bus_s`` (the bus's clock, as ``hil decode`` counts them; the
        simulation time if None); with ``plot`` False it is counted only, with ``count``
        False drawn only (a frame counted when it arrived, drawn once its time is known)."""
        with self._lock:
            if count:
                self.tallies.setdefault(message, MessageTally()).add_frame(
                    t_s if bus_s is None else bus_s)
            if not plot:
                return
            for sig, val in values.items():
                self._ring.append((f"{message}.{sig}", t_s, float(val)))
                self._last += 1

    def count_error(self, message: str, kind: str) -> None:
        """An ``e2e`` or ``intrusion`` event on ``message`` (no SecOC: the viewer has no key,
        the page shows the ECU's own counters)."""
        field_name = _ERROR_FIELDS[kind]
        with self._lock:
            tally = self.tallies.setdefault(message, MessageTally())
            setattr(tally, field_name, getattr(tally, field_name) + 1)

    def since(self, cursor: int) -> tuple[dict[str, tuple[list[float], list[float]]], int, int]:
        """(every signal's new (times, values), the new cursor, samples lost) after
        ``cursor`` (0: from the oldest kept)."""
        with self._lock:
            last = self._last
            wanted = max(0, last - cursor)
            kept = min(wanted, len(self._ring))
            newest = list(itertools.islice(reversed(self._ring), kept))  # newest first
        lost = wanted - kept
        out: dict[str, tuple[list[float], list[float]]] = {}
        for key, t, v in reversed(newest):
            ts, vs = out.setdefault(key, ([], []))
            ts.append(t)
            vs.append(v)
        return out, last, lost

    def snapshot(self) -> dict[str, MessageTally]:
        """A copy of the tallies."""
        with self._lock:
            return {k: MessageTally(**vars(t)) for k, t in self.tallies.items()}
