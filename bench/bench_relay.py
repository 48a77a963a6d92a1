"""The frame relay's one-way latency between two clients, alone and with the relay full of
other clients, one of which never reads (the bound a slow client may cost the others).

    python bench/bench_relay.py [--frames 2000]
"""

from __future__ import annotations

import argparse
import socket
import time

import can

from canlink.relay import MAX_CLIENTS
from hil.rig.broker import Broker


def _latency_ms(a: can.BusABC, b: can.BusABC, frames: int) -> tuple[float, float, float]:
    lat = []
    for i in range(frames):
        t = time.perf_counter()
        a.send(can.Message(arbitration_id=0x120, data=i.to_bytes(4, "little"),
                           is_extended_id=False))
        msg = b.recv(5.0)
        assert msg is not None
        lat.append((time.perf_counter() - t) * 1e3)
    lat.sort()
    return lat[len(lat) // 2], lat[int(0.99 * len(lat))], lat[-1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=2000)
    args = ap.parse_args()
    with Broker() as relay:
        a = can.Bus(interface="relay", channel=relay.channel)
        b = can.Bus(interface="relay", channel=relay.channel)
        p50, p99, worst = _latency_ms(a, b, args.frames)
        print(f"two clients: one-way latency p50 {p50:.3f} ms, p99 {p99:.3f} ms, "
              f"max {worst:.3f} ms")
        silent = socket.create_connection(("127.0.0.1", relay.port))  # never reads
        idle = [can.Bus(interface="relay", channel=relay.channel)
                for _ in range(MAX_CLIENTS - 3)]
        p50, p99, worst = _latency_ms(a, b, args.frames)
        print(f"{MAX_CLIENTS} clients (the limit; {len(idle)} reading nothing, one never "
              f"reading): p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {worst:.3f} ms")
        for bus in (a, b, *idle):
            bus.shutdown()
        silent.close()


if __name__ == "__main__":
    main()
