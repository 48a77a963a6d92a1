"""The broker process: ``python -m hil.rig.brokerd [--kind relay|remote] [--host 127.0.0.1]
[--port 0]`` prints ``PORT <n>`` and serves until killed (or until its parent dies). Its own
module, not imported by :mod:`hil.rig`, so ``-m`` runs it without importing it twice."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Callable, Sequence

from canlink.realtime import ParentWatch, StopRequestedError, realtime_section, stop_on_sigterm
from canlink.relay import serve as relay_serve

__all__ = ["main", "serve"]


def serve(host: str = "127.0.0.1", port: int = 0,
          ready: Callable[[int], None] | None = None) -> None:
    """Run the broker in this process until interrupted; ``ready(port)`` once it listens
    (default: print ``PORT <n>``)."""
    from can_remote.server import RemoteServer

    logging.getLogger("can_remote").setLevel(logging.WARNING)
    server = RemoteServer(host=host, port=port, bustype="virtual", channel="hil-broker",
                          receive_own_messages=False)
    if ready is None:
        print(f"PORT {server.server_port}", flush=True)
    else:
        ready(server.server_port)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.rig.brokerd",
                                     description="loopback CAN broker")
    parser.add_argument("--kind", choices=("relay", "remote"), default="relay",
                        help="our frame relay (default) or python-can-remote")
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=0, help="TCP port (default: a free one)")
    parser.add_argument("--poll-s", type=float, default=0.0,
                        help="relay: busy-poll this long before sleeping (lock-step speed)")
    parser.add_argument("--realtime", action="store_true",
                        help="run under SCHED_FIFO where allowed, above the nodes (the bus "
                             "outranks the nodes on it)")
    args = parser.parse_args(argv)
    stop_on_sigterm()
    try:
        ParentWatch()  # a broker started by a harness ends with it, even a SIGKILLed one
        with realtime_section(priority=12) if args.realtime else contextlib.nullcontext():
            if args.kind == "relay":
                relay_serve(args.host, args.port, args.poll_s)
            else:
                serve(args.host, args.port)
    except StopRequestedError:
        return 0
    except OSError as exc:
        print(f"hil bus: error: cannot bind {args.host}:{args.port}: {exc.strerror}",
              file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
