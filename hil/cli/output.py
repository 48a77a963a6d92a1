"""What every command prints the same way: aligned tables on stdout, one progress line on
stderr."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["end_progress", "print_table", "progress_for"]

_PROGRESS_SHOWN = [False]  # a progress line is open on stderr: end it before anything else


def print_table(title: str, rows: dict[str, Any]) -> None:
    print(title)
    width = max(len(k) for k in rows)
    for key, val in rows.items():
        if isinstance(val, float):
            text = f"{val:.6g}"
        elif val is None:
            text = "-"
        else:
            text = str(val)
        print(f"  {key:<{width}}  {text}")


def _progress_line() -> Callable[[float, float], None]:
    """A printer of ``sim 2.3 / 5 s`` on stderr, at most every 0.5 simulated seconds."""
    last = -1.0

    def show(sim_s: float, total_s: float) -> None:
        nonlocal last
        if sim_s - last >= 0.5:
            last = sim_s
            _PROGRESS_SHOWN[0] = True
            print(f"\r  sim {sim_s:4.1f} / {total_s:g} s", end="", file=sys.stderr, flush=True)

    return show


def progress_for(args: argparse.Namespace) -> Callable[[float, float], None] | None:
    """Progress on stderr in every mode; with --json only on a terminal (stdout stays JSON
    in both cases, and a captured stderr stays free of progress lines)."""
    return _progress_line() if not args.json or sys.stderr.isatty() else None


def end_progress() -> None:
    if _PROGRESS_SHOWN[0]:
        _PROGRESS_SHOWN[0] = False
        print(file=sys.stderr, flush=True)
