"""``hil plot LOG|RUN_DIR [--out PNG]``: the run's figure from a run directory or a log."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("plot", help="PNG of a run directory or a log")
    p.add_argument("source", metavar="LOG|RUN_DIR")
    p.add_argument("--out", metavar="PNG")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = Path(args.source)
    if args.out and Path(args.out).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise UsageError(f"--out {args.out}: expected a .png, .svg or .pdf file")
    from hil.analysis.plot import plot_log, plot_run_dir  # matplotlib: only when asked for

    try:
        target = plot_run_dir(path, args.out) if path.is_dir() else plot_log(path, args.out)
    except OSError as exc:
        raise UsageError(f"--out {exc.filename or args.out}: {exc.strerror}") from None
    print(f"wrote {target}")
    return 0
