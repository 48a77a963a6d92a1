"""``hil faults [--out DIR] [--json]``: the fault catalogue on S1, one row per fault."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_parser(sub: Any) -> None:
    p = sub.add_parser("faults", help="run the fault catalogue on S1")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--no-logs", action="store_true",
                   help="with --out: the table and JSON only, no log per fault")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.studies.fault_report import run_catalogue  # runs the rig: only for this command

    rows = run_catalogue(args.out, keep_logs=not args.no_logs)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'fault':<26} {'unsafe':>6} {'max dev m/s2':>12} {'lost':>5} {'rejected':>8} "
          f"{'recovered':>9}")
    for r in rows:
        print(f"{r['fault']:<26} {r['unsafe_commands']:>6} "
              f"{r['max_accel_deviation_m_s2']:>12.3f} {r['frames_lost']:>5} "
              f"{r['frames_rejected']:>8} {str(r['recovered']):>9}")
    if args.out:
        logs = "" if args.no_logs else " and a log per fault"
        print(f"wrote {args.out}/README.md, faults.json{logs}")
    return 0
