"""The plant node on a python-can bus, without an ECU: it will not start a run alone when told
to wait for one, and it says so in one line."""

import can
import pytest

from dbc.network import load_network
from plant.node import PROBE, NodeError, PlantNode
from plant.runner import PlantRunner
from plant.scenario import load_scenario


@pytest.fixture
def node_and_watcher():
    net = load_network()
    bus = can.Bus(interface="virtual", channel="plant-node-test")
    watch = can.Bus(interface="virtual", channel="plant-node-test")
    runner = PlantRunner(load_scenario("tip-in").with_overrides(duration_s=1.0), network=net)
    yield PlantNode(runner, bus, net), watch, net
    bus.shutdown()
    watch.shutdown()


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_no_ecu_no_run(node_and_watcher, mode):
    node, watch, net = node_and_watcher
    with pytest.raises(NodeError, match="no ECU answered on the bus within 0.2 s"):
        if mode == "lockstep":
            node.run_lockstep(preroll=1, ready_timeout_s=0.2)
        else:
            node.run_realtime(wait_ecu_s=0.2)
    assert node.runner.k == 0  # not one step integrated
    sync_id = net.spec("HARNESS_SYNC").frame_id
    seen = [m for m in iter(lambda: watch.recv(0.0), None) if m.arbitration_id == sync_id]
    assert seen and all(net.packers[sync_id].unpack(bytes(m.data))["SyncStep"] == PROBE
                        for m in seen)
