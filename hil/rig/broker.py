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

The broker process itself is :mod:`hil.rig.brokerd` (``python -m hil.rig.brokerd``); this
module is the parent's side.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from typing import Any

from canlink.realtime import child_env

__all__ = ["Broker"]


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
            [sys.executable, "-m", "hil.rig.brokerd", "--kind", kind, "--host", host, "--port",
             str(port), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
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
