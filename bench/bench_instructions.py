"""Benchmark: machine instructions per lock-step period on ``virtual``, counted by valgrind's
callgrind. Unlike wall time (which varied 1.5x between runs on our shared VMs) the count is
the same run after run, so it shows what a change to the per-period path buys.

    python bench/bench_instructions.py        (needs valgrind; ~1 minute)

Two runs of S1 (0.6 s and 2.6 s simulated) under callgrind; the difference over the 200
periods between them is the cost of one period, start-up excluded.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

_RUN = """
import sys
from ecu.calibration import calibrate
from hil.rig import run_rig
from hil.spec import BusSpec, RunSpec
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario
d = float(sys.argv[1])
run_rig(RunSpec(load_scenario("tip-in").with_overrides(duration_s=d),
                calibrate(vehicle_data(default_params()), 0.010), "lockstep",
                bus=BusSpec("virtual")))
"""


def instructions(duration_s: float) -> int:
    proc = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                           sys.executable, "-c", _RUN, str(duration_s)],
                          capture_output=True, text=True, check=True)
    found = re.search(r"Collected : (\d+)", proc.stderr)
    if found is None:
        raise RuntimeError("callgrind printed no instruction count")
    return int(found.group(1))


def main() -> int:
    if shutil.which("valgrind") is None:
        print("bench_instructions: error: valgrind not found (apt install valgrind)",
              file=sys.stderr)
        return 2
    short, long = instructions(0.6), instructions(2.6)
    print(f"lock-step over virtual: {(long - short) / 200 / 1e6:.2f} M instructions per 10 ms "
          "period (callgrind)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
