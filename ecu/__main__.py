"""``python -m ecu``: the clutch ECU node on a python-can bus.

    python -m ecu --calibration FILE [--lockstep|--realtime] [-i INTERFACE] [-c CHANNEL]
                  [--bus-option NAME=VALUE ...]
                  [--max-s S] [--stats FILE.json] [--core python|c] [--xcp]

``hil calibrate --out FILE`` writes a calibration; ``--xcp`` runs an XCP on CAN slave
(``ecu.xcp``; ``hil a2l`` describes its memory), unlocked with keys derived from ``--key``.
Stops on the plant's end-of-run sync (or after ``--max-s``, or on SIGTERM/Ctrl-C) and writes
its counters to ``--stats``. Exit status: 0 done, 2 bad input.
"""

from __future__ import annotations

import canlink.nodestart  # noqa: F401 - first of all: see its docstring

# isort: split
import argparse
import json
import os
import sys
from collections.abc import Sequence

from canlink.bus import BusOpenError, add_bus_arguments, open_bus, parse_bus_options
from canlink.realtime import CpuMeter, ParentWatch, StopRequestedError, run_node
from dbc.network import load_network
from dbc.secoc import SecOCError, SecOCKey, SecOCReceiver, SecOCSender
from ecu.calibration import Calibration, CalibrationError
from ecu.cores import CORES, ENV_VAR
from ecu.node import EcuNode
from ecu.xcp import xcp_secret


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(_main, argv)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m ecu", description="clutch ECU node")
    ap.add_argument("--calibration", required=True, metavar="FILE")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime")
    add_bus_arguments(ap)
    ap.add_argument("--max-s", type=float, help="real time: stop after this many seconds")
    ap.add_argument("--free-running", action="store_true",
                    help="real time: step on our own clock only, ignoring the harness's "
                         "period marker (default: step on the marker, right after the "
                         "period's sensor frames)")
    ap.add_argument("--stats", help="write the node's counters here (.json)")
    ap.add_argument("--key", help="SecOC key file: authenticate the frames the DBC "
                    "declares secured")
    ap.add_argument("--core", choices=CORES, help="which ECU core steps: python (the "
                    "specification) or c (its C twin, ecu/c/); default ANTISHUFFLE_ECU_CORE, "
                    "else python")
    ap.add_argument("--xcp", action="store_true", help="run an XCP on CAN slave on XCP_CMD/"
                    "XCP_RES (calibration and DAQ unlock with keys derived from --key)")
    ap.add_argument("--xcp-key", metavar="FILE", help="run the XCP slave with keys derived "
                    "from this key file instead (16 bytes in hex, as a SecOC key file)")
    ap.set_defaults(mode="realtime")
    return ap


def _main(argv: Sequence[str] | None, watch: ParentWatch) -> int:
    args = _parser().parse_args(argv)
    if args.xcp and not args.key and not args.xcp_key:
        print("ecu: error: --xcp: expected --key FILE (the unlock keys derive from it)",
              file=sys.stderr)
        return 2
    if args.core:
        os.environ[ENV_VAR] = args.core
    try:
        cal = Calibration.load(args.calibration)
        net = load_network()
        key = SecOCKey.load(args.key) if args.key else None
        xcp_key = SecOCKey.load(args.xcp_key) if args.xcp_key else key if args.xcp else None
        bus = open_bus(args.interface, args.channel,
                       **parse_bus_options(args.bus_option))
    except OSError as exc:
        print(f"ecu: error: --calibration {args.calibration}: {exc.strerror}", file=sys.stderr)
        return 2
    except (CalibrationError, BusOpenError, SecOCError) as exc:
        print(f"ecu: error: {exc}", file=sys.stderr)
        return 2
    if key is None:
        print("ecu: warning: no --key: secured frames go out unauthenticated and are used "
              "unverified", file=sys.stderr)
    try:
        node = EcuNode(cal, bus, net, SecOCSender(key) if key else None,
                       SecOCReceiver(key) if key else None,
                       xcp_secret(xcp_key) if xcp_key else None)
    except ValueError as exc:  # the ECU core asked for is not there
        print(f"ecu: error: {exc}", file=sys.stderr)
        bus.shutdown()
        return 2
    cpu = CpuMeter()
    try:
        if args.mode == "lockstep":
            node.run_lockstep()
        else:
            node.run_realtime(args.max_s, follow_sync=not args.free_running)
    except (StopRequestedError, KeyboardInterrupt):
        pass
    finally:
        if args.stats and not watch.orphaned:
            with open(args.stats, "w", encoding="utf-8") as fh:
                json.dump(node.report() | cpu.as_dict(), fh)
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
