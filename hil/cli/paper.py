"""``hil paper --out DIR [--bus] [--jobs N] [--scheduler ADDR] [--dashboard]``: the paper's
results reproduced, as a report with figures, its runs on Dask."""

from __future__ import annotations

import argparse
from typing import Any

from hil.cli import ecu_core
from hil.cli.cluster import add_cluster_args, cluster_from


def add_parser(sub: Any) -> None:
    p = sub.add_parser("paper", help="reproduce the paper: report and figures")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--bus", action="store_true", help="controlled runs over the lock-step rig")
    add_cluster_args(p)
    ecu_core.add_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.studies.paper import write_paper  # matplotlib, scipy: only for this command

    summary = write_paper(args.out, bus=args.bus, cluster=cluster_from(args))
    print(f"wrote {args.out}/README.md and figures ({summary['wall_s']:.1f} s)")
    return 0
