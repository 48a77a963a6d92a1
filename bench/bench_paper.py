"""Benchmark: wall time of the whole ``hil paper`` run, in-process, on every core.

    python bench/bench_paper.py
"""

from __future__ import annotations

import tempfile
import time

from hil.studies.paper import write_paper


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        summary = write_paper(d, progress=lambda *_: None)
        total = time.perf_counter() - t0
    print(f"hil paper (in-process, {len(summary['runs'])} runs): {total:.1f} s wall, "
          f"{summary['wall_s']:.1f} s of it running the cases")


if __name__ == "__main__":
    main()
