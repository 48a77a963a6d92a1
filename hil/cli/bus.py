"""``hil bus [--host H] [--port P]``: the loopback bus on its own, for other tools to share.

It runs under SCHED_FIFO where the process may ask for it, above the rig's nodes, as the
rig's own bus does (``hil.rig.brokerd --realtime``): a real-time run on it is only as
punctual as its relay, and a relay at normal priority beside a busy browser left the plant's
frames 41 ms apart and the ECU faulted on timeouts. It sleeps between frames, so the
priority cannot starve the machine; unlike the rig's nodes it keeps the garbage collector (it
may run for days)."""

from __future__ import annotations

import argparse
import ipaddress
import sys
from collections.abc import Callable
from typing import Any

from canlink.realtime import fifo_priority
from hil.errors import UsageError

_BUS_PRIORITY = 12  # the rig's own bus's (hil.rig.brokerd): above the plant (11), the ECU (10)


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bus", help="start the loopback CAN broker standalone")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1; anything but loopback "
                        "needs --allow-remote)")
    p.add_argument("--port", type=int, default=0,
                   help="TCP port 0-65535 (default 0: a free one, printed)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a non-loopback --host (prints a warning)")
    p.add_argument("--remote", action="store_true",
                   help="python-can-remote's websocket broker instead of the frame relay")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: expected 0 (a free port) to 65535")
    if not _is_loopback(args.host):
        if not args.allow_remote:
            raise UsageError(f"--host {args.host}: expected a loopback address (127.0.0.1, "
                             "::1); add --allow-remote to serve other machines")
        print(f"hil bus: warning: listening on {args.host}: any machine that reaches it can "
              "send frames on this bus", file=sys.stderr, flush=True)

    def ready(port: int) -> None:
        how = (f"-i remote -c ws://{args.host}:{port}/ (trace page "
               f"http://{args.host}:{port}/)" if args.remote else f"-i relay -c {args.host}:{port}")
        print(f"hil bus: listening; attach with  {how}  (Ctrl-C stops)", file=sys.stderr,
              flush=True)

    try:
        with fifo_priority(_BUS_PRIORITY):
            _serve(args, ready)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP at any point: how a bus is stopped
        return 0
    except OSError as exc:
        raise UsageError(f"hil bus: cannot bind {args.host}:{args.port} "
                         f"({exc.strerror})") from None
    return 0


def _serve(args: argparse.Namespace, ready: Callable[[int], None]) -> None:
    if args.remote:
        from hil.rig.brokerd import serve
        serve(args.host, args.port, ready=ready)
    else:
        from canlink.relay import serve as relay_serve
        relay_serve(args.host, args.port, ready=ready)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
