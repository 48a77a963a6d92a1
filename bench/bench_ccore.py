"""Benchmark: the C core against the Python core.

    python bench/bench_ccore.py          (needs gcc; valgrind for the instruction counts)

* one step, on the inputs of a real S1 event (feed-forward law, every mode exercised): the
  Python core, the C core through cffi (``ecu.ccore.CCore``), and the C core in a pure C loop
  (``bench/c/ccore_loop.c``, -O2);
* machine instructions per step (callgrind, the C loop run with 1 and 11 repeats: the
  difference over 10 x the steps, so start-up drops out), mean and the event's first step
  (from runs that differ by that one step);
* the in-process loop's x real time with each core (S1 stretched to 60 s simulated, the
  compiled plant);
* the object's size (text/data/bss) and the state's bytes.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ecu import ccore
from ecu.calibration import calibrate
from ecu.core import initial_state, step
from hil.rig.mil import run
from hil.studies.report import _timed
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "ecu" / "c"


def _best(fn, repeat: int = 5) -> float:
    return _timed(fn, repeat)


def _stdin_bytes(cal, inputs) -> bytes:
    m = ccore.load()
    data = bytearray(m.ffi.buffer(ccore.c_calibration(cal, m)))
    for x in inputs:
        data += m.ffi.buffer(ccore._c_inputs(x, m))
    return bytes(data)


def _callgrind_instructions(exe: Path, data: bytes, repeat: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        str(exe), str(repeat)], input=data, capture_output=True, check=True)
        text = out.read_text()
    return int(re.search(r"^summary:\s+(\d+)", text, re.M).group(1))


def main() -> None:
    if not ccore.available():
        sys.exit(f"bench_ccore: {ccore.unavailable_reason()}")
    cal = calibrate(vehicle_data(default_params()), 0.010, law="feedforward")
    log: list = []
    run(load_scenario("tip-in"), cal, ecu_log=log)
    inputs = [x for x, _ in log]
    n = len(inputs)

    def python_steps() -> None:
        st = initial_state(cal)
        for x in inputs:
            st, _ = step(st, x, cal)

    def c_steps() -> None:
        core = ccore.CCore(cal)
        for x in inputs:
            core.step(x)

    t_py, t_c = _best(python_steps) / n, _best(c_steps) / n
    print(f"one step over {n} steps of S1 (feed-forward law):")
    print(f"  Python core           {t_py * 1e6:8.2f} us")
    print(f"  C core through cffi   {t_c * 1e6:8.2f} us  ({t_py / t_c:.1f}x)")
    gcc = shutil.which("gcc")
    data = _stdin_bytes(cal, inputs)
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "loop"
        if gcc:
            subprocess.run([gcc, "-std=c99", "-O2", "-I", str(C_DIR), str(C_DIR / "ecu_core.c"),
                            str(ROOT / "bench" / "c" / "ccore_loop.c"), "-o", str(exe)],
                           check=True)
            ns = min(float(subprocess.run([str(exe), "2000"], input=data, capture_output=True,
                                          check=True, text=False).stdout.split()[0])
                     for _ in range(3))
            print(f"  C core in a C loop    {ns / 1000:8.3f} us  ({t_py * 1e9 / ns:.0f}x)")
            obj = Path(tmp) / "ecu_core.o"
            subprocess.run([gcc, "-std=c99", "-O2", "-c", str(C_DIR / "ecu_core.c"), "-o",
                            str(obj)], check=True)
            size = subprocess.run(["size", str(obj)], capture_output=True, text=True,
                                  check=True).stdout.splitlines()[1].split()
            m = ccore.load()
            print(f"object (gcc -O2, x86-64): text {size[0]} B, data {size[1]} B, bss {size[2]} B;"
                  f" ecu_state_t {m.ffi.sizeof('ecu_state_t')} B, ecu_cal_t "
                  f"{m.ffi.sizeof('ecu_cal_t')} B")
            if shutil.which("valgrind"):
                per_step = (_callgrind_instructions(exe, data, 11)
                            - _callgrind_instructions(exe, data, 1)) / (10 * n)
                start = next(i for i, (_, o) in enumerate(log) if o.mode not in (0, 1))

                def cost(k: int) -> float:  # of k steps from power-up, start-up excluded
                    d = _stdin_bytes(cal, inputs[:k])
                    return (_callgrind_instructions(exe, d, 11)
                            - _callgrind_instructions(exe, d, 1)) / 10

                worst = round(cost(start + 1) - cost(start))
                print(f"instructions per step (callgrind): mean {per_step:.0f}; the event's "
                      f"first step {worst}")
            else:
                print("instructions: valgrind not found, skipped")
        else:
            print("  C loop, size, instructions: gcc not found, skipped")
    long = load_scenario("tip-in").with_overrides(duration_s=60.0)
    for core in ("python", "c"):
        os.environ["ANTISHUFFLE_ECU_CORE"] = core
        wall = _best(lambda: run(long, cal, compiled=True), repeat=3)
        print(f"in-process loop, {core} core, compiled plant: {60.0 / wall:.0f}x real time")


if __name__ == "__main__":
    main()
