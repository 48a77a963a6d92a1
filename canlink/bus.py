"""Opening a python-can bus from the usual options, with one clear error.

``interface`` and ``channel`` as python-can names them (``virtual``, ``socketcan``/``vcan0``,
``remote``/``ws://127.0.0.1:PORT/``); both None means python-can's own configuration (config
file, ``CAN_INTERFACE``/``CAN_CHANNEL`` environment), exactly as ``can.Bus()`` resolves it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import can

__all__ = ["BusOpenError", "add_bus_arguments", "open_bus", "parse_bus_options"]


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


def _option_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_bus_options(items: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings to keyword arguments for the interface (``bitrate=500000``,
    ``batch_tx=true``): integers, floats and true/false are converted, the rest stay text."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.isidentifier():
            raise BusOpenError(f"--bus-option {item!r}: expected NAME=VALUE")
        out[name] = _option_value(value)
    return out


def add_bus_arguments(ap: argparse.ArgumentParser) -> None:
    """The bus options every node command takes: ``-i``, ``-c`` and ``--bus-option``."""
    ap.add_argument("-i", "--interface", help="python-can interface (default: its config)")
    ap.add_argument("-c", "--channel", help="python-can channel (default: its config)")
    ap.add_argument("--bus-option", action="append", default=[], metavar="NAME=VALUE",
                    help="keyword argument for the interface, e.g. bitrate=500000")
