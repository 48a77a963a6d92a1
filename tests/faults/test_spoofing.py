"""A third node on the bus: well-formed, CRC-correct requests and replayed genuine frames must
not change the clamp force (SecOC), and the broker is not reachable from other hosts."""

from pathlib import Path

import can
import pytest

from dbc.codec import Transmitter
from dbc.e2e import protect
from dbc.network import load_network
from dbc.secoc import SecOCKey, SecOCReceiver, SecOCSender
from ecu.calibration import calibrate
from ecu.node import EcuNode
from hil.rig.broker import Broker
from hil.vehicle import vehicle_data
from plant.node import PlantNode
from plant.params import default_params
from plant.runner import PREROLL_PERIODS as PREROLL_STEPS
from plant.runner import PlantRunner
from plant.scenario import load_scenario

NET = load_network()
CAL = calibrate(vehicle_data(default_params()), 0.010)
REQ_ID = NET.spec("CLUTCH_REQ").frame_id


class Rig:
    """Plant and ECU on one virtual channel, stepped in lock-step by hand, plus an attacker."""

    def __init__(self, channel: str, scenario: str = "tip-in", **overrides) -> None:
        key = SecOCKey(bytes(range(16)))
        self.buses = [can.Bus(interface="virtual", channel=channel) for _ in range(3)]
        runner = PlantRunner(load_scenario(scenario).with_overrides(**overrides), network=NET)
        self.plant = PlantNode(runner, self.buses[0], NET, secoc=SecOCReceiver(key))
        self.ecu = EcuNode(CAL, self.buses[1], NET, SecOCSender(key))
        self.attacker = self.buses[2]
        self.seen: list[can.Message] = []
        self.commands: list[float] = []

    def period(self, index: int, inject=lambda seen: ()) -> None:
        """One lock-step period; ``inject(seen)`` gives the attacker's frames, sent after it
        has heard this period's genuine request."""
        p = self.plant
        p.publish()
        p.send_sync(index, p.runner.t_s)
        self.ecu.poll_lockstep()
        while (m := self.attacker.recv(0.0)) is not None:
            if m.arbitration_id == REQ_ID:
                self.seen.append(m)
        for msg in inject(self.seen):
            self.attacker.send(msg)
        while (m := p.bus.recv(0.0)) is not None:
            p.handle(m, p.runner.t_s)
        p.update_command(p.runner.t_s)
        self.commands.append(p.cmd_n)
        if index >= PREROLL_STEPS:
            p.runner.advance(p.cmd_n, 10)

    def close(self) -> None:
        for b in self.buses:
            b.shutdown()


def forged(tx: Transmitter, last_genuine: can.Message, force_raw: int) -> can.Message:
    """A request with a correct E2E CRC and the next counter after the genuine one."""
    counter = (last_genuine.data[1] & 0x0F) + 1
    tx.counters["CLUTCH_REQ"] = counter - 1
    return tx.message("CLUTCH_REQ", {"ClampForceReq": force_raw}, raw=True)


def test_injected_crc_correct_requests_cannot_open_the_clutch():
    rig = Rig("spoof", duration_s=1.0, event_s=0.9)  # no event within the attack: ECU idle
    tx = Transmitter(NET)
    try:
        for i in range(PREROLL_STEPS + 80):
            attack = i > PREROLL_STEPS
            rig.period(i, lambda seen, a=attack: [forged(tx, seen[-1], 0)] if a and seen else [])
    finally:
        rig.close()
    assert min(rig.commands[PREROLL_STEPS:]) == 4000.0  # full clamp throughout
    assert rig.plant.stats.requests_rejected >= 70
    sec = rig.plant.secoc.stats
    assert sec.mac_failures == 10 and sec.locked_out >= 60  # rate-limited after 10 failures


def _recorded_low_clamp_requests() -> list[can.Message]:
    first = Rig("replay-a")  # a real tip-in: record the low-clamp requests
    try:
        for i in range(PREROLL_STEPS + 70):
            first.period(i)
    finally:
        first.close()
    return [m for m in first.seen if int.from_bytes(m.data[2:4], "little") < 30000]


@pytest.mark.parametrize("refresh_e2e", [False, True])
def test_replayed_genuine_frames_are_rejected(refresh_e2e):
    """Replayed as recorded, or with the E2E counter and CRC rewritten to fit the live stream
    (then only SecOC can tell, by the MAC over the changed bytes or the stale freshness)."""
    low = _recorded_low_clamp_requests()
    assert len(low) >= 5
    replayed = len(low)
    second = Rig(f"replay-b-{refresh_e2e}", duration_s=1.5, event_s=1.4)  # ECU idle
    e2e = NET.spec("CLUTCH_REQ").e2e

    def inject(seen, frame):
        if frame is None:
            return []
        data = bytearray(frame.data)
        if refresh_e2e:
            protect(data, e2e.data_id, (seen[-1].data[1] & 0x0F) + 1, e2e.covered)
        return [can.Message(arbitration_id=REQ_ID, data=data, is_extended_id=False)]

    try:
        for i in range(PREROLL_STEPS + 40):
            frame = low.pop(0) if i > PREROLL_STEPS and low else None
            second.period(i, lambda seen, f=frame: inject(seen, f))
    finally:
        second.close()
    assert min(second.commands[PREROLL_STEPS:]) == 4000.0
    st = second.plant.stats
    if refresh_e2e:
        assert st.requests_rejected >= replayed  # SecOC refused every one
    else:
        assert st.request_e2e_errors + st.requests_rejected >= replayed


def _listening_addresses(port: int) -> set[str]:
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        path = Path(table)
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if int(p, 16) == port and state == "0A":  # LISTEN
                found.add(addr)
    return found


@pytest.mark.parametrize("kind", ["relay", "remote"])
def test_broker_listens_on_loopback_only(kind):
    with Broker(kind=kind) as broker:
        assert broker.host == "127.0.0.1"
        addrs = _listening_addresses(broker.port)
    assert addrs == {"0100007F"}  # 127.0.0.1, little-endian hex; not 0.0.0.0


@pytest.mark.parametrize("bad", [b"", b"\x00" * 7, b"\xff" * 8])
def test_garbage_requests_keep_the_safe_default(bad):
    rig = Rig(f"garbage-{len(bad)}-{bad[:1].hex()}", duration_s=1.0, event_s=0.9)
    try:
        for i in range(PREROLL_STEPS + 20):
            junk = [can.Message(arbitration_id=REQ_ID, data=bad, is_extended_id=False)] \
                if i > PREROLL_STEPS else []
            rig.period(i, lambda seen, j=junk: j)
    finally:
        rig.close()
    assert min(rig.commands[PREROLL_STEPS:]) == 4000.0
