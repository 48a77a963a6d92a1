"""The ECU node in real time on a python-can bus: it steps on the harness's period marker,
right after the period's frames (not at a free-running deadline up to a period later), and
answers a probe with its SecOC freshness hint."""

import threading
import time

import can
import pytest

from dbc.codec import Transmitter
from dbc.network import load_network
from dbc.secoc import SecOCKey, SecOCReceiver, SecOCSender
from ecu.calibration import calibrate
from ecu.node import END_OF_RUN, PROBE, EcuNode
from hil.vehicle import vehicle_data
from plant.params import default_params

pytestmark = pytest.mark.realtime  # its steps are timed against the wall clock

NET = load_network()
CAL = calibrate(vehicle_data(default_params()), 0.010)
REQ_ID = NET.spec("CLUTCH_REQ").frame_id
FRESH_ID = NET.spec("CLUTCH_FRESHNESS").frame_id
ACK_ID = NET.spec("HARNESS_SYNC_ACK").frame_id


def _ecu_on(channel: str, key: SecOCKey | None = None):
    bus = can.Bus(interface="virtual", channel=channel)
    node = EcuNode(CAL, bus, NET, SecOCSender(key) if key else None)
    thread = threading.Thread(target=node.run_realtime, kwargs={"max_s": 5.0}, daemon=True)
    return node, bus, thread


def _next(harness: can.BusABC, frame_id: int, timeout_s: float = 2.0) -> can.Message:
    while True:
        msg = harness.recv(timeout=timeout_s)
        assert msg is not None, f"no frame 0x{frame_id:X} within {timeout_s} s"
        if msg.arbitration_id == frame_id:
            return msg


def test_the_ecu_steps_once_per_marker_right_after_it():
    node, bus, thread = _ecu_on("ecu-marker")
    harness = can.Bus(interface="virtual", channel="ecu-marker")
    tx = Transmitter(NET)
    try:
        thread.start()
        # free running until the first marker. The first frame waits for the node's
        # real-time section: mlockall and a full collection of this whole pytest process
        # took over 2 s late in a full suite run
        _next(harness, REQ_ID, timeout_s=30.0)
        # markers 15 ms apart: a free-running 10 ms ECU would step 1.5 times per marker. The
        # first ones may fall within half a period of a free-running step and then belong to
        # it (no double step): the schedule has locked on after three.
        start = time.monotonic()
        steps0 = 0
        for index in range(33):
            while (left := start + 0.015 * index - time.monotonic()) > 0:  # the pace
                harness.recv(timeout=left)
            if index == 3:
                steps0 = node.stats.steps
            sent = time.monotonic()
            harness.send(tx.message("HARNESS_SYNC", {"SyncStep": index, "SimTime": 0},
                                    raw=True))
            if index >= 3:
                _next(harness, REQ_ID)
                assert time.monotonic() - sent < 0.010, index  # on the marker
        harness.send(tx.message("HARNESS_SYNC", {"SyncStep": END_OF_RUN, "SimTime": 0},
                                raw=True))
        thread.join(5.0)
        assert not thread.is_alive()
        assert node.stats.steps - steps0 == 30  # one step per marker, none in between
        assert node.stats.overruns == 0
    finally:
        bus.shutdown()
        harness.shutdown()


def test_a_probe_is_answered_with_the_freshness_hint_first():
    key = SecOCKey(bytes(range(16)))
    node, bus, thread = _ecu_on("ecu-probe", key)
    harness = can.Bus(interface="virtual", channel="ecu-probe")
    tx = Transmitter(NET)
    try:
        thread.start()
        _next(harness, REQ_ID, timeout_s=30.0)  # after the real-time section's set-up
        receiver = SecOCReceiver(key)  # a receiver that starts after its sender
        harness.send(tx.message("HARNESS_SYNC", {"SyncStep": PROBE, "SimTime": 0}, raw=True))
        seen = []
        while not seen or seen[-1].arbitration_id != ACK_ID:
            seen.append(_next_any(harness))
        hints = [m for m in seen if m.arbitration_id == FRESH_ID]
        assert hints, "no CLUTCH_FRESHNESS before the probe's answer"
        high = NET.packers[FRESH_ID].unpack(bytes(hints[-1].data))["FreshnessHigh"]
        receiver.sync("CLUTCH_FRESHNESS", high)
        layout = NET.spec("CLUTCH_REQ").secoc
        assert receiver.verify(layout, bytes(_next(harness, REQ_ID).data), 0.0)
        assert receiver.stats.mac_failures == 0
        harness.send(tx.message("HARNESS_SYNC", {"SyncStep": END_OF_RUN, "SimTime": 0},
                                raw=True))
        thread.join(5.0)
    finally:
        bus.shutdown()
        harness.shutdown()


def _next_any(harness: can.BusABC) -> can.Message:
    msg = harness.recv(timeout=2.0)
    assert msg is not None
    return msg
