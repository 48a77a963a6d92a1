"""Benchmark: microseconds per ECU step and closed-loop simulated seconds per wall second.

    python bench/bench_ecu.py

The ECU step is timed on the input trace of a real S1 run (so every mode is exercised); the
closed loop is S1 stretched to 10 s simulated, plant at 1 ms, ECU at 10 ms, in one process.
"""

from __future__ import annotations

import time

from ecu.calibration import calibrate
from ecu.core import initial_state, step
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario


def main() -> None:
    cal = calibrate(vehicle_data(default_params()), 0.010)
    log: list = []
    scenario = load_scenario("tip-in")
    run(scenario, cal, ecu_log=log)
    inputs = [x for x, _ in log]
    best = float("inf")
    for _ in range(5):
        st = initial_state(cal)
        t0 = time.perf_counter()
        for x in inputs:
            st, _ = step(st, x, cal)
        best = min(best, (time.perf_counter() - t0) / len(inputs))
    print(f"ECU step: {best * 1e6:.1f} us/step over {len(inputs)} steps of S1")
    long = scenario.with_overrides(duration_s=10.0)
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        run(long, cal)
        walls.append(time.perf_counter() - t0)
    print(f"closed loop S1, 10 s simulated: {10.0 / min(walls):.1f}x real time "
          f"(best of 3, {min(walls):.2f} s wall)")


if __name__ == "__main__":
    main()
