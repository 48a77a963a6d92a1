"""``hil a2l [--out FILE] [--calibration FILE | --param NAME=VALUE ...]``: the ECU's A2L file
(ASAM MCD-2 MC) for an XCP master (pyXCP, CANape, INCA), written from the memory map, the
calibration limits and the DBC (``ecu.a2l``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from dbc.network import load_network
from ecu.a2l import a2l_text
from hil.cli.calibrate import calibration_from_args
from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("a2l", help="write the ECU's A2L file (XCP on CAN)")
    p.add_argument("--out", metavar="FILE", help="write it here instead of printing it")
    p.add_argument("--calibration", metavar="FILE",
                   help="the calibration the ECU runs (default: the shipped one)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="an ECU calibration choice, as for hil run")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    text = a2l_text(calibration_from_args(args), load_network())
    if not args.out:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.out).write_text(text, encoding="latin-1")
    except OSError as exc:
        raise UsageError(f"--out {args.out}: {exc.strerror}") from None
    print(f"wrote {args.out}")
    return 0
