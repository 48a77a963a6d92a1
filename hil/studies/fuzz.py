"""Fuzzing the nodes' receive paths: random frames into the ECU node and the plant node.

Random IDs, lengths and payloads, and frames with the IDs the node listens to and random
payloads, each fed through the node's real receive path (``handle``) with the node stepping
in between; no exception may escape and every output must stay in range. Hypothesis-driven,
seeded, reproducible.

    python -m hil.studies.fuzz --frames 100000        prints frames/s and what the nodes counted
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import can
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from dbc.contract import MODE_NAMES
from dbc.network import load_network
from dbc.secoc import SecOCKey, SecOCReceiver
from ecu.calibration import calibrate
from ecu.node import EcuNode
from hil.vehicle import vehicle_data
from plant.node import PlantNode
from plant.params import default_params
from plant.runner import PlantRunner
from plant.scenario import load_scenario

__all__ = ["FuzzFailureError", "fuzz_nodes", "main"]


class FuzzFailureError(AssertionError):
    """A fuzzed frame drove a node's output out of range."""

_NET = load_network()
_IDS = sorted(_NET.by_id)
FRAMES_PER_EXAMPLE = 50


_XCP_CMD = _NET.spec("XCP_CMD").frame_id
#: command codes the XCP slave handles (CONNECT first among them), and some it does not
_XCP_PIDS = [0xFF, 0xFE, 0xFD, 0xFC, 0xFB, 0xFA, 0xF8, 0xF7, 0xF6, 0xF5, 0xF4, 0xF0, 0xDF,
             0xDE, 0xDD, 0xDC, 0xDA, 0xD9, 0xD7, 0xD6, 0xD5, 0xD4, 0xD3, 0xE2, 0xE1, 0xE0,
             0xF1, 0xC0]


def frames() -> st.SearchStrategy[tuple[int, bytes, bool]]:
    """(id, payload, extended): anything, a known ID with a random payload, or an XCP command
    with random parameters."""
    any_id = st.integers(0, 0x7FF)
    known = st.sampled_from(_IDS)
    xcp = st.tuples(st.just(_XCP_CMD),
                    st.builds(lambda pid, rest: bytes([pid]) + rest, st.sampled_from(_XCP_PIDS),
                              st.binary(min_size=0, max_size=7)), st.just(False))
    return st.one_of(st.tuples(st.one_of(any_id, known, known),
                               st.binary(min_size=0, max_size=8),
                               st.sampled_from([False, False, False, True])), xcp)


class _Nodes:
    def __init__(self, channel: str) -> None:
        self.ecu_bus = can.Bus(interface="virtual", channel=channel)
        self.plant_bus = can.Bus(interface="virtual", channel=channel)
        cal = calibrate(vehicle_data(default_params()), 0.010)
        self.cal = cal
        self.ecu = EcuNode(cal, self.ecu_bus, _NET, xcp_secret=bytes(16))  # XCP slave on
        runner = PlantRunner(load_scenario("tip-in"), network=_NET)
        self.plant = PlantNode(runner, self.plant_bus, _NET,
                               secoc=SecOCReceiver(SecOCKey(bytes(16))))
        self.full = runner.params.clamp_force_max_n
        self.t = 0.0
        self.count = 0

    def feed(self, batch: Sequence[tuple[int, bytes, bool]]) -> None:
        for fid, data, ext in batch:
            msg = can.Message(arbitration_id=fid, data=data, is_extended_id=ext)
            self.ecu.handle(msg, self.t)
            self.plant.handle(msg, self.t)
            self.count += 1
            self.t += 0.001
            if self.count % 10 == 0:
                out = self.ecu.step(self.t)
                self.plant.update_command(self.t)
                self._check(out.clamp_force_req_raw, out.mode, self.plant.cmd_n)
        # keep the virtual queues empty
        while self.ecu_bus.recv(0.0) is not None or self.plant_bus.recv(0.0) is not None:
            pass

    def _check(self, request_raw: int, mode: int, command_n: float) -> None:
        """Every output in range, whatever came in (not an ``assert``: ``python -O`` would
        drop it)."""
        if not 0 <= request_raw <= self.cal.clamp_max_raw:
            raise FuzzFailureError(f"ECU clamp request {request_raw} raw: expected 0 to "
                              f"{self.cal.clamp_max_raw}")
        if mode not in MODE_NAMES:
            raise FuzzFailureError(f"ECU mode {mode}: expected one of {sorted(MODE_NAMES)}")
        if not 0.0 <= command_n <= self.full:
            raise FuzzFailureError(f"plant clamp command {command_n} N: expected 0 to {self.full}")
        if self.ecu.cal != self.cal or self.ecu.xcp_memory.pending is not None:
            raise FuzzFailureError("ECU calibration changed by fuzzed XCP frames without a key")

    def close(self) -> None:
        self.ecu_bus.shutdown()
        self.plant_bus.shutdown()


def fuzz_nodes(total_frames: int, seed_value: int = 20261214) -> _Nodes:
    """Feed ``total_frames`` random frames; raises AssertionError on an out-of-range output."""
    nodes = _Nodes(f"fuzz-{seed_value}")
    examples = max(1, total_frames // FRAMES_PER_EXAMPLE)

    @seed(seed_value)
    @settings(max_examples=examples, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(frames(), min_size=FRAMES_PER_EXAMPLE, max_size=FRAMES_PER_EXAMPLE))
    def run(batch: list[tuple[int, bytes, bool]]) -> None:
        nodes.feed(batch)

    try:
        run()
    finally:
        nodes.close()
    return nodes


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.studies.fuzz")
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=20261214)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    nodes = fuzz_nodes(args.frames, args.seed)
    wall = time.perf_counter() - t0
    rx = nodes.ecu.rx
    print(f"{nodes.count} frames into the ECU node and the plant node in {wall:.1f} s "
          f"({nodes.count / wall:.0f} frames/s): no exception, every output in range")
    print(f"  ECU: unknown/malformed {rx.unknown_frames}, E2E per message "
          f"{nodes.ecu.e2e_counts()}, XCP responses {nodes.ecu.stats.sent.get('XCP_RES', 0)}"
          f", failed unlocks {nodes.ecu.xcp.unlock_failures if nodes.ecu.xcp else 0}")
    print(f"  plant: request E2E errors {nodes.plant.stats.request_e2e_errors}, SecOC "
          f"rejected {nodes.plant.stats.requests_rejected}, unknown "
          f"{nodes.plant.stats.unknown_frames + nodes.plant.rx.unknown_frames}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
