"""``hil montecarlo SCENARIO --n N [--seed S] [--dist NAME=DIST ...] [--out DIR] [--jobs N]
[--calibration FILE] [--scheduler ADDR] [--dashboard] [--json]``: KPI distributions over a
real car's tolerances, on Dask; with ``--out`` the runs stream to ``DIR/results.jsonl`` and
a rerun resumes."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hil.cli import ecu_core
from hil.cli.cluster import add_cluster_args, cluster_from


def add_parser(sub: Any) -> None:
    p = sub.add_parser("montecarlo", help="KPI distributions over the car's tolerances")
    p.add_argument("scenario")
    p.add_argument("--n", type=int, required=True, help="number of runs")
    p.add_argument("--seed", type=int, default=1, help="the study's seed (default 1)")
    p.add_argument("--dist", action="append", default=[], metavar="NAME=DIST",
                   help="uniform(a,b), normal(mean,sd), choice(v1,...) or fixed(v); "
                        "replaces that parameter's default distribution")
    p.add_argument("--calibration", metavar="FILE",
                   help="every car's ECU calibration (default: the shipped one)")
    p.add_argument("--out", metavar="DIR", help="results, report and figures (resumable)")
    p.add_argument("--json", action="store_true")
    add_cluster_args(p)
    ecu_core.add_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.studies.montecarlo import parse_distribution, run_montecarlo

    dists = dict(parse_distribution(d) for d in args.dist)
    summary = run_montecarlo(args.scenario, args.n, args.seed, dists, cluster_from(args),
                             args.out, calibration_file=args.calibration or "")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{args.scenario}: {summary['runs']} runs, seed {args.seed}")
    for kpi, row in summary["kpis"].items():
        if "p50" in row:
            print(f"  {kpi:>14}: p50 {row['p50']:.3g}  p95 {row['p95']:.3g}  "
                  f"max {row['max']:.3g}")
    for kpi, lim in summary["limits"].items():
        lo, hi = lim["ci95"]
        print(f"  P({kpi} > {lim['limit']:g}) = {lim['probability']:.3f} "
              f"[{lo:.3f}, {hi:.3f}]")
    if args.out:
        print(f"wrote {args.out}/README.md")
    return 0
