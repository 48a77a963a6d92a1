"""Benchmark: the rig. Lock-step speed over ``virtual`` (threads) and over the loopback broker
(processes); a 60 s real-time run's ECU cycle jitter, overruns and CPU use.

    python bench/bench_rig.py [--realtime-s 60] [--only-realtime]

Lock-step over the broker is timed both as a whole (process start-up included) and per
simulated second of the run proper (start-up subtracted via a 1 s run).
"""

from __future__ import annotations

import argparse
import time

from ecu.calibration import calibrate
from hil.rig import run_rig
from hil.rig.broker import Broker
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario


def _run(mode: str, interface: str | None, duration: float,
         channel: str | None = None, keep_awake: bool = True):
    scen = load_scenario("tip-in").with_overrides(duration_s=duration)
    cal = calibrate(vehicle_data(default_params()), 0.010)
    t0 = time.perf_counter()
    res = run_rig(RunSpec(scen, cal, mode, bus=BusSpec(interface, channel),
                          keep_awake=keep_awake))
    return time.perf_counter() - t0, res


def _steal_ticks() -> int:
    """CPU time the hypervisor gave to others while this VM wanted it (/proc/stat)."""
    try:
        with open("/proc/stat") as fh:
            return int(fh.readline().split()[8])
    except (OSError, IndexError, ValueError):
        return 0


def _per_period_budget() -> None:
    """Where a lock-step period goes in one process (the floor of ``virtual``): python-can's
    virtual bus per frame, our codec per frame, the plant's 10 steps, the ECU's step."""
    import timeit

    import can

    from dbc.codec import Receiver, Transmitter
    from dbc.network import load_network
    from ecu.core import initial_state, step
    from ecu.io import inputs_from_raw
    from plant.runner import PlantRunner

    net = load_network()
    tx, rx = Transmitter(net), Receiver(net, ["TCU_1"])
    raw = {"TransInputSpeed": 8000, "GearEngaged": 1, "ClampForceActual": 40000}
    fid = net.spec("TCU_1").frame_id
    a = can.Bus(interface="virtual", channel="budget")
    b = can.Bus(interface="virtual", channel="budget")
    msg = tx.message("TCU_1", raw, raw=True)

    def us(fn, n: int = 20000) -> float:
        return min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6

    bus_us = us(lambda: (a.send(msg), b.recv(0.0)))
    codec_us = us(lambda: rx.receive(fid, tx.encode("TCU_1", raw, raw=True), 0.0))
    runner = PlantRunner(load_scenario("tip-in").with_overrides(duration_s=200.0))
    plant_us = us(lambda: runner.advance(4000.0, 10), n=2000)
    cal = calibrate(vehicle_data(default_params()), 0.010)
    x = inputs_from_raw(runner.sensor_raw())  # the plant's own readings, all valid
    state = initial_state(cal)
    for _ in range(200):  # past INIT: histories full
        state, _ = step(state, x, cal)
    ecu_us = us(lambda: step(state, x, cal))
    a.shutdown()
    b.shutdown()
    frames = 9.2  # per period: 4 sensors, sync, request, status, diag, ack (+ 1/10 period)
    total = frames * (bus_us + codec_us) + plant_us + ecu_us
    print(f"lock-step period, one process: python-can virtual send+recv {bus_us:.1f} us and "
          f"codec encode+decode {codec_us:.1f} us per frame x {frames} frames, plant 10 steps "
          f"{plant_us:.0f} us, ECU core {ecu_us:.0f} us: {total:.0f} us before any node "
          f"logic = at most {10_000 / total:.0f}x real time")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--realtime-s", type=float, default=60.0)
    ap.add_argument("--only-realtime", action="store_true")
    args = ap.parse_args()
    kinds = () if args.only_realtime else ("relay", "remote")
    if not args.only_realtime:
        _per_period_budget()
        wall, _ = _run("lockstep", "virtual", 10.0)
        print(f"lock-step, virtual (one thread), 10 s simulated: {10.0 / wall:.1f}x "
              "real time")
    for kind in kinds:
        if kind == "relay":  # as `hil run --lockstep` does it: the rig starts the relay
            short, _ = _run("lockstep", None, 1.0)
            wall, _ = _run("lockstep", None, 10.0)
        else:
            with Broker(kind=kind) as b:
                short, _ = _run("lockstep", b.interface, 1.0, b.channel)
                wall, _ = _run("lockstep", b.interface, 10.0, b.channel)
        print(f"lock-step, {kind} broker (processes), 10 s simulated: "
              f"{10.0 / wall:.1f}x real time whole; {9.0 / (wall - short):.1f}x without "
              f"start-up")
    configs = [("relay", True), ("relay", False), ("remote", True)]
    for kind, awake in configs:
        steal = _steal_ticks()
        if kind == "relay":  # the rig starts its own relay, as `hil run` does
            wall, res = _run("realtime", None, args.realtime_s, keep_awake=awake)
            broker_pct = res.broker.get("cpu_pct")
        else:
            with Broker(kind=kind) as b:
                cpu0 = b.cpu_s() or 0.0
                wall, res = _run("realtime", b.interface, args.realtime_s, b.channel,
                                 keep_awake=awake)
                broker_pct = 100.0 * ((b.cpu_s() or 0.0) - cpu0) / wall
        jit = res.ecu["jitter_ms"]
        print(f"real time, {kind} broker, keep-awake {'on' if awake else 'off'}, "
              f"{args.realtime_s:g} s: ECU lateness p50 {jit['p50']:.3f} ms, "
              f"p99 {jit['p99']:.3f} ms, max {jit['max']:.3f} ms; missed ECU periods "
              f"{res.ecu['overruns']}; plant steps > 2 ms late {res.plant['overruns']} "
              f"(latest {res.plant.get('max_lateness_ms', 0.0):.1f} ms); CPU of one core: "
              f"plant {res.plant['cpu_pct']:.0f} %, ECU {res.ecu['cpu_pct']:.0f} %, "
              f"broker {broker_pct or 0.0:.0f} %; steal {_steal_ticks() - steal} ticks")


if __name__ == "__main__":
    main()
