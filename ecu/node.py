"""The ECU node: the integer core on a python-can bus.

Frames in go through the codec's receiver (E2E, timeouts, ranges become per-signal validity for
the core); each task period the core steps once and ``CLUTCH_REQ``, ``CLUTCH_STATUS`` and
``CLUTCH_DIAG`` go out (``CLUTCH_E2E_DIAG`` every 100 ms). Two ways to keep time:

* **lock-step**: step on each ``HARNESS_SYNC`` (E2E time = its simulation time), answer
  ``HARNESS_SYNC_ACK`` after the frames; answer a probe sync without stepping; stop on the
  end-of-run sync.
* **real time**: step on the harness's period marker (``HARNESS_SYNC``, right after the
  period's sensor frames), with absolute deadlines ``t0 + k*T`` as the watchdog and the whole
  schedule when there is no marker; the lateness of every step is recorded (jitter), a step
  later than one period or a lost marker is an overrun, and the age of the engine frame at
  each step is the sampling delay.

A bad frame is counted, never raised. Limits: one bus, one calibration per run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import can

from canlink.realtime import percentiles, realtime_section
from dbc.codec import Receiver, Transmitter, raw_to_phys
from dbc.contract import SYNC_END_OF_RUN, SYNC_PROBE
from dbc.e2e import E2EStatus
from dbc.ids import IntrusionDetector
from dbc.network import Network
from dbc.secoc import SecOCReceiver, SecOCSender
from ecu.calibration import Calibration
from ecu.core import EcuOutputs
from ecu.cores import make_core
from ecu.io import ECU_RX, ECU_TX, inputs_from_raw, outputs_to_raw
from ecu.xcp import XcpSlave
from ecu.xcp_memory import XcpMemory

__all__ = ["END_OF_RUN", "PROBE", "EcuNode", "EcuStats"]

END_OF_RUN = SYNC_END_OF_RUN  # HARNESS_SYNC.SyncStep: the run is over
PROBE = SYNC_PROBE  # HARNESS_SYNC.SyncStep: the plant asks if an ECU is there
_E2E_DIAG_EVERY_S = 0.1
# Real time: the ECU steps on the harness's period marker; with none for this many periods it
# steps on its own clock. 3.5: past the E2E timeout of the sensor frames (3 cycles). A plant
# that stalls pauses its simulation, and a step on stale but still valid frames during the
# pause would integrate an error the physics never had; past the timeout the inputs are
# invalid and the step goes to FAULT, as it must.
_SYNC_GRACE = 3.5


@dataclass
class EcuStats:
    steps: int = 0
    overruns: int = 0
    overrun_at: list[tuple[float, float]] = field(default_factory=list)  # (run s, late ms)
    lateness_s: list[float] = field(default_factory=list)
    sent: dict[str, int] = field(default_factory=dict)
    received: dict[str, int] = field(default_factory=dict)
    requests_raw: list[int] = field(default_factory=list)
    modes: list[int] = field(default_factory=list)
    rt_priority: bool = False  # ran with SCHED_FIFO
    sample_age_ms: list[float] = field(default_factory=list)  # real time: EMS_1 age at a step
    #: the longest silence between two frames heard (s, E2E time): a hole in the bus's
    #: traffic (the relay or this process kept off the CPU) shows here, not in our jitter
    rx_gap_max_s: float = 0.0
    #: the step (index into ``modes``) by which the first intrusion event was seen (None: none)
    first_intrusion_step: int | None = None

    def as_dict(self, e2e: dict[str, dict[str, int]], unknown: int) -> dict[str, Any]:
        return {"steps": self.steps, "overruns": self.overruns, "overrun_at": self.overrun_at,
                "sample_age_ms": percentiles(self.sample_age_ms),
                "rx_gap_max_ms": round(self.rx_gap_max_s * 1e3, 3),
                "sent": self.sent,
                "rt_priority": self.rt_priority,
                "received": self.received, "e2e": e2e, "unknown_frames": unknown,
                "jitter_ms": percentiles(self.lateness_s, 1e3),
                "first_intrusion_step": self.first_intrusion_step}


class EcuNode:
    def __init__(self, cal: Calibration, bus: can.BusABC, network: Network,
                 secoc: SecOCSender | None = None,
                 verifier: SecOCReceiver | None = None, xcp_secret: bytes | None = None) -> None:
        """``secoc``: authenticate the secured frames we send (and publish their freshness
        hints); ``verifier``: use a secured frame we receive only once it verifies;
        ``xcp_secret``: run an XCP slave on XCP_CMD/XCP_RES, unlocked with keys from it."""
        self.secoc = secoc
        self.verifier = verifier
        self.cal = cal
        self.bus = bus
        self.net = network
        self.tx = Transmitter(network, secoc)
        period_s = cal.task_period_us * 1e-6
        self.ids = IntrusionDetector([network.spec(n) for n in ECU_RX], period_s)
        self.rx = Receiver(network, [*ECU_RX, "HARNESS_SYNC"], verifier, self.ids)
        self.core = make_core(cal)
        self.stats = EcuStats()
        self.last: EcuOutputs | None = None
        self._engine_rx_s: float | None = None  # E2E time of the latest EMS_1 (sample age)
        self._last_rx_s: float | None = None  # E2E time of the latest frame heard, stepping
        self._markers = 0  # period markers heard: the plant's run has begun
        self._sim_sig = network.spec("HARNESS_SYNC").signals["SimTime"]
        self._marker = (-1, 0.0)  # real time: (index, monotonic arrival) of the latest sync
        self._diag_every = max(1, int(round(_E2E_DIAG_EVERY_S / (cal.task_period_us * 1e-6))))
        self.xcp: XcpSlave | None = None
        if xcp_secret is not None:
            self.xcp_memory = XcpMemory(cal, network)
            self.xcp = XcpSlave(self.xcp_memory, xcp_secret,
                                event_cycle_ms=max(1, cal.task_period_us // 1000))
        self._xcp_ids = (network.spec("XCP_CMD").frame_id, network.spec("XCP_RES").frame_id)

    def _send(self, name: str, raw: dict[str, int]) -> None:
        for msg in self.tx.frames(name, raw, raw=True):
            self.bus.send(msg)
        self.stats.sent[name] = self.stats.sent.get(name, 0) + 1

    def handle(self, msg: can.Message, now_s: float) -> int | None:
        """One received frame; returns the SyncStep if it was a valid harness sync."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            self.rx.unknown_frames += 1
            return None
        if msg.arbitration_id == self._xcp_ids[0] and self.xcp is not None:
            for packet in self.xcp.command(bytes(msg.data)):
                self._send_xcp(packet)
            return None
        if self._markers:  # the run proper: before it the plant probes and waits
            last, self._last_rx_s = self._last_rx_s, now_s
            if last is not None and now_s - last > self.stats.rx_gap_max_s:
                self.stats.rx_gap_max_s = now_s - last
        res = self.rx.receive(msg.arbitration_id, bytes(msg.data), now_s)
        if res.name is None or res.pending:
            return None
        self.stats.received[res.name] = self.stats.received.get(res.name, 0) + 1
        if res.accepted and res.name == "EMS_1":
            self._engine_rx_s = now_s
        if res.name == "HARNESS_SYNC" and res.accepted:
            sync = self.rx.raw("HARNESS_SYNC")["SyncStep"]
            self._markers += sync not in (PROBE, END_OF_RUN)
            return sync
        return None

    def report(self) -> dict[str, Any]:
        """Everything the node counted, for the harness (JSON-ready)."""
        out = self.stats.as_dict(self.e2e_counts(), self.rx.unknown_frames) | {
            "requests_raw": self.stats.requests_raw, "modes": self.stats.modes,
            "intrusion": vars(self.ids.stats), "core": self.core.name}
        if self.xcp is not None:
            out["xcp"] = {"unlock_failures": self.xcp.unlock_failures}
        if self.verifier is not None:
            out["secoc"] = vars(self.verifier.stats)
        return out

    def e2e_counts(self) -> dict[str, dict[str, int]]:
        out = {}
        for name in ECU_RX:
            chk = self.rx.checker(name)
            if chk is not None:
                out[name] = {s.value: n for s, n in chk.counts.items() if n}
        return out

    def _send_xcp(self, packet: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=self._xcp_ids[1], data=packet,
                                  is_extended_id=False))
        self.stats.sent["XCP_RES"] = self.stats.sent.get("XCP_RES", 0) + 1

    def _send_freshness(self) -> None:
        """The SecOC freshness hints of the secured frames we send (none without a key)."""
        for name, values in self.tx.freshness_hints(ECU_TX).items():
            self._send(name, values)

    def step(self, now_s: float) -> EcuOutputs:
        """One task period at E2E time ``now_s``: read, step the core, send."""
        self.rx.poll(now_s)
        self.ids.end_period()  # the frames since the last step are this period's
        raw: dict[str, dict[str, int]] = {}
        valid: dict[str, dict[str, bool]] = {}
        for name in ECU_RX:
            raw[name], valid[name] = self.rx.signals(name)
        if self.xcp is not None and (cal := self.xcp_memory.take_pending()) is not None:
            self.core.set_calibration(cal)  # a DOWNLOAD, atomically between two steps
            self.cal = cal
        out = self.core.step(inputs_from_raw(raw, valid))
        if self.stats.steps % self._diag_every == 0:
            self._send_freshness()  # first, so even the first request can be verified
        raw_out = outputs_to_raw(out)
        for name, values in raw_out.items():
            self._send(name, values)
        self.stats.steps += 1
        if self.stats.steps % self._diag_every == 0:
            counts = [min(255, c.errors) if (c := self.rx.checker(n)) else 0 for n in ECU_RX]
            timeouts = sum(c.counts[E2EStatus.TIMEOUT] for n in ECU_RX
                           if (c := self.rx.checker(n)))
            self._send("CLUTCH_E2E_DIAG", {
                "ErrorsEMS1": counts[0], "ErrorsESC1": counts[1], "ErrorsTCU1": counts[2],
                "ErrorsESC2": counts[3], "Timeouts": min(255, timeouts),
                "UnknownFrames": min(255, self.rx.unknown_frames)})
            self._send("CLUTCH_SEC_DIAG", self._security_counts(out))
        if self.ids.stats.events and self.stats.first_intrusion_step is None:
            self.stats.first_intrusion_step = len(self.stats.modes)
        self.stats.requests_raw.append(out.clamp_force_req_raw)
        self.stats.modes.append(out.mode)
        self.last = out
        if self.xcp is not None:  # DAQ: sampled once per step, after it
            self.xcp_memory.update(raw_out, self.core.state_view)
            for packet in self.xcp.event(0, int(round(now_s * 1e6))):
                self._send_xcp(packet)
        return out

    def _security_counts(self, out: EcuOutputs) -> dict[str, int]:
        """CLUTCH_SEC_DIAG's raw values: intrusion events, SecOC verdicts, implausible
        pedal events (saturating at 255)."""
        sec = self.verifier.stats if self.verifier is not None else None
        return {"IntrusionEvents": min(255, self.ids.stats.events),
                "SecMacFailures": min(255, sec.mac_failures if sec else 0),
                "SecReplays": min(255, sec.replays if sec else 0),
                "SecLockedOut": min(255, sec.locked_out if sec else 0),
                "SecUnsynchronised": min(255, sec.unsynchronised if sec else 0),
                "ImplausibleEvents": min(255, out.implausible_events)}

    def run_lockstep(self, idle_timeout_s: float = 10.0) -> None:
        """Step on every sync until the end-of-run sync (or ``idle_timeout_s`` of silence).
        A ``None`` from ``recv`` is not proof of silence (python-can-remote returns it for its
        own protocol events), so silence is measured on the clock."""
        last = time.monotonic()
        while True:
            msg = self.bus.recv(timeout=idle_timeout_s)
            if msg is None:
                if time.monotonic() - last >= idle_timeout_s:
                    return
                continue
            last = time.monotonic()
            sync = self.handle(msg, self._sim_now())
            if sync is None:
                continue
            if sync == END_OF_RUN:
                return
            self._answer(sync)

    def poll_lockstep(self) -> bool:
        """Handle every frame already queued (no waiting); True once the run has ended. The
        single-threaded form of :meth:`run_lockstep`, for in-process rigs."""
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                return False
            sync = self.handle(msg, self._sim_now())
            if sync == END_OF_RUN:
                return True
            if sync is not None:
                self._answer(sync)

    def _answer(self, sync: int) -> None:
        """Step for a sync and acknowledge it; a probe is acknowledged without a step but
        with the SecOC freshness hint first, so a receiver that has just started verifies our
        very next request instead of failing until the next periodic hint."""
        if sync != PROBE:
            self.step(self._sim_now())
        else:
            self._send_freshness()
        self._send("HARNESS_SYNC_ACK", {"SyncStepAck": sync})

    def _sim_now(self) -> float:
        raw = self.rx.raw("HARNESS_SYNC")
        return raw_to_phys(self._sim_sig, raw.get("SimTime", 0))

    def run_realtime(self, max_s: float | None = None, follow_sync: bool = True) -> None:
        """Step once per task period until the end-of-run sync (or ``max_s``).
        ``follow_sync``: see :meth:`_realtime_loop`."""
        period = self.cal.task_period_us * 1e-6
        with realtime_section() as self.stats.rt_priority:
            self._realtime_loop(period, max_s, follow_sync)

    def _realtime_loop(self, period: float, max_s: float | None, follow_sync: bool) -> None:
        """Time-triggered, with the schedule synchronised to the harness's period marker when
        there is one (as AUTOSAR's schedule tables synchronise to a global time base).

        The plant sends a period's sensor frames and then its ``HARNESS_SYNC`` in one burst,
        so when the marker arrives every frame of that period is already here: the ECU steps
        on it at once instead of at a free-running deadline that samples frames 0-10 ms old.
        Its own clock stays the watchdog: with no marker for ``_SYNC_GRACE`` periods (or none
        at all: a plant that knows no harness frames, or ``follow_sync=False``) it steps at
        absolute deadlines one period apart. A marker that arrives less than half a period
        after an own-clock step belongs to that step (no double step); markers skipped while
        the ECU was stalled are periods it did not step (overruns)."""
        t0 = time.monotonic()
        deadline = t0  # the next own-clock step
        last_step = -period
        stepped = -1  # index of the latest marker a step answered
        self._marker = (-1, 0.0)  # (index, monotonic arrival) of the latest marker
        steps_max = None if max_s is None else int(round(max_s / period))
        while steps_max is None or self.stats.steps < steps_max:
            while True:
                if self._drain(t0, follow_sync):  # a late wake-up reads what is queued first
                    return
                index, arrival = self._marker
                if index > stepped and arrival - last_step < 0.5 * period:
                    stepped = index  # the marker of the own-clock step just taken
                    deadline = arrival + _SYNC_GRACE * period
                on_sync = index > stepped
                left = deadline - time.monotonic()
                if on_sync or left <= 0:
                    break
                msg = self.bus.recv(timeout=left)
                if msg is not None and self._take(msg, t0, follow_sync):
                    return
            now = time.monotonic()
            if on_sync:
                if stepped >= 0 and index - stepped > 1:  # periods not stepped (a stall)
                    self.stats.overruns += 1
                    self.stats.overrun_at.append(
                        (round(arrival - t0, 3), round((index - stepped - 1) * period * 1e3, 1)))
                stepped, late = index, now - arrival
                deadline = arrival + _SYNC_GRACE * period
            else:
                late = now - deadline
                if late > period:  # own clock: skip the missed periods
                    self.stats.overruns += 1
                    self.stats.overrun_at.append((round(deadline - t0, 3), round(late * 1e3, 1)))
                deadline += (int(late // period) + 1) * period
            self.stats.lateness_s.append(late)
            self._record_age(now - t0)
            self.step(now - t0)
            last_step = now

    def _take(self, msg: can.Message, t0: float, follow_sync: bool) -> bool:
        """Handle one frame in real time; True on the end-of-run sync. A probe is answered; a
        period marker is noted (``self._marker``)."""
        now = time.monotonic()
        sync = self.handle(msg, now - t0)
        if sync == END_OF_RUN:
            return True
        if sync == PROBE:  # the plant asks before it starts its clock
            self._answer(sync)
        elif sync is not None and follow_sync:
            self._marker = (sync, now)
        return False

    def _drain(self, t0: float, follow_sync: bool) -> bool:
        """:meth:`_take` every frame already queued, without waiting."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            if self._take(msg, t0, follow_sync):
                return True
        return False

    def _record_age(self, now_s: float) -> None:
        """Age of the engine frame the coming step uses (ms): the sampling delay."""
        if self._engine_rx_s is not None:
            self.stats.sample_age_ms.append(round((now_s - self._engine_rx_s) * 1e3, 3))
