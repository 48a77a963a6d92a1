"""A tab's pace: the server sends the next update only once the browser has drawn the last.

Bokeh's server pushes whatever a periodic callback changes whether or not the browser has
drawn the previous push, and has no flow control of its own. A tab that draws slower than
:data:`hil.live.page.UPDATE_MS` (a busy machine: headless Chromium needs about a core for the
seven panels at 10 updates/s) then queues pushes, and every call into the page waits behind
the queue: a WebDriver call took 13 s during a 10 s real-time run beside two busy loops on a
2-core machine, and the page drew nothing until the run had ended. So the page echoes each
push's number back after the browser's next paint (an animation frame), and a push waits for
the echoes (two may be on their way): a slow tab gets fewer, larger updates (the feed keeps
what it has not drawn) and stays current. Pure: the page gives the clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["IN_FLIGHT", "STALL_S", "Pacer"]

#: pushes a tab may not have drawn yet: two, so the next update is on its way while the browser
#: draws the last (one in flight halved the rate of a tab that drew in time: 6 updates/s)
IN_FLIGHT = 2
#: seconds a push waits for its echo before the next goes anyway: a tab that does not paint
#: (a hidden one gets no animation frames) still gets its status line every 2 s
STALL_S = 2.0


@dataclass
class Pacer:
    """Pushes sent and drawn for one tab."""

    stall_s: float = STALL_S
    in_flight: int = IN_FLIGHT
    pushed: int = 0
    drawn: int = 0
    pushed_at_s: float = -math.inf  # the clock's time of the last push

    def due(self, now_s: float) -> bool:
        """May the next update go at ``now_s``: fewer than ``in_flight`` are not drawn yet,
        or the last waited ``stall_s``."""
        return (self.pushed - self.drawn < self.in_flight
                or now_s - self.pushed_at_s >= self.stall_s)

    def push(self, now_s: float) -> int:
        """An update goes at ``now_s``: its number, for the browser to echo."""
        self.pushed += 1
        self.pushed_at_s = now_s
        return self.pushed

    def echo(self, number: object) -> None:
        """The browser drew push ``number``. An echo that is no push number (a stale one, or
        anything a client sends) never lets the next update go early."""
        if isinstance(number, bool) or not isinstance(number, int | float):
            return
        if math.isfinite(number) and number == int(number) and self.drawn < number <= self.pushed:
            self.drawn = int(number)
