"""``hil calibrate [--param NAME=VALUE ...] [--calibration FILE] [--out FILE]
[--c-header FILE]``: the ECU calibration as JSON, and as a C initialiser for the C core."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ecu.calibration import Calibration, CalibrationError
from ecu.cheader import c_header
from hil.errors import UsageError
from hil.params import build_calibration, parse_params


def add_parser(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="print or save the ECU calibration")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="gain, schedule, gain_form, task_period_ms")
    p.add_argument("--calibration", metavar="FILE",
                   help="start from this calibration file instead of building one")
    p.add_argument("--out", metavar="FILE", help="write JSON here instead of printing")
    p.add_argument("--c-header", metavar="FILE",
                   help="write it as a const ecu_cal_t initialiser for ecu/c/ecu_core.h")
    p.set_defaults(func=run)


def calibration_from_args(args: argparse.Namespace) -> Calibration:
    """``--calibration FILE`` or the ``--param`` choices (not both), as a calibration."""
    _, _, ecu_over = parse_params(args.param or [])
    if not args.calibration:
        return build_calibration(ecu_over)
    if ecu_over:
        raise UsageError("--param with --calibration: expected one of them")
    try:
        return Calibration.load(args.calibration)
    except OSError as exc:
        raise UsageError(f"--calibration {args.calibration}: {exc.strerror}") from None
    except CalibrationError as exc:
        raise UsageError(f"--calibration {args.calibration}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    cal = calibration_from_args(args)
    for option, path, text in (("--out", args.out, cal.to_json() + "\n"),
                               ("--c-header", args.c_header, c_header(cal) if args.c_header
                                else "")):
        if path:
            try:
                Path(path).write_text(text, encoding="utf-8")
            except OSError as exc:
                raise UsageError(f"{option} {path}: {exc.strerror}") from None
    if not args.out and not args.c_header:
        print(cal.to_json())
    return 0
