"""``hil``: the command line of the rig, one module per command (each with its own
``add_parser``, as cantools' ``subparsers/`` are).

    hil [--plant auto|python|compiled] COMMAND ...   (which plant runs: plant.compiled)
    hil model --gear N [--json]                     the design model's numbers
    hil busload [--json]                            worst-case CAN bus load of the DBC
    hil run SCENARIO [--no-control] [--mil|--lockstep|--realtime] [-i I -c C] [--gear N]
            [--param NAME=VALUE ...] [--log FILE] [--out DIR] [--json] [--live] [--pace X]
    hil sweep SCENARIO --param NAME=V1,V2,... [--param NAME=V] [--out DIR] [--jobs N]
              [--scheduler tcp://HOST:PORT] [--dashboard] [--json]
    hil paper --out DIR [--bus] [--jobs N] [--scheduler tcp://HOST:PORT] [--dashboard]
    hil montecarlo SCENARIO --n N [--seed S] [--dist NAME=DIST ...] [--out DIR] [--json]
              [--jobs N] [--scheduler tcp://HOST:PORT] [--dashboard]
    hil robust [--out DIR] [--json] [--calibration FILE] [--scenario S] [--gear N]
               [--perturbation P] [--jobs N] [--scheduler tcp://HOST:PORT] [--dashboard]
    hil tune --out FILE [--seed S] [--budget N] [--report DIR] [--jobs N] ...
    hil faults [--out DIR] [--json]
    hil attacks [--out DIR] [--json] [--scenario S] [--attack NAME]
    hil report [--out DIR] [--page NAME ...]        the docs' measured pages
    hil decode LOG [--csv OUT] [--json]
    hil plot LOG|RUN_DIR [--out PNG]
    hil bus [--host H] [--port P]
    hil live --bus-interface I --channel C [--port P]   a live view of a bus in a browser
    hil calibrate [--param NAME=VALUE ...] [--out FILE]
    hil a2l [--out FILE] [--calibration FILE]        the ECU's A2L file (XCP on CAN)
    hil plant ... / hil ecu ...                      the nodes (python -m plant / python -m ecu)

Every error is one line on stderr naming the input and what was expected, exit status 2.
scipy.signal (the design model), matplotlib (plots) and the studies are imported by the
commands that use them: at the top they cost every command 1.2 s to start.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import signal
import sys
from collections.abc import Sequence

from hil.cli import (
    a2l,
    attacks,
    bus,
    busload,
    calibrate,
    decode,
    ecu_core,
    faults,
    live,
    model,
    montecarlo,
    node,
    paper,
    plot,
    report,
    robust,
    run,
    sweep,
    tune,
)
from hil.cli.output import end_progress
from hil.errors import HilError

__all__ = ["build_parser", "main"]

#: the sub-commands, in the order ``hil --help`` lists them
COMMANDS = (model, busload, run, sweep, paper, montecarlo, robust, tune, faults, attacks,
            report, decode, plot, bus, live, node, calibrate, a2l)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description="Anti-shuffle clutch ECU rig.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {importlib.metadata.version('antishuffle-hil')}")
    parser.add_argument("--plant", choices=("auto", "python", "compiled"),
                        help="which plant runs, in this process and every one it starts "
                             "(default: ANTISHUFFLE_PLANT, else auto: compiled for studies and "
                             "runs of 40 s or more)")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] in node.NODES:  # the nodes parse their own options
        return node.run(args_list[0], args_list[1:])
    args = build_parser().parse_args(args_list)
    if args.plant:
        os.environ["ANTISHUFFLE_PLANT"] = args.plant  # (plant.compiled.ENV_VAR) children too
    for sig in (signal.SIGTERM, signal.SIGHUP):  # stop as Ctrl-C does: every child, every file
        signal.signal(sig, _interrupt)
    try:
        ecu_core.apply(args)
        return int(args.func(args))
    except HilError as exc:
        end_progress()
        print(f"hil: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        end_progress()
        print("hil: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hil ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no 2nd error at exit
        return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt
