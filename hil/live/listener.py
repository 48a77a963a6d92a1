"""The live view's ear on the bus: every frame decoded with the DBC into a :class:`LiveFeed`.

Simulation time is the latest ``HARNESS_SYNC``'s ``SimTime`` plus the bus time since it (as
``hil decode`` times a log), so the page and the decoded log agree; on a bus without syncs it
is the time since the first frame. The pre-roll (syncs at ``SimTime`` 0, before the scenario
starts) is counted, not drawn: its length is only known when it ends (the scenario's first
period, whose sync also says 0, with it). E2E is checked per
message; the keyless intrusion detector (:mod:`dbc.ids`) watches the alive counters (a
second sender interleaving), one period per 10 ms of bus time or per sync in lock-step
(``periods="sync"``: there the bus runs faster than real time, one sync a period). An
``EndOfRun`` sync or the bus failing is recorded, never raised: a listener on a bus never
crashes on a frame.
"""

from __future__ import annotations

from collections import deque
from typing import Any, cast

import can

from dbc.contract import SYNC_END_OF_RUN
from dbc.e2e import E2EChecker, E2EStatus
from dbc.ids import IntrusionDetector
from dbc.network import Network
from hil.live.feed import LiveFeed

__all__ = ["BusFeed", "all_signals"]

_SYNC = "HARNESS_SYNC"
_PERIOD_S = 0.010  # the ECU's task period: the intrusion detector's clock without syncs
_NO_RATE_EVENTS = 1 << 30  # the rate check's slack (frames): never reached
_SYNC_WAIT_S = 2.0  # bus time a listener waits for a first sync (the rig's start-up: < 1 s)
_HELD_MAX = 20_000  # frames held meanwhile (2 s of this DBC's ~1200 frames/s, and margin)


def all_signals(net: Network) -> tuple[str, ...]:
    """Every ``MESSAGE.Signal`` of the DBC (what the page can pick from)."""
    return tuple(f"{m.name}.{s.name}" for m in net.db.messages for s in m.signals)


class BusFeed(can.Listener):
    """Decode, check and feed; ``state`` is ``live``, ``ended`` (EndOfRun seen) or ``gone``
    (the bus failed: ``error`` says how)."""

    def __init__(self, net: Network, feed: LiveFeed, periods: str = "time",
                 harness: bool = False) -> None:
        """``harness``: the bus of a run (``hil run --live``), whose syncs will come: frames
        before the first are counted, not drawn (a node's start-up, off the run's clock)."""
        self.harness = harness
        if periods not in ("time", "sync"):
            raise ValueError(f"periods {periods!r}: expected time or sync")
        self.periods = periods
        self.net, self.feed = net, feed
        self.checkers = {s.frame_id: E2EChecker(s.e2e) for s in net.messages.values() if s.e2e}
        # sequence events only: a rate event needs the receiver's real-time clock, and this
        # listener is no real-time process (its frames arrive in bursts when the page draws)
        self.ids = IntrusionDetector(net.messages.values(), _PERIOD_S, slack=_NO_RATE_EVENTS)
        self.state = "waiting"
        self.error: str | None = None
        self.frames = 0
        self.sim_s: float | None = None  # simulation time of the newest frame
        self._sync_sim_s: float | None = None
        self._sync_at_s = 0.0
        self._first_s: float | None = None
        self._next_period_s: float | None = None
        self._ids_seen = 0
        self._held: deque[tuple[float, str, dict[str, float]]] = deque(maxlen=_HELD_MAX)
        self._no_syncs = False  # no sync came within _SYNC_WAIT_S: bus time throughout

    def on_message_received(self, msg: can.Message) -> None:
        try:
            self._frame(msg)
        except Exception as exc:  # noqa: BLE001 - a bad frame is counted, never fatal
            self.feed.count_error("(undecodable)", "e2e")
            self.error = f"last bad frame: {exc}"

    def on_error(self, exc: Exception) -> None:
        self.state = "gone"
        self.error = str(exc) or type(exc).__name__

    def _frame(self, msg: can.Message) -> None:
        spec = self.net.by_id.get(msg.arbitration_id)
        if spec is None or msg.is_extended_id:
            return
        data = bytes(msg.data)
        values = cast(dict[str, Any], self.net.cantools_by_id[spec.frame_id].decode(
            data, decode_choices=False))
        t = msg.timestamp
        if self._first_s is None:
            self._first_s = t
        if spec.name == _SYNC:
            self._on_sync(values, t)
        self.frames += 1
        if self.state == "waiting":
            self.state = "live"
        sim = (self._sync_sim_s + (t - self._sync_at_s) if self._sync_sim_s is not None
               else t - self._first_s)
        self.sim_s = sim
        if self.periods == "time":
            self._tick(t)
        self.ids.on_frame(spec.frame_id, data)
        if self.ids.stats.events > self._ids_seen:  # this frame gave itself away
            self._ids_seen = self.ids.stats.events
            self.feed.count_error(spec.name, "intrusion")
        checker = self.checkers.get(spec.frame_id)
        if checker is not None and checker.check(data, sim) not in (E2EStatus.OK,
                                                                     E2EStatus.OK_SOME_LOST):
            self.feed.count_error(spec.name, "e2e")
        floats = {k: float(v) for k, v in values.items()}
        before_sync = self._sync_sim_s is None and not self._no_syncs
        if before_sync and not self.harness:
            self._hold(t, spec.name, floats)
        preroll = self._sync_sim_s == 0.0 or before_sync
        self.feed.add(sim, spec.name, floats, bus_s=t, plot=not preroll)

    def _hold(self, t: float, name: str, values: dict[str, float]) -> None:
        """A frame before any sync: drawn once the first sync times it (before it, negative,
        as ``hil decode`` does), or on bus time if none comes within ``_SYNC_WAIT_S``."""
        self._held.append((t, name, values))
        assert self._first_s is not None
        if t - self._first_s > _SYNC_WAIT_S:  # a bus without a harness
            self._no_syncs = True
            self._flush(self._first_s)

    def _flush(self, zero_s: float) -> None:
        for t, name, values in self._held:
            self.feed.add(t - zero_s, name, values, count=False)
        self._held.clear()

    def _on_sync(self, values: dict[str, Any], t: float) -> None:
        if int(values["SyncStep"]) == SYNC_END_OF_RUN:
            self.state = "ended"
            return
        if self._sync_sim_s is None and self._held:
            self._flush(t)  # what came before the first sync, before it
        self._sync_sim_s, self._sync_at_s = float(values["SimTime"]), t
        if self.periods == "sync":
            self.ids.end_period()

    def _tick(self, t: float) -> None:
        if self._next_period_s is None:
            self._next_period_s = t + _PERIOD_S
        while t >= self._next_period_s:
            self.ids.end_period()
            self._next_period_s += _PERIOD_S
