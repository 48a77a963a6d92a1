"""The loopback CAN brokers: our frame relay (``canlink.relay``, the rig's default) and
python-can-remote's websocket server hosting one ``virtual`` channel (``kind="remote"``).

Every client (``can.Bus(interface="remote", channel="ws://127.0.0.1:PORT/")``) gets its own
virtual bus in the broker process, all on one channel, so a frame one client sends reaches all
the others, in order. It binds 127.0.0.1 (a free port unless one is given): nothing outside
this machine can reach it. The broker also serves python-can-remote's live trace page at
``http://127.0.0.1:PORT/``.

python-can-remote is the maintained python-can transport that crosses processes without
SocketCAN, keeps per-sender order, and any python-can tool attaches to it (``-i remote -c
ws://127.0.0.1:PORT/``). Its cost is latency: a websocket hop through a threaded server,
~0.36 ms per round trip (p50), which caps lock-step at ~12x real time; the relay's round trip
is ~0.13 ms. Neither reconnects a client that lost the connection; the rig treats a lost
broker as a dead child and stops.

    python -m hil.rig.broker [--kind relay|remote] [--host 127.0.0.1] [--port 0]
                                                        prints the port, serves until killed
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from canlink.realtime import ParentWatch, StopRequestedError, realtime_section, stop_on_sigterm
from canlink.relay import serve as relay_serve

__all__ = ["Broker", "main", "serve"]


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


class Broker:
    """A broker in a child process: ``kind="relay"`` (default, ``canlink.relay``: fastest) or
    ``"remote"`` (python-can-remote). Nodes open ``interface``/``channel``. ``realtime``:
    the broker runs as a real-time task too (it is the bus every frame crosses). ``poll_s``
    (relay only): busy-poll this long before sleeping, for lock-step runs."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, timeout_s: float = 15.0,
                 kind: str = "relay", poll_s: float = 0.0, realtime: bool = False) -> None:
        if kind not in ("relay", "remote"):
            raise ValueError(f"broker kind {kind!r}: expected relay or remote")
        extra = ["--poll-s", str(poll_s)] if poll_s > 0.0 and kind == "relay" else []
        if realtime:
            extra.append("--realtime")
        self.host = host
        self.kind = kind
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hil.rig.broker", "--kind", kind, "--host", host, "--port",
             str(port), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + timeout_s
        line = ""
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line.startswith("PORT ") or not line:
                break
        if not line.startswith("PORT "):
            err = self.proc.stderr.read() if self.proc.stderr else ""
            self.close()
            last = err.strip().splitlines()[-1] if err.strip() else "no output"
            raise OSError(f"broker on {host}:{port} could not start: {last}")
        self.port = int(line.split()[1])
        # what the broker reports later (a client it refused or disconnected) reaches our
        # stderr; an unread pipe would fill and stop the broker
        threading.Thread(target=_forward, args=(self.proc.stderr,), daemon=True).start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}/"

    @property
    def interface(self) -> str:
        return "relay" if self.kind == "relay" else "remote"

    @property
    def channel(self) -> str:
        return f"{self.host}:{self.port}" if self.kind == "relay" else self.url

    def alive(self) -> bool:
        return self.proc.poll() is None

    def cpu_s(self) -> float | None:
        """CPU time the broker process has used so far (Linux /proc; None elsewhere)."""
        try:
            with open(f"/proc/{self.proc.pid}/stat", encoding="ascii") as fh:
                fields = fh.read().rpartition(")")[2].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> Broker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _forward(stream: Any) -> None:
    for line in stream:
        sys.stderr.write(line)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.rig.broker",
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
