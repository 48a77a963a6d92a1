"""Benchmark: the in-process loop (``--mil``) with the Python and the compiled plant.

    python bench/bench_mil.py [--repeats N] [--param law=paper]

Prints, for S1 closed loop with 60 s simulated:
* x real time of the loop alone (best and median of N runs in one process, the compiled
  plant's machine code already loaded) and of the whole command ``hil run tip-in --mil``
  (a fresh process: interpreter, imports, numba and its cache included);
* where a period's time goes (the ECU core's Python step against the rest);
* the plant's cost per step against a rough limit: the floating-point operations one step
  executes (counted in ``plant/physics.py``'s source) at one per cycle of this CPU's clock.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import os
import statistics
import subprocess
import sys
import time

from hil.params import build_calibration, parse_params
from hil.rig import mil
from plant import physics
from plant.params import default_params
from plant.runner import PlantRunner
from plant.scenario import load_scenario

DURATION_S = 60.0
#: a transcendental function (exp, sin, atan, tanh) counted as this many operations
TRANSCENDENTAL_FLOPS = 20
#: what one plant step runs with the clutch locked and the shaft in contact (the common step)
LOCKED_STEP = ("step_flat", "_actuator_force_n", "_engine_torque_nm", "_tyre",
               "_magic_formula_slope", "magic_formula_force_n", "_shaft_contact",
               "_resistance_n", "_bodies", "_solve")


_ECU: dict[str, object] = {}  # the ECU --param choices (main sets them)


def _loop_s(compiled: bool, repeats: int) -> list[float]:
    scenario = load_scenario("tip-in").with_overrides(duration_s=DURATION_S)
    cal = build_calibration(dict(_ECU))
    mil.run(scenario.with_overrides(duration_s=1.0), cal, compiled=compiled)  # warm
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mil.run(scenario, cal, compiled=compiled)
        walls.append(time.perf_counter() - t0)
    return walls


def _command_s(plant: str) -> float:
    env = dict(os.environ, ANTISHUFFLE_PLANT=plant)
    t0 = time.perf_counter()
    ecu = [a for p in _ECU.items() for a in ("--param", f"{p[0]}={p[1]}")]
    subprocess.run([sys.executable, "-m", "hil", "run", "tip-in", "--mil", "--param",
                    f"duration_s={DURATION_S:g}", *ecu], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _ecu_share(compiled: bool) -> tuple[float, int]:
    """Seconds in the ECU core's step over one 60 s run, and its steps (the core the loop
    makes, its step timed)."""
    spent = [0.0, 0]
    real = mil.make_core

    def timed_core(cal, name=None):  # type: ignore[no-untyped-def]
        core = real(cal, name)
        step = core.step

        def timed(x):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            out = step(x)
            spent[0] += time.perf_counter() - t0
            spent[1] += 1
            return out

        core.step = timed  # type: ignore[method-assign]
        return core

    mil.make_core = timed_core  # type: ignore[assignment]
    try:
        mil.run(load_scenario("tip-in").with_overrides(duration_s=DURATION_S),
                build_calibration(dict(_ECU)), compiled=compiled)
    finally:
        mil.make_core = real  # type: ignore[assignment]
    return spent[0], spent[1]


def _step_flops() -> int:
    """Arithmetic operations in the functions a locked step runs (each line once: a rough
    count, branches not taken included)."""
    total = 0
    for name in LOCKED_STEP:
        tree = ast.parse(inspect.getsource(getattr(physics, name)))
        for node in ast.walk(tree):
            if isinstance(node, ast.BinOp | ast.UnaryOp) or (
                    isinstance(node, ast.Compare)):
                total += 1
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                    getattr(node.func.value, "id", "") == "math":
                total += TRANSCENDENTAL_FLOPS
            elif isinstance(node, ast.Call) and getattr(node.func, "id", "") in ("min", "max",
                                                                                  "abs"):
                total += 1
    return total + 2 * 20  # _solve runs twice in some steps: a margin of one more solve


def _cpu_hz() -> float:
    try:
        with open("/proc/cpuinfo", encoding="ascii") as fh:
            mhz = [float(ln.split(":")[1]) for ln in fh if ln.startswith("cpu MHz")]
        return mhz[0] * 1e6 if mhz else 0.0
    except OSError:
        return 0.0


def _plant_step_s(compiled: bool, steps: int = 60_000) -> float:
    runner = PlantRunner(load_scenario("tip-in").with_overrides(duration_s=steps / 1000.0),
                         default_params(), compiled=compiled)
    runner.advance(4000.0, 10)  # warm
    t0 = time.perf_counter()
    while not runner.done:
        runner.advance(4000.0, 1000)
    return (time.perf_counter() - t0) / (steps - 10)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--param", action="append", default=[], help="ECU choices (law=paper)")
    args = ap.parse_args()
    _ECU.update(parse_params(args.param)[2])
    print(f"S1 closed loop, {DURATION_S:g} s simulated, in one process (--mil), "
          f"{' '.join(args.param) or 'shipped'} calibration; {args.repeats} runs each")
    for label, flag in (("python", False), ("compiled", True)):
        walls = _loop_s(flag, args.repeats)
        best, med = min(walls), statistics.median(walls)
        command = _command_s(label)
        print(f"  {label:>8} plant: loop {best * 1e3:.0f} ms best ({DURATION_S / best:.0f}x "
              f"real time), {med * 1e3:.0f} ms median ({DURATION_S / med:.0f}x); whole "
              f"command with start-up {command:.2f} s ({DURATION_S / command:.0f}x)")
    ecu_s, periods = _ecu_share(True)
    total = min(_loop_s(True, 3))
    print(f"  per ECU period (compiled plant): {total / periods * 1e6:.1f} us, of which the "
          f"ECU core's Python step {ecu_s / periods * 1e6:.1f} us "
          f"({ecu_s / total * 100:.0f} %)")
    flops, hz = _step_flops(), _cpu_hz()
    py, cc = _plant_step_s(False), _plant_step_s(True)
    limit = f"{flops / hz * 1e9:.0f} ns at {hz / 1e9:.2f} GHz" if hz else "unknown clock"
    print(f"  plant step: python {py * 1e6:.2f} us, compiled {cc * 1e9:.0f} ns (record "
          f"included); ~{flops} floating-point operations: a rough limit of {limit}, one "
          "per cycle")


if __name__ == "__main__":
    main()
