"""What a run gives back, and how a run on the rig fails."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.errors import HilError
from hil.trace import Trace
from plant.scenario import Scenario

__all__ = ["RigError", "RunResult", "sent_frames", "trace_of"]


class RigError(HilError):
    """A node died, the bus failed, or the run was interrupted. ``result`` holds what the
    plant recorded up to then, when it could write it."""

    def __init__(self, message: str, result: RunResult | None = None) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class RunResult:
    """What any runner gives back: the trace, and for a run on a bus the frames and every
    counter of the nodes (empty for ``mil``)."""

    trace: Trace
    mode: str  # mil, lockstep or realtime
    interface: str  # "none" for mil
    wall_s: float
    frames: dict[str, int]
    plant: dict[str, Any]
    ecu: dict[str, Any]
    logs: list[str] = field(default_factory=list)
    broker: dict[str, Any] = field(default_factory=dict)  # cpu_s, cpu_pct (a rig-run broker)

    @property
    def plant_backend(self) -> str:
        """Which plant ran: ``compiled (numba)`` or ``python`` (:mod:`plant.compiled`)."""
        return str(self.plant.get("backend", "unknown"))

    @property
    def ecu_core(self) -> str:
        """Which ECU core ran: ``python`` or ``c`` (:mod:`ecu.cores`); "" without control."""
        return str(self.ecu.get("core", ""))

    @property
    def on_bus(self) -> bool:
        """The nodes talked over CAN (lock-step or real time), so there are bus figures."""
        return self.mode != "mil"

    def error_counts(self) -> dict[str, int]:
        """Every error counter of the run, by name; all 0 on a clean run (no ``--fault``):
        the ECU's E2E results other than OK per message (lost frames, repeats, sequence,
        CRC, length, timeouts), unknown frames on either node, the plant's rejected,
        unauthenticated or missing requests (safe-default periods), and the ECU's intrusion
        events and SecOC failures on the sensor and harness frames."""
        out: dict[str, int] = {}
        for msg, counts in self.ecu.get("e2e", {}).items():
            for status, n in counts.items():
                if status != "ok":
                    out[f"ecu.{msg}.{status}"] = n
        p = self.plant
        for key in ("request_e2e_errors", "requests_rejected", "safe_default_periods",
                    "unknown_frames"):
            out[f"plant.{key}"] = int(p.get(key, 0))
        # not "unsynchronised": requests heard before the plant knew any freshness are its
        # start-up state (as E2E's no-data), never an attack or a loss
        for key in ("mac_failures", "replays", "locked_out"):
            out[f"plant.secoc.{key}"] = int(p.get("secoc", {}).get(key, 0))
        out["ecu.unknown_frames"] = int(self.ecu.get("unknown_frames", 0))
        out["ecu.intrusion_events"] = int(self.ecu.get("intrusion", {}).get("events", 0))
        for key in ("mac_failures", "replays", "locked_out"):
            out[f"ecu.secoc.{key}"] = int(self.ecu.get("secoc", {}).get(key, 0))
        return out

    def early_end(self, margin_periods: int = 10) -> str | None:
        """Why the run ended early, if it did: the ECU stopped stepping well before the
        plant's last period (it heard an end of run the plant had not sent, or died quietly).
        None for a run whose ECU stepped through to the end."""
        periods = int(self.plant.get("periods", 0))
        steps = int(self.ecu.get("steps", 0))
        if self.mode == "mil" or not periods or steps + margin_periods >= periods:
            return None
        return (f"ECU stopped after {steps} of the plant's {periods} periods, before the run "
                "ended (an end of run the plant did not send?)")

    def host_stall_ms(self) -> float:
        """The longest a node was kept off the CPU (ms): the plant's latest step, the ECU's
        latest step after its marker, and the ECU's slowest answer as the plant saw it (an
        ECU descheduled before it read its marker shows only there). Near the E2E timeout
        (3 cycles: 30 ms) it is a stall of the machine, not of the rig. Also the longest
        silence on the bus as the ECU heard it, beyond the 10 ms between the plant's bursts
        (the relay is a process too)."""
        ecu_late = (self.ecu.get("jitter_ms") or {}).get("max") or 0.0
        # a hole in the traffic the ECU heard, beyond the 10 ms between the plant's bursts:
        # the relay (or the ECU's read) kept off the CPU, which neither node's lateness shows
        hole = float(self.ecu.get("rx_gap_max_ms", 0.0)) - 10.0 if self.mode == "realtime" \
            else 0.0
        return max(float(self.plant.get("max_lateness_ms", 0.0)), float(ecu_late),
                   self.reply_max_ms(), hole)

    def reply_max_ms(self) -> float:
        """Real time: the longest the ECU took to answer a period marker, measured by the
        plant (ms; 0.1-0.3 ms when the machine gives the ECU its CPU)."""
        return float((self.plant.get("reply_ms") or {}).get("max") or 0.0)

    def bus_figures(self) -> dict[str, Any]:
        return {"interface": self.interface, "mode": self.mode, "wall_s": self.wall_s,
                "realtime_factor": self.trace.scenario.duration_s / self.wall_s,
                "frames": self.frames, "plant": {k: v for k, v in self.plant.items()
                                                 if k != "clamp_requests_raw"},
                "ecu": {k: v for k, v in self.ecu.items()
                        if k not in ("requests_raw", "modes")}, "broker": self.broker}


def trace_of(scenario: Scenario, arrays: dict[str, np.ndarray]) -> Trace:
    return Trace(scenario=scenario, gear=scenario.gear, series=dict(arrays))


def sent_frames(*node_stats: dict[str, Any]) -> dict[str, int]:
    """Frame counts per message from what the nodes say they sent (no listener on the bus)."""
    return {name: n for stats in node_stats for name, n in stats.get("sent", {}).items()}
