"""Benchmark: studies on Dask. Monte Carlo runs per second on 1 and 2 local workers (the
parallel efficiency, start-up of the cluster included and excluded), and Dask's per-run
overhead against a plain process pool on the same runs (Dask sends up to 50 runs per task,
the pool one). The whole 10 000-run study: ``time hil montecarlo tip-in --n 10000 --out D``.

    python bench/bench_studies.py [--runs N] [--duration S]
"""

from __future__ import annotations

import argparse
import multiprocessing
import time

from hil.studies.engine import ClusterSpec, dask_client
from hil.studies.montecarlo import DEFAULT_DISTRIBUTIONS, draw_cases
from hil.studies.sweep import run_case


def _on_dask(cases: list, workers: int) -> tuple[float, float]:
    """(wall with the cluster's start, wall of the runs alone) in seconds."""
    t0 = time.perf_counter()
    with dask_client(ClusterSpec(workers=workers)) as client:
        client.submit(sum, [1]).result()  # the workers are up
        t1 = time.perf_counter()
        futures = client.map(run_case, cases, pure=False)
        client.gather(futures)
        t2 = time.perf_counter()
    return t2 - t0, t2 - t1


def _on_pool(cases: list, workers: int) -> float:
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(workers) as pool:
        pool.map(run_case, cases[:workers])  # warm: imports done
        t0 = time.perf_counter()
        pool.map(run_case, cases, chunksize=1)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=80)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated s per run")
    args = ap.parse_args()
    cases = [c.__class__(c.scenario, (*c.params, f"duration_s={args.duration}"), label=c.label)
             for c in draw_cases("tip-in", args.runs, 1, DEFAULT_DISTRIBUTIONS)]
    run_case(cases[0])  # the compiled plant loaded
    t0 = time.perf_counter()
    for c in cases[1:21]:
        run_case(c)
    serial = (time.perf_counter() - t0) / 20
    print(f"one run of S1 ({args.duration:g} s simulated), in this process: "
          f"{serial * 1e3:.0f} ms ({args.duration / serial:.0f}x real time)")
    rates = {}
    for workers in (1, 2):
        total, runs = _on_dask(cases, workers)
        rates[workers] = args.runs / runs
        print(f"Dask, {workers} worker(s): {args.runs} runs in {runs:.2f} s "
              f"({rates[workers]:.1f} runs/s; {total:.2f} s with the cluster's start)")
    print(f"parallel efficiency on 2 workers: {rates[2] / (2 * rates[1]) * 100:.0f} %")
    pool = _on_pool(cases, 2)
    _, dask2 = _on_dask(cases, 2)
    print(f"process pool, 2 workers: {pool:.2f} s; Dask: {dask2:.2f} s; Dask's overhead "
          f"{(dask2 - pool) / args.runs * 1e3:+.1f} ms per run")


if __name__ == "__main__":
    main()
