"""``hil sweep SCENARIO --param NAME=V1,V2,... [--param NAME=V] [--out DIR] [--jobs N]
[--scheduler ADDR] [--dashboard] [--json]``: the KPIs of a scenario over values of one
parameter, on Dask; with ``--out`` the results stream to ``DIR/results.jsonl`` and a second
run with the same ``--out`` runs only what is missing."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hil.cli import ecu_core
from hil.cli.cluster import add_cluster_args, cluster_from
from hil.studies.sweep import Case, expand_sweep, run_cases

_COLUMNS = ("overshoot_pct", "shunt_pct", "t_shunt_s", "settling_s", "slip_area_rad",
            "slip_energy_j", "relock_s")


def add_parser(sub: Any) -> None:
    p = sub.add_parser("sweep", help="KPIs of a scenario over values of one parameter")
    p.add_argument("scenario")
    p.add_argument("--param", action="append", metavar="NAME=V1,V2,...",
                   help="the swept parameter (one), and fixed NAME=VALUE ones")
    p.add_argument("--no-control", action="store_true")
    p.add_argument("--out", metavar="DIR", help="stream results to DIR/results.jsonl; resume")
    add_cluster_args(p)
    p.add_argument("--json", action="store_true")
    ecu_core.add_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    name, values, fixed = expand_sweep(args.param or [])
    cases = [Case(args.scenario, (f"{name}={v}", *fixed), not args.no_control,
                  label=f"{name}={v}") for v in values]
    results = run_cases(cases, cluster=cluster_from(args),
                        results=None if args.out is None else Path(args.out) / "results.jsonl")
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{args.scenario}: {name} swept" + (f" ({', '.join(fixed)})" if fixed else ""))
    print("  " + f"{name:>12} " + " ".join(f"{c:>14}" for c in _COLUMNS))
    for v, res in zip(values, results, strict=True):
        print("  " + f"{v:>12} " + " ".join(
            f"{'-' if res[c] is None else f'{res[c]:.4g}':>14}" for c in _COLUMNS))
    return 0
