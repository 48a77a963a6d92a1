"""``hil live --bus-interface I --channel C [--port P]``: the live view of any bus.

Attach to a running bus (``hil bus``'s relay, a socketcan channel, ...) and serve the page on
127.0.0.1 (a free port unless ``--port``; the URL on stderr) until Ctrl-C. ``hil run --live``
starts the same on the run's bus.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path
from typing import Any

import numpy as np

from canlink.bus import BusOpenError, open_bus, parse_bus_options
from hil.errors import UsageError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("live", help="serve a live view of a bus on 127.0.0.1")
    p.add_argument("--bus-interface", "-i", required=True, metavar="I",
                   help="python-can interface, e.g. relay (hil bus) or socketcan")
    p.add_argument("--channel", "-c", required=True, metavar="C",
                   help="python-can channel, e.g. 127.0.0.1:PORT for relay")
    p.add_argument("--bus-option", action="append", default=[], metavar="NAME=VALUE",
                   help="keyword argument for the interface")
    p.add_argument("--port", type=int, default=0,
                   help="TCP port on 127.0.0.1, 0-65535 (default 0: a free one)")
    # hil run --live: the open-loop run (an .npz of t_s, accel_m_s2; - for stdin) and the
    # intrusion detector's clock (sync: one period per HARNESS_SYNC, for lock-step)
    p.add_argument("--open-loop", metavar="NPZ", help=argparse.SUPPRESS)
    p.add_argument("--periods", choices=("time", "sync"), default="time",
                   help=argparse.SUPPRESS)
    p.add_argument("--harness", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: expected 0 (a free port) to 65535")
    open_loop = _open_loop(args.open_loop)
    try:
        bus = open_bus(args.bus_interface, args.channel, **parse_bus_options(args.bus_option))
    except BusOpenError as exc:
        raise UsageError(f"--bus-interface/--channel: {exc}") from None
    from hil.live.server import serve  # Bokeh's server: only for this command
    from hil.params import build_calibration

    cal = build_calibration({})
    capacity_per_n = cal.mu_c_milli / 1000.0 * float(cal.vehicle["clutch_radius_m"])
    try:
        serve(bus, port=args.port, capacity_per_n=capacity_per_n, open_loop=open_loop,
              wheel_radius_m=float(cal.vehicle["wheel_radius_m"]), periods=args.periods,
              harness=args.harness)
    except OSError as exc:
        raise UsageError(f"--port {args.port}: cannot bind 127.0.0.1 ({exc.strerror})") from None
    finally:
        bus.shutdown()
    return 0


def _open_loop(source: str | None) -> tuple[list[float], list[float]] | None:
    """(time s, acceleration m/s^2), thinned to 100 Hz, from an .npz file or stdin (-)."""
    if source is None:
        return None
    try:
        raw = sys.stdin.buffer.read() if source == "-" else Path(source).read_bytes()
        data = np.load(io.BytesIO(raw))
        t, a = data["t_s"], data["accel_m_s2"]
    except (OSError, ValueError, KeyError) as exc:
        raise UsageError(f"--open-loop {source}: expected an .npz of t_s and accel_m_s2 "
                         f"({exc})") from None
    step = max(1, len(t) // 1000)
    return t[::step].tolist(), a[::step].tolist()
