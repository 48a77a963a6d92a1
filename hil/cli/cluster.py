"""The options every study shares: where its runs go (Dask) and the dashboard."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.studies.engine import ClusterSpec


def add_cluster_args(p: Any) -> None:
    p.add_argument("--jobs", "--workers", dest="jobs", type=int, metavar="N",
                   help="local Dask workers (default: every core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler (default: DASK_SCHEDULER_ADDRESS or Dask's "
                        "configuration, else a local cluster)")
    p.add_argument("--dashboard", action="store_true",
                   help="serve Dask's dashboard on 127.0.0.1 and print its link")


def cluster_from(args: argparse.Namespace) -> ClusterSpec:
    from hil.studies.engine import ClusterSpec  # the studies: only for the commands that run

    return ClusterSpec(scheduler=args.scheduler, workers=args.jobs, dashboard=args.dashboard)
