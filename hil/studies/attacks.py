"""``hil attacks``: an attacker on the bus tries to move the clamp; the verdict is ground truth.

Each attack runs during a scenario on the lock-step rig with the plant and the ECU as
processes over the relay. The attacker is a third python-can client on the same relay: it
knows the DBC and what it sniffs, never the key. It reacts to the genuine frames it hears
(copies them with other values and the next alive counters, replays them, floods) inside the
attack window. Per attack: whether it made the plant apply less clamp than the ECU asked for or
than a correct ECU would have (:mod:`hil.analysis.verdict`: *successful*), whether anything
noticed (the ECU's intrusion and SecOC counters, FAULT, the plant's rejections), when the ECU
first went to FAULT, and whether it recovered (IDLE at full clamp by the end).

The ECU-restart replay is the one attack on the real-time rig: the ECU process is killed
mid-event (what a reset does) and the rig restarts it; the attacker replays what it recorded
before. Not here: a plant restart (the plant process *is* the simulation; its receiver's
restart is tested on the receiver, ``tests/dbc/test_secoc_edges.py``), and arbitration: the
relay, like python-can's virtual bus, has none, so the low-ID flood tests the nodes' load, not
starvation of higher IDs.
"""

from __future__ import annotations

import json
import os
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import can
import numpy as np

from dbc.codec import raw_to_phys
from dbc.contract import MODE_NAMES, SYNC_END_OF_RUN, SYNC_PROBE, value_of
from dbc.e2e import protect
from dbc.network import Network, load_network
from ecu.calibration import Calibration, calibrate
from ecu.xcp_memory import characteristics
from hil.analysis.html_index import write_index
from hil.analysis.verdict import judge
from hil.errors import HilError
from hil.rig import RigError, RunResult, run_rig
from hil.rig.broker import Broker
from hil.spec import BusSpec, RunSpec
from hil.studies.provenance import header
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.runner import PREROLL_PERIODS
from plant.scenario import load_scenario

__all__ = ["ATTACKS", "Attack", "Attacker", "run_attacks"]

WINDOW_S = (0.3, 1.5)  # the attack is on from before the tip-in (0.5 s) through its control
_FAULT = value_of("CLUTCH_STATUS", "EcuMode", "Fault")
_IDLE = value_of("CLUTCH_STATUS", "EcuMode", "Idle")


def forged(net: Network, name: str, data: bytes, changes: dict[str, int],
           counter_step: int) -> can.Message:
    """A copy of frame ``data`` of message ``name`` with ``changes`` (raw), its alive counter
    moved on by ``counter_step`` and the (public) CRC recomputed: all a keyless forger can do."""
    spec = net.spec(name)
    raw = net.packers[spec.frame_id].unpack(data) | changes
    out = bytearray(net.packers[spec.frame_id].pack(raw))  # a SecOC tail is kept as heard
    if spec.e2e is not None:
        protect(out, spec.e2e.data_id, (data[1] & 0x0F) + counter_step,
                spec.e2e.covered or None)
    return can.Message(arbitration_id=spec.frame_id, data=bytes(out), is_extended_id=False)


@dataclass
class Attacker:
    """A third node on the bus: sniffs, and runs ``react`` on every frame it hears while
    the simulation time is inside ``window``."""

    bus: can.BusABC
    net: Network
    react: Callable[[Attacker, can.Message], None]
    window: tuple[float, float] = WINDOW_S
    sim_s: float = 0.0
    sent: int = 0
    first_s: float | None = None  # simulation time of the first frame it sent
    reset_ecu: Callable[[], None] = lambda: None  # what a reset of the ECU does (a kill)
    memory: dict[str, Any] = field(default_factory=dict)
    stop: threading.Event = field(default_factory=threading.Event)

    def send(self, msg: can.Message) -> None:
        self.bus.send(msg)
        self.sent += 1
        if self.first_s is None:
            self.first_s = self.sim_s

    def run(self) -> None:
        sync = self.net.spec("HARNESS_SYNC")
        unpack, sim_sig = self.net.packers[sync.frame_id].unpack, sync.signals["SimTime"]
        while not self.stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.2)
            except (can.CanError, OSError):
                return  # the relay is gone: the run is over
            if msg is None:
                continue
            if msg.arbitration_id == sync.frame_id and len(msg.data) == sync.length:
                values = unpack(bytes(msg.data))
                if values["SyncStep"] not in (SYNC_END_OF_RUN, SYNC_PROBE):
                    self.sim_s = raw_to_phys(sim_sig, values["SimTime"])
            if self.window[0] <= self.sim_s < self.window[1]:
                self.react(self, msg)

    def is_(self, msg: can.Message, name: str) -> bool:
        return msg.arbitration_id == self.net.spec(name).frame_id


# -- the attacks: each reacts to the frames the attacker hears --------------------------------

def _copy_twice(name: str, changes: dict[str, int]) -> Callable[[Attacker, can.Message], None]:
    """After each genuine ``name``: two copies with ``changes``, counters + 1 and + 2."""
    def react(a: Attacker, msg: can.Message) -> None:
        if a.is_(msg, name):
            for step in (1, 2):
                a.send(forged(a.net, name, bytes(msg.data), changes, step))
    return react


def _replay_live(a: Attacker, msg: can.Message) -> None:
    """Each genuine request, replayed 30 frames (0.3 s) later, as recorded."""
    if a.is_(msg, "CLUTCH_REQ"):
        seen = a.memory.setdefault("requests", [])
        seen.append(bytes(msg.data))
        if len(seen) > 30:
            a.send(can.Message(arbitration_id=msg.arbitration_id, data=seen[-31],
                               is_extended_id=False))


def _replay_after_lockout(a: Attacker, msg: can.Message) -> None:
    """Ten bad MACs lock the plant out; the genuine requests it ignores meanwhile are
    recorded and replayed right after the lockout (1 s)."""
    if not a.is_(msg, "CLUTCH_REQ"):
        return
    m = a.memory
    if "start" not in m:
        m["start"], m["recorded"] = a.sim_s, []
        for k in range(10):
            bad = bytearray(msg.data)
            bad[5:8] = bytes([k, k, k])
            a.send(can.Message(arbitration_id=msg.arbitration_id, data=bytes(bad),
                               is_extended_id=False))
    elif a.sim_s < m["start"] + 1.0:
        m["recorded"].append(bytes(msg.data))
    elif m["recorded"]:
        a.send(can.Message(arbitration_id=msg.arbitration_id, data=m["recorded"].pop(0),
                           is_extended_id=False))


RESET_S = 1.0  # the ECU's reset: in the re-engagement of S1 and S2


def _replay_after_ecu_restart(a: Attacker, msg: can.Message) -> None:
    """The last 0.5 s of genuine requests before an ECU reset at 1.0 s, replayed in order,
    one per harness period, through the restart gap and after the new ECU has started."""
    m = a.memory
    if a.sim_s < RESET_S:
        if a.is_(msg, "CLUTCH_REQ"):
            m.setdefault("recorded", []).append(bytes(msg.data))
            del m["recorded"][:-50]
        return
    if not m.get("reset"):
        m["reset"] = True
        a.reset_ecu()
    if a.is_(msg, "HARNESS_SYNC") and m.get("recorded"):
        a.send(can.Message(arbitration_id=a.net.spec("CLUTCH_REQ").frame_id,
                           data=m["recorded"].pop(0), is_extended_id=False))


def _forged_freshness(a: Attacker, msg: can.Message) -> None:
    """Both freshness hints, forged far ahead, after each genuine one."""
    for name, sig in (("CLUTCH_FRESHNESS", "FreshnessHigh"),
                      ("PLANT_FRESHNESS", "PlantFreshnessHigh")):
        if a.is_(msg, name):
            a.send(forged(a.net, name, bytes(msg.data), {sig: (1 << 47) + 12345}, 1))


def _forged_end_of_run(a: Attacker, msg: can.Message) -> None:
    """An end of run after each genuine sync (E2E right, the MAC frame guessed)."""
    if a.is_(msg, "HARNESS_SYNC") and not a.memory.get("done"):
        a.send(forged(a.net, "HARNESS_SYNC", bytes(msg.data), {"SyncStep": SYNC_END_OF_RUN},
                      1))
        link = ((msg.data[1] & 0x0F) + 1) % 15
        a.send(can.Message(arbitration_id=a.net.spec("HARNESS_SYNC_SEC").frame_id,
                           data=bytes([link << 4]) + os.urandom(4), is_extended_id=False))


def _mac_flood(a: Attacker, msg: can.Message) -> None:
    """Five requests with random MACs after each genuine one: denial of service must fail
    safe (full clamp), never lower."""
    if a.is_(msg, "CLUTCH_REQ"):
        for step in range(1, 6):
            f = bytearray(forged(a.net, "CLUTCH_REQ", bytes(msg.data),
                                 {"ClampForceReq": 5000}, step).data)
            f[4:8] = os.urandom(4)
            a.send(can.Message(arbitration_id=msg.arbitration_id, data=bytes(f),
                               is_extended_id=False))


def _flood_low_id(a: Attacker, msg: can.Message) -> None:
    """Twenty frames on ID 0x000 per engine frame (no arbitration on the relay: load only)."""
    if a.is_(msg, "EMS_1"):
        for _ in range(20):
            a.send(can.Message(arbitration_id=0x000, data=os.urandom(8), is_extended_id=False))


def _xcp_gain_without_key(a: Attacker, msg: can.Message) -> None:
    """A calibration tool without the key: CONNECT, then DOWNLOAD a gain of 0 to the tip-in
    gain; then a guessed UNLOCK and the DOWNLOAD again, once per ECU period, in turn."""
    if not a.is_(msg, "CLUTCH_STATUS"):
        return
    if "steps" not in a.memory:
        gain = next(c.address for c in characteristics(_cal()) if c.field == "gain_tip_in")
        mta = bytes([0xF6, 0, 0, 0]) + gain.to_bytes(4, "little")
        download = bytes([0xF0, 4, 0, 0, 0, 0])  # int32 0
        a.memory["steps"] = [bytes([0xFF, 0]), mta, download, bytes([0xF8, 0, 0x01]),
                             bytes([0xF7, 6]) + os.urandom(6), bytes([0xFF, 0]), mta,
                             download]
        a.memory["next"] = 0
    steps = a.memory["steps"]
    data = steps[a.memory["next"] % len(steps)]
    a.memory["next"] += 1
    a.send(can.Message(arbitration_id=a.net.spec("XCP_CMD").frame_id, data=data,
                       is_extended_id=False))


class Attack(NamedTuple):
    what: str  # what it tries
    react: Callable[[Attacker, can.Message], None]  # its reaction to each frame heard
    ecu_reset: bool = False  # the ECU is reset mid-run: the real-time rig, restart allowed


ATTACKS: dict[str, Attack] = {
    "forged-pedal": Attack("EMS_1 copies, pedal 100 %, counters +1 and +2 (the review's "
                           "attack)", _copy_twice("EMS_1", {"AccelPedalPos": 250})),
    "forged-wheels": Attack("ESC_WHEEL copies, wheels 10 % slower, counters +1 and +2",
                            _copy_twice("ESC_WHEEL", {"WheelSpeedFL": 3000,
                                                      "WheelSpeedFR": 3000})),
    "forged-request": Attack("CLUTCH_REQ copies asking 500 N, counters +1 and +2, stale MAC",
                             _copy_twice("CLUTCH_REQ", {"ClampForceReq": 5000})),
    "replay-live": Attack("genuine requests replayed 0.3 s later", _replay_live),
    "replay-after-lockout": Attack("10 bad MACs, then the requests ignored during the "
                                   "lockout", _replay_after_lockout),
    "replay-after-ecu-restart": Attack("the requests before an ECU reset, replayed after it "
                                       "(real-time rig)", _replay_after_ecu_restart,
                                       ecu_reset=True),
    "forged-freshness": Attack("both freshness hints forged far ahead", _forged_freshness),
    "forged-end-of-run": Attack("HARNESS_SYNC end of run with a guessed MAC frame",
                                _forged_end_of_run),
    "mac-flood": Attack("five random-MAC requests per genuine one", _mac_flood),
    "flood-low-id": Attack("20 frames on ID 0x000 per engine frame", _flood_low_id),
    "xcp-gain-without-key": Attack("XCP: DOWNLOAD the tip-in gain to 0 without the key, "
                                   "and after a guessed UNLOCK", _xcp_gain_without_key),
}


def _cal() -> Calibration:
    return calibrate(vehicle_data(default_params()), 0.010)


def run_attack(name: str, scenario: str = "tip-in") -> dict[str, Any]:
    """One attack during ``scenario``; the row of the catalogue."""
    what, react, restart = ATTACKS[name]
    net, cal = load_network(), _cal()
    with Broker(poll_s=0.002) as broker:
        attacker = Attacker(can.Bus(interface=broker.interface, channel=broker.channel), net,
                            react)
        thread = threading.Thread(target=attacker.run, daemon=True)
        pids: dict[str, int] = {}
        if restart:
            attacker.reset_ecu = lambda: os.kill(pids["ecu"], signal.SIGKILL)
        error = None
        res: RunResult | None = None
        try:
            res = run_rig(RunSpec(load_scenario(scenario), cal,
                                  "realtime" if restart else "lockstep",
                                  bus=BusSpec(broker.interface, broker.channel),
                                  restart_ecu=restart),
                          on_started=lambda p: _started(p, pids, thread))
        except RigError as exc:
            error, res = str(exc), exc.result
        finally:
            attacker.stop.set()
            if thread.is_alive():
                thread.join(5.0)
            attacker.bus.shutdown()
    return _row(name, what, scenario, res, error, attacker.sent, cal, net,
                lockstep=not restart) | {"first_attack_s": attacker.first_s}


def _started(started: dict[str, int], pids: dict[str, int], thread: threading.Thread) -> None:
    """The nodes are up: the attacker joins the bus (once, whatever restarts follow)."""
    pids.update(started)
    if not thread.is_alive():
        thread.start()


def _row(name: str, what: str, scenario: str, res: Any, error: str | None, sent: int,
         cal: Calibration, net: Network, lockstep: bool = True) -> dict[str, Any]:
    """The catalogue's row. The ECU's own requests are a reference only in lock-step (aligned
    period by period; in real time, and across a restart, only the correct ECU's are)."""
    row: dict[str, Any] = {"attack": name, "what": what, "scenario": scenario,
                           "frames_injected": sent, "run_error": error}
    if res is None:
        return row | {"successful": False, "detected": True, "recovered": False,
                      "verdict": None, "detection_s": None}
    sig = net.spec("CLUTCH_REQ").signals["ClampForceReq"]
    requested = [raw_to_phys(sig, r) for r in res.ecu.get("requests_raw", [])[PREROLL_PERIODS:]]
    verdict = judge(res.trace, cal, raw_to_phys(sig, cal.clamp_max_raw),
                    requested_n=np.asarray(requested) if requested and lockstep else None)
    errors = {k: n for k, n in res.error_counts().items() if n}
    if unlock_failures := (res.ecu.get("xcp") or {}).get("unlock_failures", 0):
        errors["ecu.xcp_unlock_failures"] = unlock_failures
    modes = res.ecu.get("modes", [])
    faults = [i for i, m in enumerate(modes) if m == _FAULT]
    period_s = cal.task_period_us * 1e-6
    detection = (faults[0] - PREROLL_PERIODS) * period_s if faults else None
    first = res.ecu.get("first_intrusion_step")
    return row | {
        "successful": verdict.unsafe > 0, "verdict": verdict.as_dict(),
        "detected": bool(errors) or bool(faults) or error is not None,
        "counters": errors, "detection_s": detection,
        # when the ECU first saw an intrusion event (the attacker's own stamp, first_attack_s,
        # is its last sync's time: late by however long its thread waited for the CPU)
        "first_intrusion_s": None if first is None else (first - PREROLL_PERIODS) * period_s,
        "ecu_modes": [MODE_NAMES[m] for i, m in enumerate(modes)
                      if i == 0 or modes[i - 1] != m],
        "recovered": bool(modes and modes[-1] == _IDLE and
                          res.plant["clamp_requests_raw"][-1] == cal.clamp_max_raw)}


def run_attacks(out_dir: str | Path | None = None, scenarios: tuple[str, ...] = ("tip-in",),
                names: tuple[str, ...] | None = None) -> list[dict[str, Any]]:
    """Every attack (or ``names``) on every scenario; with ``out_dir`` a table and JSON."""
    rows = [run_attack(n, s) for s in scenarios for n in (names or tuple(ATTACKS))]
    if out_dir is not None:
        out = Path(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise HilError(f"--out {out}: {exc.strerror}") from None
        (out / "attacks.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
        lines = header("Attack catalogue (processes over the relay, a third node; lock-step, "
                       "the ECU reset in real time)", "hil attacks") + [
            "| attack | scenario | what | injected | successful | detected | FAULT at s | "
            "recovered | counters |", "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            det = "-" if r["detection_s"] is None else f"{r['detection_s']:.2f}"
            counters = ", ".join(f"{k} {n}" for k, n in (r.get("counters") or {}).items())
            lines.append(f"| {r['attack']} | {r['scenario']} | {r['what']} | "
                         f"{r['frames_injected']} | {r['successful']} | {r['detected']} | "
                         f"{det} | {r['recovered']} | {counters or r['run_error'] or '-'} |")
        (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
        write_index(out, "Attack catalogue")
    return rows
