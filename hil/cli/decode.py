"""``hil decode LOG [--csv OUT] [--json]``: a CAN log decoded with the DBC, with per-message
statistics (cycle, jitter, late and early frames, E2E errors) and the measured bus load."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hil.analysis.decode import decode_log, write_csv


def add_parser(sub: Any) -> None:
    p = sub.add_parser("decode", help="decode a CAN log with the DBC, with statistics")
    p.add_argument("log")
    p.add_argument("--csv", metavar="OUT", help="write the physical signals as CSV")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    dec = decode_log(args.log)
    if args.csv:
        write_csv(dec, args.csv)
    stats = {name: vars(st) for name, st in dec.stats.items()}
    if args.json:
        print(json.dumps({"duration_s": dec.duration_s, "time_base": dec.time_base,
                          "bus_load_pct": dec.bus_load_pct, "unknown_frames": dec.unknown_frames,
                          "messages": stats}, indent=2))
        return 0
    print(f"{args.log}: {len(dec.rows)} frames, {dec.duration_s:.2f} s, measured bus load "
          f"{dec.bus_load_pct:.1f} %, cycle times in {dec.time_base} time")
    print(f"  {'message':<17} {'count':>6} {'cycle ms':>9} {'jitter ms':>9} {'DBC ms':>7} "
          f"{'late':>5} {'early':>5} {'E2E err':>7}")
    for name, st in stats.items():
        cyc = "-" if st["cycle_ms"] is None else f"{st['cycle_ms']:.2f}"
        jit = "-" if st["jitter_ms"] is None else f"{st['jitter_ms']:.3f}"
        print(f"  {name:<17} {st['count']:>6} {cyc:>9} {jit:>9} {st['dbc_cycle_ms']:>7.0f} "
              f"{st['violations']:>5} {st['early']:>5} {st['e2e_errors']:>7}")
    if args.csv:
        print(f"  wrote {args.csv}")
    return 0
