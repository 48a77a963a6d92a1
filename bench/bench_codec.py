"""Benchmark: microseconds per frame for encode+E2E and decode+check, raw and physical.

    python bench/bench_codec.py

Frames: EMS_1 (the ECU's busiest input). Each figure is the best of 5 repeats of 20 000 frames.
"""

from __future__ import annotations

import timeit

from dbc.codec import Receiver, Transmitter
from dbc.network import load_network

N = 20_000


def best_us(fn) -> float:
    return min(timeit.repeat(fn, number=N, repeat=5)) / N * 1e6


def main() -> None:
    net = load_network()
    tx = Transmitter(net)
    phys = {"EngineSpeed": 1500.0, "EngineTorqueActual": 10.0, "AccelPedalPos": 12.4}
    raw = {"EngineSpeed": 6000, "EngineTorqueActual": 1100, "AccelPedalPos": 31}
    print(f"encode + E2E, physical: {best_us(lambda: tx.encode('EMS_1', phys)):6.2f} us/frame")
    enc_raw = best_us(lambda: tx.encode("EMS_1", raw, raw=True))
    print(f"encode + E2E, raw:      {enc_raw:6.2f} us/frame")
    frames = [tx.encode("EMS_1", raw, raw=True) for _ in range(N)]
    rx = Receiver(net, ["EMS_1"])
    it = iter(range(10**9))

    def decode_raw() -> None:
        k = next(it)
        rx.receive(0x110, frames[k % N], k * 0.01)

    msg = net.db.get_message_by_name("EMS_1")

    def decode_phys() -> None:
        k = next(it)
        if rx.receive(0x110, frames[k % N], k * 0.01).accepted:
            msg.decode(frames[k % N])

    print(f"decode + check, raw:    {best_us(decode_raw):6.2f} us/frame")
    print(f"decode + check, phys:   {best_us(decode_phys):6.2f} us/frame")


if __name__ == "__main__":
    main()
