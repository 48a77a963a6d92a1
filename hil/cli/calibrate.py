"""``hil calibrate [--param NAME=VALUE ...] [--out FILE]``: the ECU calibration as JSON."""

from __future__ import annotations

import argparse
from typing import Any

from hil.errors import UsageError
from hil.params import build_calibration, parse_params


def add_parser(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="print or save the ECU calibration")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="gain, schedule, gain_form, task_period_ms")
    p.add_argument("--out", metavar="FILE", help="write JSON here instead of printing")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    _, _, ecu_over = parse_params(args.param or [])
    cal = build_calibration(ecu_over)
    if args.out:
        try:
            cal.save(args.out)
        except OSError as exc:
            raise UsageError(f"--out {args.out}: {exc.strerror}") from None
    else:
        print(cal.to_json())
    return 0
