"""Bokeh's server with the live page, on 127.0.0.1, in its own process.

:func:`serve` runs in ``hil live``'s process: a python-can notifier thread feeds the
:class:`LiveFeed`, Bokeh's server (tornado, this process's main thread) draws it; the rig's
processes never wait on either. It prints ``LIVE <url>`` on stdout once the page is up (what
:class:`LiveProcess` waits for) and the URL on stderr (for a user). SIGTERM or Ctrl-C: the
status line says the server stopped, the open pages get it within two updates, then the
server closes; a page keeps what it drew.

:class:`LiveProcess` is the harness's handle (``hil run --live``): it starts ``python -m hil
live`` on the run's bus, waits for its URL, and stops it when the run ends.
"""

from __future__ import annotations

import asyncio
import io
import os
import select
import signal
import socket
import subprocess
import sys
import time
from typing import Any

import can
import numpy as np
from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.core.validation import silence
from bokeh.core.validation.warnings import MISSING_RENDERERS
from bokeh.server.server import Server

from dbc.network import Network, load_network
from hil.errors import HilError
from hil.live.feed import LiveFeed
from hil.live.listener import BusFeed, all_signals
from hil.live.page import UPDATE_MS, PageSource, build_document

__all__ = ["READY", "LiveProcess", "serve"]

READY = "LIVE "  # the line that gives the page's URL on stdout
_START_TIMEOUT_S = 60.0  # Bokeh's import and the first bind; far above the ~2 s measured


def _status(listener: BusFeed, stopping: list[bool]) -> str:
    sim = "-" if listener.sim_s is None else f"{listener.sim_s:.2f} s"
    what = {"waiting": "waiting for the first frame", "live": "live",
            "ended": "the run ended (EndOfRun)",
            "gone": f"the bus went away ({listener.error})"}[listener.state]
    tail = "; the live server stopped: this page keeps what it drew" if stopping[0] else ""
    return f"<b>{what}</b>: {listener.frames} frames, simulation time {sim}{tail}"


def serve(bus: can.BusABC, *, port: int = 0, net: Network | None = None,
          capacity_per_n: float = 0.0, wheel_radius_m: float = 0.0, periods: str = "time",
          harness: bool = False,
          open_loop: tuple[list[float], list[float]] | None = None) -> None:
    """Serve the live page for ``bus`` on 127.0.0.1:``port`` (0: a free one) until SIGTERM
    or Ctrl-C; ``open_loop``: (time s, acceleration m/s^2) of the run without control."""
    net = net or load_network()
    # the picked-signals panel has no line until a user picks a signal: by design, not a
    # warning on every page opened
    silence(MISSING_RENDERERS, True)
    feed = LiveFeed()
    listener = BusFeed(net, feed, periods, harness)
    notifier = can.Notifier(bus, [listener])
    stopping = [False]
    ol = open_loop
    source = PageSource(feed, lambda: _status(listener, stopping), capacity_per_n,
                        wheel_radius_m, ol)
    signals = all_signals(net)
    app = Application(FunctionHandler(lambda doc: build_document(doc, source, signals)))
    server = _server(app, port)
    server.start()
    url = f"http://127.0.0.1:{server.port}/"
    print(f"{READY}{url}", flush=True)
    print(f"live view: {url}", file=sys.stderr, flush=True)

    def stop() -> None:
        stopping[0] = True  # the pages show it at their next update, then the server goes
        server.io_loop.call_later(2 * UPDATE_MS / 1000, server.io_loop.stop)

    loop = asyncio.get_event_loop()  # the one Bokeh's server (tornado) runs on
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop)
    try:
        server.io_loop.start()
    finally:
        notifier.stop()
        server.stop()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _server(app: Application, port: int) -> Server:
    """Bokeh's server on 127.0.0.1:``port``; for 0, a free port (picked here, because the
    websocket origins Bokeh allows must name it; tried three times, another process may take
    it in between)."""
    for attempt in range(3):
        chosen = port or _free_port()
        try:
            return Server({"/": app}, address="127.0.0.1", port=chosen, num_procs=1,
                          allow_websocket_origin=[f"127.0.0.1:{chosen}", f"localhost:{chosen}"])
        except OSError:
            if port or attempt == 2:
                raise
    raise AssertionError("unreachable")


class LiveProcess:
    """``python -m hil live`` on a bus, for the duration of a run."""

    def __init__(self, interface: str, channel: str, *, port: int = 0, periods: str = "time",
                 open_loop: tuple[Any, Any] | None = None) -> None:
        """``open_loop``: (time s, acceleration m/s^2) arrays, handed over on stdin (no
        file is left behind)."""
        args = [sys.executable, "-m", "hil", "live", "--bus-interface", interface,
                "--channel", channel, "--port", str(port), "--periods", periods, "--harness"]
        if open_loop is not None:
            args += ["--open-loop", "-"]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=None,
                                     stdin=subprocess.PIPE if open_loop else subprocess.DEVNULL)
        if open_loop is not None and self.proc.stdin is not None:
            buf = io.BytesIO()
            np.savez(buf, t_s=np.asarray(open_loop[0]), accel_m_s2=np.asarray(open_loop[1]))
            try:
                self.proc.stdin.write(buf.getvalue())
                self.proc.stdin.close()
            except BrokenPipeError:
                pass  # it died at start: _wait_for_url says so
        self.url = self._wait_for_url()

    def _wait_for_url(self) -> str:
        assert self.proc.stdout is not None
        deadline = time.monotonic() + _START_TIMEOUT_S
        fd = self.proc.stdout.fileno()
        line = b""
        while time.monotonic() < deadline and not line.endswith(b"\n"):
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(fd, 256)
            if not chunk:  # it exited
                break
            line += chunk
        text = line.decode(errors="replace").strip()
        if not text.startswith(READY):
            self.stop()
            raise HilError(f"--live: the live view did not start ({text or 'no output'})")
        return text[len(READY):]

    def stop(self) -> None:
        """SIGTERM (the pages are told), then wait; kill if it hangs."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()
