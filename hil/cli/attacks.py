"""``hil attacks [--out DIR] [--json] [--scenario S ...] [--attack NAME ...]``: a third node on
the bus attacks S1 and S2; per attack, whether it moved the clamp (ground truth), whether it
was detected, when the ECU went to FAULT, and whether it recovered."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("attacks", help="run the attack catalogue (a third node on the bus)")
    p.add_argument("--out", metavar="DIR", help="write README.md and attacks.json here")
    p.add_argument("--scenario", action="append", metavar="S",
                   help="scenario(s) to attack (default: tip-in and tip-in-backlash)")
    p.add_argument("--attack", action="append", metavar="NAME", help="only these attacks")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.studies.attacks import ATTACKS, run_attacks  # runs the rig: only when asked

    for name in args.attack or []:
        if name not in ATTACKS:
            raise UsageError(f"--attack {name}: expected one of {', '.join(ATTACKS)}")
    rows = run_attacks(args.out, tuple(args.scenario or ("tip-in", "tip-in-backlash")),
                       tuple(args.attack) if args.attack else None)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'attack':<22} {'scenario':<16} {'injected':>8} {'successful':>10} "
              f"{'detected':>8} {'recovered':>9}")
        for r in rows:
            print(f"{r['attack']:<22} {r['scenario']:<16} {r['frames_injected']:>8} "
                  f"{str(r['successful']):>10} {str(r['detected']):>8} "
                  f"{str(r['recovered']):>9}")
        if args.out:
            print(f"wrote {args.out}/README.md and attacks.json")
    return 0 if not any(r["successful"] for r in rows) else 1
