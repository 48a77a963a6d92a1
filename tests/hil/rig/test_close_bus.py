"""A bus whose transport is gone is still closed for good: no second shutdown (and no
"not properly shut down" warning) when it is garbage-collected."""

import gc
import logging

import can

from hil.rig import close_bus


class _GoneBus(can.BusABC):
    def __init__(self) -> None:
        super().__init__(channel="gone")

    def send(self, msg, timeout=None):  # pragma: no cover - never called
        raise can.CanOperationError("gone")

    def _recv_internal(self, timeout):  # pragma: no cover - never called
        return None, False

    def shutdown(self) -> None:
        raise can.CanOperationError("the broker is gone")


def test_a_bus_whose_shutdown_fails_is_marked_finished(caplog):
    bus = _GoneBus()
    close_bus(bus)
    with caplog.at_level(logging.WARNING, logger="can"):
        del bus
        gc.collect()
    assert "not properly shut down" not in caplog.text
