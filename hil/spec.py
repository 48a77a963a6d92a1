"""One description of a run: :class:`RunSpec`. The command line builds it once; every runner
takes it; the plant process reads its part from a pipe the harness writes (never from argv
strings); a sweep ships it to a worker as data (:meth:`RunSpec.to_json`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from ecu.calibration import Calibration
from plant.scenario import Scenario, scenario_from_dict

__all__ = ["MODES", "BusSpec", "RunSpec"]

MODES = ("mil", "lockstep", "realtime")


@dataclass(frozen=True)
class BusSpec:
    """Where the nodes meet. ``interface`` None: the rig starts its own loopback relay;
    ``"virtual"``: both nodes in this process."""

    interface: str | None = None
    channel: str | None = None


@dataclass(frozen=True)
class RunSpec:
    """Everything a run depends on, frozen and serialisable."""

    scenario: Scenario  # with every override applied
    calibration: Calibration | None  # None: no control (the clutch stays clamped)
    mode: str = "realtime"  # one of MODES
    model_options: dict[str, float] = field(default_factory=dict)  # actuator_tau_s, mu_scale
    bus: BusSpec = BusSpec()
    faults: tuple[str, ...] = ()  # MESSAGE:KIND[...] specs (lock-step on virtual)
    logs: tuple[str, ...] = ()  # log files the bus is written to
    restart_ecu: bool = False  # real time over processes: restart a dead ECU once
    keep_awake: bool = True  # real time over processes: keep every CPU awake
    xcp: bool = True  # over processes: the ECU runs its XCP on CAN slave
    xcp_key: str | None = None  # ... unlocked with keys derived from this key file
    live_port: int | None = None  # over processes: a live view on 127.0.0.1 (0: a free port)
    pace: float = 0.0  # lock-step over processes: at most this times real time (0: flat out)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r}: expected one of {', '.join(MODES)}")

    def plant_part(self) -> dict[str, Any]:
        """What the plant process needs (it reads no ECU or harness field): the scenario and
        the model options."""
        return {"scenario": self.scenario.as_dict(), "model_options": dict(self.model_options)}

    def to_json(self) -> str:
        return json.dumps({
            "scenario": self.scenario.as_dict(),
            "calibration": None if self.calibration is None else
            json.loads(self.calibration.to_json()),
            "mode": self.mode, "model_options": dict(self.model_options),
            "bus": {"interface": self.bus.interface, "channel": self.bus.channel},
            "faults": list(self.faults), "logs": list(self.logs),
            "restart_ecu": self.restart_ecu, "keep_awake": self.keep_awake,
            "xcp": self.xcp, "xcp_key": self.xcp_key, "live_port": self.live_port,
            "pace": self.pace})

    @classmethod
    def from_json(cls, text: str) -> RunSpec:
        d = json.loads(text)
        cal = d.get("calibration")
        return cls(scenario=scenario_from_dict(d["scenario"]),
                   calibration=None if cal is None else Calibration.from_json(json.dumps(cal)),
                   mode=d["mode"], model_options=dict(d.get("model_options", {})),
                   bus=BusSpec(**d.get("bus", {})), faults=tuple(d.get("faults", ())),
                   logs=tuple(d.get("logs", ())), restart_ecu=bool(d.get("restart_ecu")),
                   keep_awake=bool(d.get("keep_awake", True)), xcp=bool(d.get("xcp", True)),
                   xcp_key=d.get("xcp_key"), live_port=d.get("live_port"),
                   pace=float(d.get("pace", 0.0)))
