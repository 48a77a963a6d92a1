"""The harness's own ear on the bus: frame counts, log writers, and closing a bus whose
transport may be gone."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import can

from dbc.network import Network
from hil.analysis.mdf import BufferedMf4Writer
from hil.errors import HilError
from hil.rig.bustime import BusTimeStamper
from hil.rig.result import RigError

__all__ = ["FrameCounter", "close_bus", "listen", "log_writers", "quietly"]


class FrameCounter(can.Listener):
    def __init__(self, net: Network) -> None:
        self.net = net
        self.frames: dict[str, int] = {}
        self.error: Exception | None = None

    def on_error(self, exc: Exception) -> None:
        """The listening bus failed (its broker died): stop listening, the supervisor
        reports the dead process."""
        self.error = exc

    def on_message_received(self, msg: can.Message) -> None:
        spec = self.net.by_id.get(msg.arbitration_id)
        name = spec.name if spec else f"0x{msg.arbitration_id:X}"
        self.frames[name] = self.frames.get(name, 0) + 1


def log_writers(logs: Sequence[str], net: Network, bus_time_period_s: float | None) -> list[Any]:
    """python-can's writers for ``logs`` (MDF4 buffered until the run ends:
    :class:`~hil.analysis.mdf.BufferedMf4Writer`); in lock-step behind one
    :class:`BusTimeStamper` (frames stamped on the bus's clock, not the compressed wall
    clock)."""
    writers: list[Any] = []
    for path in logs:
        try:
            mf4 = path.lower().endswith(".mf4")
            writers.append(BufferedMf4Writer(path) if mf4 else can.Logger(path))
        except Exception as exc:  # noqa: BLE001 - python-can raises several kinds
            for w in writers:
                w.stop()
            # (a HilError already names the log and what is missing)
            why = f"--log {path}: cannot write it ({exc})"
            raise RigError(str(exc) if isinstance(exc, HilError) else why) from None
    if writers and bus_time_period_s is not None:
        return [BusTimeStamper(writers, net, bus_time_period_s)]
    return writers


def listen(bus: can.BusABC, net: Network, logs: Sequence[str],
            bus_time_period_s: float | None = None) -> tuple[can.Notifier, FrameCounter, list[Any]]:
    counter = FrameCounter(net)
    writers = log_writers(logs, net, bus_time_period_s)
    return can.Notifier(bus, [counter, *writers], timeout=0.05), counter, writers


def close_bus(bus: can.BusABC) -> None:
    """Shut a bus down even if its transport is gone (python-can-remote raises then). If the
    bus's own shutdown fails, python-can's base shutdown still marks it finished (public API),
    so its destructor does not try again during garbage collection."""
    try:
        bus.shutdown()
    except Exception:  # noqa: BLE001
        can.BusABC.shutdown(bus)


def quietly(close: Callable[[], object]) -> None:
    """Clean-up after a failure must not raise over the failure (a bus whose broker died
    raises on shutdown)."""
    try:
        close()
    except Exception:  # noqa: BLE001
        pass
