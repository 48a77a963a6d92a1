"""Benchmark: what the XCP slave costs the ECU node per task period.

    python bench/bench_xcp.py [--steps N]        (ANTISHUFFLE_ECU_CORE=c: the C core)

The ECU node (``ecu.node.EcuNode``) steps N times on python-can's virtual bus with no plant
(its inputs time out: FAULT, a full step all the same), three ways: no XCP slave; the slave
connected but idle (the memory map is refreshed after every step); and a DAQ list of five
measurements running on the task event (three DTO frames per step). Each is timed five
times; the best run's mean per step is printed, and the extra over no XCP.
"""

from __future__ import annotations

import argparse
import struct
import time

import can

from dbc.network import load_network
from ecu.node import EcuNode
from ecu.xcp import RESOURCE_DAQ, unlock_key
from hil.params import build_calibration

SECRET = b"bench" * 4
NAMES = ("EcuMode", "ClampForceReq", "AccelMeasured", "SlipSpeed", "state_integ")


def _node(xcp: bool, daq: bool, channel: str) -> tuple[EcuNode, can.BusABC]:
    bus = can.Bus(interface="virtual", channel=channel)
    sink = can.Bus(interface="virtual", channel=channel)  # a listener: frames go somewhere
    node = EcuNode(build_calibration({}), bus, load_network(), xcp_secret=SECRET if xcp else None)
    if daq:
        s = node.xcp
        assert s is not None
        s.command(bytes([0xFF, 0]))
        seed = s.command(bytes([0xF8, 0, RESOURCE_DAQ]))[0][2:]
        key = unlock_key(SECRET, seed, RESOURCE_DAQ)
        s.command(bytes([0xF7, len(key)]) + key)
        by = {m.name: m for m in node.xcp_memory.meas}
        odts = [[by["EcuMode"], by["ClampForceReq"]],
                [by["AccelMeasured"], by["SlipSpeed"]], [by["state_integ"]]]
        s.command(bytes([0xD5, 0]) + struct.pack("<H", 1))
        s.command(bytes([0xD4, 0, 0, 0, len(odts)]))
        for i, odt in enumerate(odts):
            s.command(bytes([0xD3, 0, 0, 0, i, len(odt)]))
            s.command(bytes([0xE2, 0, 0, 0, i, 0]))
            for m in odt:
                s.command(bytes([0xE1, 0xFF, m.size, 0]) + struct.pack("<I", m.address))
        s.command(bytes([0xE0, 0x10, 0, 0, 0, 0, 1, 0]))
        s.command(bytes([0xDE, 1, 0, 0]))
    return node, sink


def _time(xcp: bool, daq: bool, steps: int, k: int) -> float:
    node, sink = _node(xcp, daq, f"bench-xcp-{k}")
    t0 = time.perf_counter()
    for i in range(steps):
        node.step(i * 0.01)
    per = (time.perf_counter() - t0) / steps
    node.bus.shutdown()
    sink.shutdown()
    return per


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    figures = {}
    for k, (label, xcp, daq) in enumerate((("no XCP slave", False, False),
                                           ("XCP connected, idle", True, False),
                                           ("XCP, DAQ of 5 running", True, True))):
        figures[label] = min(_time(xcp, daq, args.steps, 10 * k + r) for r in range(5))
    base = figures["no XCP slave"]
    node, sink = _node(False, False, "bench-xcp-name")
    core = node.core.name
    node.bus.shutdown()
    sink.shutdown()
    print(f"ECU node step ({core} core, virtual bus, {args.steps} steps, best of 5):")
    for label, per in figures.items():
        extra = "" if per is base else f"  (+{(per - base) * 1e6:.1f} us, " \
                                        f"{(per - base) / 0.010 * 100:.2f} % of a 10 ms period)"
        print(f"  {label:24s} {per * 1e6:8.1f} us{extra}")


if __name__ == "__main__":
    main()
