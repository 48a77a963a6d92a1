"""The plant node: EMS, ESC and TCU on the bus, and the rig's harness clock.

It owns the :class:`~plant.runner.PlantRunner`, sends the sensor frames (E2E counter and CRC
filled by the codec's transmitter), applies the latest valid ``CLUTCH_REQ``, and paces the run:

* **lock-step**: first probe syncs until the ECU answers one (it may start after the plant);
  then per ECU period, publish the sensors, send ``HARNESS_SYNC`` (step index and
  simulation time), wait for the ECU's ``HARNESS_SYNC_ACK``, then integrate one period with
  the request the ECU just sent. E2E time is simulation time, so the run is deterministic and
  reproduces the in-process loop bit for bit (sensor frames go out every ECU period).
* **real time**: integrate against the wall clock with absolute deadlines (no drift); frames go
  out at their DBC cycle times; a step more than 2 ms late counts as an overrun and the
  simulation pauses for it (the stall is not caught up in a burst).

If ``CLUTCH_REQ`` is missing, times out or fails E2E, the actuator gets its safe default (full
clamp; the plant's actuator model rate-limits the return) and ``ActuatorStatus`` says so. A bad
frame is counted, never raised.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can

from canlink.realtime import percentiles, realtime_section
from dbc.codec import Receiver, Transmitter, phys_to_raw, raw_to_phys
from dbc.contract import SYNC_END_OF_RUN, SYNC_PROBE
from dbc.network import Network
from dbc.secoc import SecOCReceiver, SecOCSender, SecOCStatus
from plant.runner import PlantRunner

__all__ = ["END_OF_RUN", "PROBE", "NodeError", "PlantNode", "PlantStats"]

END_OF_RUN = SYNC_END_OF_RUN  # HARNESS_SYNC.SyncStep: the run is over
PROBE = SYNC_PROBE  # HARNESS_SYNC.SyncStep: is an ECU there? (answered, no step)
_SENSORS = ("EMS_1", "ESC_WHEEL", "TCU_1", "ESC_2")
#: what we send that the DBC may secure, and the frame that carries their freshness hints
_SECURED_TX = (*_SENSORS, "HARNESS_SYNC")
_HINTS = "PLANT_FRESHNESS"
#: SecOC verdicts that say someone sent a frame it could not authenticate (not merely "no
#: freshness known yet", which a receiver that starts after its sender sees)
_FORGED = frozenset({SecOCStatus.MAC_FAILURE, SecOCStatus.REPLAY, SecOCStatus.LOCKED_OUT})
# Real time: a step this many steps late is a stall, and the simulation pauses for it rather
# than running the missed steps back to back: a burst of 10-40 ms of physics in a millisecond
# with the old request (the ECU cannot answer inside a burst) gave S1 17-58 % overshoot
# against 9.9 % in runs without a stall. 2: the normal wake-up jitter is < 0.2 ms.
_MAX_CATCH_UP_STEPS = 2


class NodeError(Exception):
    """The run cannot go on (the peer stopped answering)."""


@dataclass
class PlantStats:
    sent: dict[str, int] = field(default_factory=dict)
    received: dict[str, int] = field(default_factory=dict)
    request_e2e_errors: int = 0
    requests_rejected: int = 0  # valid E2E, failed SecOC
    safe_default_periods: int = 0
    periods: int = 0  # period markers (HARNESS_SYNC with a step index) sent
    overruns: int = 0
    max_lateness_s: float = 0.0  # real time: the latest any step started after its deadline
    paused_s: float = 0.0  # real time: simulation paused for stalls (overruns)
    overrun_at: list[tuple[float, float]] = field(default_factory=list)  # (run s, late ms)
    # real time: from each period marker sent to the ECU's next request received (ms): the
    # loop's true delay, as the ECU's own clock cannot see a delay before it reads the marker
    reply_ms: list[float] = field(default_factory=list)
    unknown_frames: int = 0
    clamp_requests_raw: list[int] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"sent": self.sent, "received": self.received,
                "request_e2e_errors": self.request_e2e_errors, "periods": self.periods,
                "requests_rejected": self.requests_rejected,
                "safe_default_periods": self.safe_default_periods, "overruns": self.overruns,
                "max_lateness_ms": self.max_lateness_s * 1e3, "paused_ms": self.paused_s * 1e3,
                "overrun_at": self.overrun_at, "reply_ms": percentiles(self.reply_ms),
                "unknown_frames": self.unknown_frames}


class PlantNode:
    def __init__(self, runner: PlantRunner, bus: can.BusABC, network: Network,
                 period_steps: int = 10, service: Callable[[], None] | None = None,
                 secoc: SecOCReceiver | None = None,
                 progress: Callable[[float], None] | None = None,
                 signer: SecOCSender | None = None) -> None:
        """``service``: in single-threaded lock-step, called while waiting for the ECU's
        answer so the peer (and the logger) can drain their buses without a thread switch.
        ``progress``: called with the simulation time (s) at the start of every ECU period
        of the scenario. ``secoc`` verifies the secured frames we receive (CLUTCH_REQ),
        ``signer`` authenticates the ones we send (sensor and harness frames)."""
        self.service = service
        self.progress = progress
        self.secoc = secoc  # verify the secured frames' MAC and freshness (CLUTCH_REQ)
        self.runner = runner
        self.bus = bus
        self.net = network
        self.period_steps = period_steps
        self.tx = Transmitter(network, signer)
        self.rx = Receiver(network, ["CLUTCH_REQ", "HARNESS_SYNC_ACK"], secoc)
        self.full_n = runner.params.clamp_force_max_n
        self.cmd_n = self.full_n
        self.safe_default = True
        self.stats = PlantStats()
        self._req_sig = network.spec("CLUTCH_REQ").signals["ClampForceReq"]
        self._sim_sig = network.spec("HARNESS_SYNC").signals["SimTime"]
        hint_s = network.spec(_HINTS).cycle_s
        self._last_ack: int | None = None
        self._marker_sent: float | None = None  # real time: the latest marker, unanswered
        #: each sensor message's DBC cycle in plant steps (ESC_2: 20), for both modes
        self._cycle_steps = {n: max(1, int(round(network.spec(n).cycle_s / runner.model.step_s)))
                             for n in _SENSORS}
        self._hint_steps = max(1, int(round(hint_s / runner.model.step_s)))

    def report(self) -> dict[str, Any]:
        """Everything the node counted, for the harness (JSON-ready)."""
        out = self.stats.as_dict() | {"clamp_requests_raw": self.stats.clamp_requests_raw,
                                      "completed": self.runner.done,
                                      "backend": self.runner.backend}
        if self.secoc is not None:
            out["secoc"] = vars(self.secoc.stats)
        return out

    # -- frames ---------------------------------------------------------------------------
    def _send(self, name: str, raw: dict[str, int]) -> None:
        for msg in self.tx.frames(name, raw, raw=True):
            self.bus.send(msg)
        self.stats.sent[name] = self.stats.sent.get(name, 0) + 1

    def publish(self, names: tuple[str, ...] = _SENSORS, hints: bool = False) -> None:
        """The sensor frames ``names``; with ``hints`` first the freshness of our secured
        frames (at its DBC cycle, and before the first of them)."""
        if hints:
            self.send_hints()
        raw = self.runner.sensor_raw(1 if self.safe_default else 0)
        for name in names:
            self._send(name, raw[name])

    def send_hints(self) -> None:
        """SecOC freshness hints of the frames we secure (none without a signer)."""
        for name, values in self.tx.freshness_hints(_SECURED_TX).items():
            self._send(name, values)

    def send_sync(self, step_index: int, sim_time_s: float) -> None:
        if step_index not in (PROBE, END_OF_RUN):
            self.stats.periods += 1
        self._send("HARNESS_SYNC", {"SyncStep": step_index,
                                    "SimTime": phys_to_raw(self._sim_sig, sim_time_s)})

    def handle(self, msg: can.Message, now_s: float) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            self.stats.unknown_frames += 1
            return
        res = self.rx.receive(msg.arbitration_id, bytes(msg.data), now_s)
        if res.name is None or res.pending:
            return
        self.stats.received[res.name] = self.stats.received.get(res.name, 0) + 1
        if res.name == "CLUTCH_REQ" and not res.accepted:
            self.stats.request_e2e_errors += 1
        if res.name == "CLUTCH_REQ" and res.accepted and self._marker_sent is not None:
            self.stats.reply_ms.append(round((time.monotonic() - self._marker_sent) * 1e3, 3))
            self._marker_sent = None
        if res.secoc in _FORGED:
            # a forged request (valid E2E, bad MAC or stale freshness) leaves the request
            # invalid (the codec's verdict): safe default
            self.stats.requests_rejected += 1
        if res.name == "HARNESS_SYNC_ACK" and res.accepted:
            self._last_ack = self.rx.raw("HARNESS_SYNC_ACK")["SyncStepAck"]

    def update_command(self, now_s: float, period_start: bool = True) -> None:
        """Latest valid request, or the safe default. ``period_start``: this step begins an
        ECU period (the safe-default count is in ECU periods in both modes)."""
        self.rx.poll(now_s)
        raw, ok = self.rx.signal("CLUTCH_REQ", "ClampForceReq")
        self.safe_default = not ok
        if ok:
            self.cmd_n = raw_to_phys(self._req_sig, raw)
        else:
            self.cmd_n = self.full_n
            if period_start:
                self.stats.safe_default_periods += 1

    # -- lock-step ------------------------------------------------------------------------
    def _await_ack(self, index: int, deadline: float, sim_s: float) -> bool:
        """Handle frames until the ECU acknowledges sync ``index`` (True) or ``deadline``
        (monotonic) passes (False)."""
        while self._last_ack != index:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            if self.service is not None:
                self.service()
            msg = self.bus.recv(timeout=0.0 if self.service is not None else left)
            while msg is not None:  # None: nothing queued, a timeout or a transport's event
                self.handle(msg, sim_s)
                msg = self.bus.recv(timeout=0.0)  # the rest of the ECU's burst, no waiting
        return True

    def _sync_round(self, index: int, sim_s: float, ack_timeout_s: float) -> None:
        step = index * self.period_steps
        self.publish(self._due(step), hints=step % self._hint_steps == 0)
        self.send_sync(index, sim_s)
        if not self._await_ack(index, time.monotonic() + ack_timeout_s, sim_s):
            raise NodeError(f"ECU did not answer sync {index} within {ack_timeout_s} s")

    def _due(self, step: int) -> tuple[str, ...]:
        """The sensor messages whose DBC cycle starts at plant step ``step`` (ESC_2, 20 ms:
        every other 10 ms period), as on a real bus in every mode."""
        return tuple(n for n in _SENSORS if step % self._cycle_steps[n] == 0)

    def wait_for_ecu(self, timeout_s: float, every_s: float = 0.05) -> None:
        """Probe syncs until the ECU answers one: a lock-step run must not start before the
        ECU is on the bus (its first sync would be lost and the run stall), nor a real-time
        run (the ECU would miss the pre-roll, or the event itself)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.send_hints()  # so the ECU can verify the probe itself
            self.send_sync(PROBE, 0.0)
            if self._await_ack(PROBE, min(time.monotonic() + every_s, deadline), 0.0):
                return
            if time.monotonic() >= deadline:
                raise NodeError(f"no ECU answered on the bus within {timeout_s} s")

    def run_lockstep(self, preroll: int, ack_timeout_s: float = 5.0,
                     ready_timeout_s: float = 30.0, pace: float = 0.0) -> None:
        """Wait for the ECU, pre-roll ``preroll`` syncs on the trimmed state, then the
        scenario; with ``pace`` > 0 no period starts before its simulation time / ``pace``
        of wall time (1.0: real time, for a live view; never faster than the ECU answers)."""
        self.wait_for_ecu(ready_timeout_s)
        for i in range(preroll):
            self._sync_round(i, 0.0, ack_timeout_s)
        index = preroll
        r = self.runner
        start = time.monotonic()
        while not r.done:
            t = r.t_s
            if pace > 0.0 and (ahead := start + t / pace - time.monotonic()) > 0.0:
                time.sleep(ahead)  # pacing is this loop's job: the wall clock is its input
            if self.progress is not None:
                self.progress(t)
            self._sync_round(index, t, ack_timeout_s)
            self.update_command(t)
            self.stats.clamp_requests_raw.append(self.rx.raw("CLUTCH_REQ").get("ClampForceReq",
                                                                                -1))
            r.advance(self.cmd_n, self.period_steps)
            index += 1
        self.send_sync(END_OF_RUN, r.t_s)

    # -- real time ------------------------------------------------------------------------
    def run_realtime(self, preroll_s: float = 0.3, wait_ecu_s: float = 0.0) -> None:
        """Wall-clock run: ``preroll_s`` of trimmed steady state first (the ECU's E2E checks
        and histories fill), then the scenario, each plant step at its absolute deadline.
        ``wait_ecu_s`` > 0: first wait (that long at most) for an ECU that answers the
        harness probe, as ours does; 0 for an ECU that knows no harness frames."""
        if wait_ecu_s > 0.0:
            self.wait_for_ecu(wait_ecu_s)
            self._await_request(time.monotonic() + wait_ecu_s)
        with realtime_section(priority=11):  # the simulator outranks the ECU it feeds
            self._realtime_loop(preroll_s)

    def _await_request(self, deadline: float) -> None:
        """Real time: start the clock only once the ECU's latest request is valid (E2E and,
        with SecOC, authentic: the probe's answer carried the freshness hint), so no period
        of the run starts on the safe default for want of a request that is on its way."""
        while True:
            self.update_command(0.0, period_start=False)
            if not self.safe_default:
                return
            left = deadline - time.monotonic()
            if left <= 0:
                raise NodeError("the ECU answered the probe but sent no valid request within "
                                "the wait")
            msg = self.bus.recv(timeout=min(left, 0.05))
            if msg is not None:
                self.handle(msg, 0.0)

    def _realtime_loop(self, preroll_s: float) -> None:
        r = self.runner
        h = r.model.step_s
        sync_every = self.period_steps
        pre_steps = int(round(preroll_s / h))
        t0 = time.monotonic()
        k = 0  # steps since t0, pre-roll included
        index = 0
        while not r.done:
            deadline = t0 + k * h
            now = time.monotonic()
            if now < deadline:
                self._drain(deadline, t0)
                continue
            late = now - deadline
            if late > self.stats.max_lateness_s:
                self.stats.max_lateness_s = late
            if late > _MAX_CATCH_UP_STEPS * h:
                # a stall (on these VMs, the host's): pause the simulated world for it
                # instead of catching up in a burst that the ECU cannot follow
                self.stats.overruns += 1
                self.stats.overrun_at.append((round(deadline - t0, 3), round(late * 1e3, 1)))
                self.stats.paused_s += late
                t0 += late
            sim = r.t_s
            due = self._due(k)
            if due:
                self.publish(due, hints=k % self._hint_steps == 0)
            if k % sync_every == 0:
                self.send_sync(index, sim)
                self._marker_sent = time.monotonic() if k >= pre_steps else None
                index += 1
            if late > h:  # late: requests may be waiting unread (on time, _drain just ran)
                self._drain_queued(t0)
            self.update_command(time.monotonic() - t0, period_start=k % sync_every == 0)
            if k >= pre_steps:
                if k % sync_every == 0:
                    if self.progress is not None:
                        self.progress(sim)
                    self.stats.clamp_requests_raw.append(
                        self.rx.raw("CLUTCH_REQ").get("ClampForceReq", -1))
                r.advance(self.cmd_n, 1)
            k += 1
        self.send_sync(END_OF_RUN, r.t_s)
        self._push()

    def _push(self) -> None:
        """Get what was sent onto the wire now. python-can has no public "write now" for a
        transport that batches writes; a read is our relay's flush point (``batch_tx``), so
        the end-of-run sync is not held while the process writes its trace."""
        self.bus.recv(timeout=0.0)

    def _drain_queued(self, t0: float) -> None:
        """Handle every frame already queued, without waiting."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            self.handle(msg, time.monotonic() - t0)

    def _drain(self, until: float, t0: float) -> None:
        """Handle frames until the monotonic time ``until`` (E2E time: wall since ``t0``)."""
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            msg = self.bus.recv(timeout=left)
            if msg is None:
                return
            self.handle(msg, time.monotonic() - t0)
