"""``hil report [--out DIR] [--page NAME ...]``: the docs' measured pages from a fresh run."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("report", help="measure and write the docs' tables (docs/measured)")
    p.add_argument("--out", default="docs/measured", metavar="DIR",
                   help="where the pages go (default docs/measured)")
    p.add_argument("--page", action="append", metavar="NAME",
                   help="only this page (repeatable): plant.md, closed-loop.md, bus.md, "
                        "rig.md, performance.md, tour.md")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.studies.report import PAGES, write_report  # runs everything: only when asked

    known = [*PAGES, "tour.md"]
    for page in args.page or []:
        if page not in known:
            raise UsageError(f"--page {page}: expected one of {', '.join(known)}")
    try:
        write_report(args.out, args.page,
                     progress=lambda name: print(f"hil report: {name} ...", file=sys.stderr,
                                                 flush=True))
    except OSError as exc:
        raise UsageError(f"--out {args.out}: {exc.strerror}") from None
    return 0
