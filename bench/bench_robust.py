"""Benchmark: the whole robustness matrix with the shipped calibration (and, for comparison,
the paper's law), printing the misses per target and the worst case per KPI.

    python bench/bench_robust.py [--param law=paper]

The suite runs a reduced matrix (`tests/hil/studies/test_robust_benchmark.py`); this is the
whole one, as `hil robust` runs it, timed.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from hil.params import build_calibration, parse_params
from hil.studies import robust


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--param", action="append", default=[])
    args = ap.parse_args()
    _, _, ecu = parse_params(args.param)
    cal = build_calibration(ecu)
    t0 = time.perf_counter()
    results = robust.run_matrix(robust.cases(), cal.to_json())
    wall = time.perf_counter() - t0
    misses = robust.violations(results)
    print(f"{len(results)} cases in {wall:.1f} s ({' '.join(args.param) or 'shipped'} "
          f"calibration): {len(misses)} misses")
    for why, n in Counter(lim.why for lim, _, _ in misses).most_common():
        print(f"  {n:4d} x {why}")
    for kpi, (case, value) in robust.worst(results).items():
        shown = "never" if value is None else f"{value:.3g}"
        print(f"  worst {kpi:>20}: {shown:>8} in {case.label}")


if __name__ == "__main__":
    main()
