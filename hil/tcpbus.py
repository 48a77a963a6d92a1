"""A minimal loopback CAN transport: a broker relaying fixed-size frame records over TCP, and a
python-can bus (``interface="hil"``, ``channel="127.0.0.1:PORT"``) for its clients.

Why it exists next to python-can-remote (``hil.broker``): lock-step needs a round trip per
ECU period, and python-can-remote's websocket hop through a threaded server costs ~0.36 ms
per round trip; this relay is one select loop in its own process moving 16-byte records, and
its client reads whole batches per system call. It relays every frame to every other client
in order; it has no bit timing, no arbitration and no error frames.

``batch_tx=True`` (a bus option: ``--bus-option batch_tx=true``, or python-can's config) holds
sent frames until the bus is next read (``recv``), shut down, or 64 frames are waiting, and
writes them in one system call: a node's burst then costs every process on the relay one
wake-up instead of one per frame. Only for clients that read between bursts, as both rig
nodes do; a send-only client (``can.player``) must leave it off, or its frames wait.
``poll_s=S`` busy-polls the socket up to S before blocking in ``recv`` (the rig's lock-step
plant), as ``serve(poll_s=...)`` does in the relay: a process that sleeps costs a wake-up per
hop and comes back with cold caches.

Record: u32 arbitration id (bit 31: extended), u8 dlc, u8 flags (bit 0 remote), 2 pad bytes,
8 data bytes, little-endian.

    python -m hil.broker --kind relay [--host 127.0.0.1] [--port 0]   (or ``hil bus``)
"""

from __future__ import annotations

import select
import selectors
import socket
import struct
import time
from collections.abc import Callable
from typing import Any

import can

__all__ = ["TcpBus", "serve"]

_REC = struct.Struct("<IBB2x8s")
_SIZE = _REC.size
_BATCH_MAX = 64  # frames held at most by batch_tx (1 KiB)


def _pack(msg: can.Message) -> bytes:
    aid = msg.arbitration_id | (0x80000000 if msg.is_extended_id else 0)
    return _REC.pack(aid, msg.dlc, 1 if msg.is_remote_frame else 0, bytes(msg.data))


class TcpBus(can.BusABC):
    """python-can bus on a :func:`serve` relay. ``channel`` is ``HOST:PORT``."""

    def __init__(self, channel: str, batch_tx: bool = False, poll_s: float = 0.0,
                 **kwargs: Any) -> None:
        host, _, port = str(channel).rpartition(":")
        try:
            self.sock = socket.create_connection((host or "127.0.0.1", int(port)), timeout=5)
        except (OSError, ValueError) as exc:
            raise can.CanInitializationError(f"hil relay {channel}: {exc}") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.settimeout(None)
        self._buf = bytearray()
        self._tx: list[bytes] | None = [] if batch_tx else None
        self._poll_s = float(poll_s)
        self.channel_info = f"hil relay {channel}"
        super().__init__(channel=channel, **kwargs)

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._tx is None:
            self._write(_pack(msg))
            return
        self._tx.append(_pack(msg))
        if len(self._tx) >= _BATCH_MAX:
            self.flush()

    def flush(self) -> None:
        """Write the frames ``batch_tx`` is holding (no-op without it)."""
        if self._tx:
            records, self._tx = b"".join(self._tx), []
            self._write(records)

    def _write(self, records: bytes) -> None:
        try:
            self.sock.sendall(records)
        except OSError as exc:
            raise can.CanOperationError(f"{self.channel_info}: {exc}") from None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._tx:
            self.flush()  # a node reads when its burst is done: the burst goes out now
        if len(self._buf) < _SIZE:
            # select() waits with microsecond resolution; a socket timeout polls in whole ms,
            # which would make a real-time node up to 1 ms late
            try:
                ready = self._poll(timeout) or select.select([self.sock], [], [], timeout)[0]
                if not ready:
                    return None, False
                chunk = self.sock.recv(65536)
            except OSError as exc:
                raise can.CanOperationError(f"{self.channel_info}: {exc}") from None
            if not chunk:
                raise can.CanOperationError(f"{self.channel_info}: relay closed")
            self._buf += chunk
            if len(self._buf) < _SIZE:
                return None, False
        aid, dlc, flags, data = _REC.unpack_from(self._buf)
        del self._buf[:_SIZE]
        return can.Message(timestamp=time.time(), arbitration_id=aid & 0x1FFFFFFF,
                           is_extended_id=bool(aid & 0x80000000),
                           is_remote_frame=bool(flags & 1), dlc=dlc, data=data[:dlc]), False

    def _poll(self, timeout: float | None) -> bool:
        """Busy-poll for data for up to ``poll_s`` (and ``timeout``); True if it came."""
        if self._poll_s <= 0.0 or timeout == 0.0:
            return False
        budget = self._poll_s if timeout is None else min(self._poll_s, timeout)
        return bool(_spin(lambda: select.select([self.sock], [], [], 0.0)[0], budget))

    def shutdown(self) -> None:
        try:
            self.flush()
        except can.CanOperationError:
            pass  # the relay is gone: nothing to deliver to
        super().shutdown()
        self.sock.close()


def _spin(check: Callable[[], list[Any]], seconds: float) -> list[Any]:
    """Call ``check`` until it returns something or ``seconds`` have passed (busy-polling)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        found = check()
        if found:
            return found
    return []


def serve(host: str = "127.0.0.1", port: int = 0, poll_s: float = 0.0) -> None:
    """Relay until interrupted; prints ``PORT <n>`` when listening. ``poll_s``: after each
    batch, busy-poll this long for the next before sleeping (a wake-up less per hop)."""
    lsock = socket.create_server((host, port))
    print(f"PORT {lsock.getsockname()[1]}", flush=True)
    sel = selectors.DefaultSelector()
    sel.register(lsock, selectors.EVENT_READ)
    clients: dict[socket.socket, bytearray] = {}
    try:
        while True:
            for key, _ in _spin(lambda: sel.select(0.0), poll_s) or sel.select():
                s = key.fileobj
                if s is lsock:
                    c, _ = lsock.accept()
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    clients[c] = bytearray()
                    sel.register(c, selectors.EVENT_READ)
                    continue
                assert isinstance(s, socket.socket)
                try:
                    chunk = s.recv(65536)
                except OSError:
                    chunk = b""
                if not chunk:
                    sel.unregister(s)
                    clients.pop(s, None)
                    s.close()
                    continue
                buf = clients[s]
                buf += chunk
                whole = len(buf) - len(buf) % _SIZE
                if not whole:
                    continue
                out = bytes(buf[:whole])
                del buf[:whole]
                for other in list(clients):
                    if other is not s:
                        try:
                            other.sendall(out)
                        except OSError:
                            sel.unregister(other)
                            clients.pop(other, None)
                            other.close()
    except KeyboardInterrupt:
        pass
    finally:
        lsock.close()
