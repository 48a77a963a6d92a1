"""Opening a python-can bus from the usual options, with one clear error.

``interface`` and ``channel`` as python-can names them (``virtual``, ``socketcan``/``vcan0``,
``remote``/``ws://127.0.0.1:PORT/``); both None means python-can's own configuration (config
file, ``CAN_INTERFACE``/``CAN_CHANNEL`` environment), exactly as ``can.Bus()`` resolves it.
"""

from __future__ import annotations

from typing import Any

import can

__all__ = ["BusOpenError", "open_bus"]


class BusOpenError(Exception):
    """The bus could not be opened; the message names the interface and channel."""


def open_bus(interface: str | None, channel: str | None, **kwargs: Any) -> can.BusABC:
    config: dict[str, Any] = dict(kwargs)
    if interface is not None:
        config["interface"] = interface
    if channel is not None:
        config["channel"] = channel
    if interface is not None and interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted(can.VALID_INTERFACES))
        raise BusOpenError(f"interface {interface!r}: expected one of {known}")
    try:
        return can.Bus(**config)
    except Exception as exc:  # noqa: BLE001 - every backend raises its own kind
        raise BusOpenError(f"interface {interface or '(config)'} channel "
                           f"{channel or '(config)'}: {exc}") from None
