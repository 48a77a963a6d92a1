"""``hil tune --out FILE [--seed S] [--budget N] [--gear N ...] [--scenario S ...]
[--fleet-cars N] [--report DIR] [--jobs N] [--scheduler ADDR] [--dashboard]``: tune the
feed-forward law's calibration on the robustness benchmark's training cases and a fleet of
cars over the tolerances (differential evolution, then a compass search, on Dask) and write
it as a calibration file ``hil run --calibration FILE`` takes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hil.cli import ecu_core
from hil.cli.cluster import add_cluster_args, cluster_from
from hil.errors import UsageError
from hil.studies.tune_fleet import HELD_OUT_FLEET, TRAINING_FLEET


def add_parser(sub: Any) -> None:
    p = sub.add_parser("tune", help="tune the calibration on the robustness benchmark")
    p.add_argument("--out", metavar="FILE", required=True, help="the tuned calibration (JSON)")
    p.add_argument("--seed", type=int, default=1, help="the search's seed (default 1)")
    p.add_argument("--budget", type=int, default=480,
                   help="candidate calibrations evaluated (default 480: half in "
                        "differential evolution's generations, the rest in a compass search; "
                        "a few more put back values the best does not need)")
    p.add_argument("--fleet-cars", type=int, default=TRAINING_FLEET[1], metavar="N",
                   help=f"tip-in cars over the tolerances (hil montecarlo's) each candidate "
                        f"is also scored on, and half as many across the backlash (default "
                        f"{TRAINING_FLEET[1]}; 0: the matrix alone, "
                        f"and no held-out cars either)")
    p.add_argument("--report", metavar="DIR", help="the search's page: trade-off plot, "
                                                   "training and held-out results")
    p.add_argument("--gear", action="append", type=int, default=[],
                   help="train on these gears only (default: every gear)")
    p.add_argument("--scenario", action="append", default=[],
                   help="train on these benchmark scenarios only (default: S1 S2 S3 T50)")
    add_cluster_args(p)
    ecu_core.add_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.cli.output import end_progress
    from hil.cli.robust import check_names
    from hil.params import build_calibration
    from hil.studies import robust
    from hil.studies.tune import TRAINING, tune, winner

    check_names(args, ("scenario", robust.SCENARIOS), ("gear", robust.GEARS))
    cases = robust.cases(args.scenario or TRAINING[0], args.gear or None, TRAINING[1])
    if args.budget < 1:
        raise UsageError(f"--budget {args.budget}: expected at least 1")
    if args.fleet_cars < 0:
        raise UsageError(f"--fleet-cars {args.fleet_cars}: expected 0 or more")
    fleet = (TRAINING_FLEET[0], args.fleet_cars)
    held_out = HELD_OUT_FLEET if args.fleet_cars else (HELD_OUT_FLEET[0], 0)
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise UsageError(f"--out {out}: folder {out.parent} does not exist")

    def progress(done: int, total: int, best: float) -> None:
        sys.stderr.write(f"\r  {done}/{total} candidates, best score {best:.4g}   ")
        sys.stderr.flush()

    base = build_calibration({"law": "feedforward"})
    best, evaluated = tune(base, args.seed, args.budget, cluster_from(args), progress, cases,
                           fleet)
    end_progress()
    sys.stderr.write("\n")
    chosen, which = winner(base, best, cluster_from(args), held_out)
    chosen.save(out)
    print(f"wrote {out}: {which} (best training score "
          f"{min(r['score'] for r in evaluated):.4g} of {len(evaluated)} candidates)")
    if args.report:
        from hil.studies.tune_report import write_report

        write_report(Path(args.report), best, evaluated, cluster_from(args),
                     "hil " + " ".join(sys.argv[1:]), written=which,
                     fleets={"training": fleet, "held-out": held_out})
        print(f"wrote {args.report}/README.md")
    return 0
