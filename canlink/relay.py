"""A minimal loopback CAN transport: a broker relaying fixed-size frame records over TCP, and a
python-can bus (``interface="relay"``, ``channel="127.0.0.1:PORT"``) for its clients.

Why it exists next to python-can-remote (``hil.rig.broker``): lock-step needs a round trip per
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

    python -m hil.rig.brokerd --kind relay [--host 127.0.0.1] [--port 0]   (or ``hil bus``)
"""

from __future__ import annotations

import select
import selectors
import socket
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

import can

__all__ = ["RelayBus", "serve"]

_REC = struct.Struct("<IBB2x8s")
_SIZE = _REC.size
_BATCH_MAX = 64  # frames held at most by batch_tx (1 KiB)
# the relay's first record to a client it has registered: the client's constructor waits for
# it, so a bus that is open is a bus that gets every frame sent after (no accept race)
_HELLO = _REC.pack(0xFFFFFFFF, 0, 0, b"HILRELAY")


def _pack(msg: can.Message) -> bytes:
    aid = msg.arbitration_id | (0x80000000 if msg.is_extended_id else 0)
    return _REC.pack(aid, msg.dlc, 1 if msg.is_remote_frame else 0, bytes(msg.data))


class RelayBus(can.BusABC):
    """python-can bus on a :func:`serve` relay. ``channel`` is ``HOST:PORT``."""

    def __init__(self, channel: str, batch_tx: bool = False, poll_s: float = 0.0,
                 **kwargs: Any) -> None:
        host, _, port = str(channel).rpartition(":")
        try:
            self.sock = socket.create_connection((host or "127.0.0.1", int(port)), timeout=5)
        except (OSError, ValueError) as exc:
            raise can.CanInitializationError(f"hil relay {channel}: {exc}") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            hello = self.sock.recv(_SIZE, socket.MSG_WAITALL)  # within the 5 s timeout
        except OSError as exc:
            self.sock.close()
            raise can.CanInitializationError(f"hil relay {channel}: {exc}") from None
        if hello != _HELLO:
            self.sock.close()
            raise can.CanInitializationError(
                f"hil relay {channel}: " + ("the relay refused the connection (full)" if not
                                            hello else "not a hil relay"))
        self.sock.settimeout(None)
        self._sel = _Readable(self.sock)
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
                ready = self._poll(timeout) or self._sel.wait(timeout)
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
        return bool(_spin(lambda: [True] if self._sel.wait(0.0) else [], budget))

    def shutdown(self) -> None:
        try:
            self.flush()
        except can.CanOperationError:
            pass  # the relay is gone: nothing to deliver to
        super().shutdown()
        self._sel.close()
        self.sock.close()


class _Readable:
    """Waits for a socket to be readable. select() has microsecond timeouts (poll and epoll
    whole milliseconds, which would make a real-time node up to 1 ms late) but cannot watch
    a descriptor numbered 1024 or more (a process that holds many files): poll then."""

    _FD_SETSIZE = 1024

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.poll: selectors.BaseSelector | None = None
        if sock.fileno() >= self._FD_SETSIZE:
            self.poll = selectors.PollSelector()
            self.poll.register(sock, selectors.EVENT_READ)

    def wait(self, timeout: float | None) -> bool:
        if self.poll is not None:
            return bool(self.poll.select(timeout))
        return bool(select.select([self.sock], [], [], timeout)[0])

    def close(self) -> None:
        if self.poll is not None:
            self.poll.close()


def _spin(check: Callable[[], list[Any]], seconds: float) -> list[Any]:
    """Call ``check`` until it returns something or ``seconds`` have passed (busy-polling)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        found = check()
        if found:
            return found
    return []


#: clients the relay serves at once; one more is refused (a rig uses 2-4)
MAX_CLIENTS = 64
#: bytes queued for one client that is not reading: 16384 frames, 16 s of a rig's traffic
#: (~1000 frames/s); past it the client is disconnected, so it can never stop the others
MAX_QUEUE_BYTES = 16384 * _SIZE
_KERNEL_SNDBUF = 64 * 1024  # the kernel's own queue per client (Linux doubles the figure)


class _Relay:
    """The relay's state: one listening socket, its clients and what each has yet to get.
    Every socket is non-blocking and nothing waits on one client: a frame for a client that
    is not reading joins its bounded queue, written when the socket can take it."""

    def __init__(self, lsock: socket.socket, log: Callable[[str], None]) -> None:
        self.lsock = lsock
        self.log = log
        self.sel = selectors.DefaultSelector()
        self.sel.register(lsock, selectors.EVENT_READ)
        self.inbox: dict[socket.socket, bytearray] = {}  # partial records read
        self.outbox: dict[socket.socket, bytearray] = {}  # bytes not yet written
        self.accept_paused_until = 0.0

    def accept(self) -> None:
        try:
            c, addr = self.lsock.accept()
        except OSError as exc:  # out of file descriptors: refuse for a while, keep relaying
            self.log(f"cannot accept a client ({exc.strerror}); pausing accepts for 0.1 s")
            self.sel.unregister(self.lsock)
            self.accept_paused_until = time.monotonic() + 0.1
            return
        if len(self.inbox) >= MAX_CLIENTS:
            self.log(f"refused {addr[0]}:{addr[1]}: {MAX_CLIENTS} clients already")
            c.close()
            return
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # a fixed kernel buffer, so how far a client may fall behind is what we say it is
        c.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _KERNEL_SNDBUF)
        c.setblocking(False)
        self.sel.register(c, selectors.EVENT_READ)
        self.inbox[c] = bytearray()
        self.outbox[c] = bytearray()
        self.queue(c, _HELLO)  # registered before it returns: no frame can miss it

    def resume_accepting(self) -> None:
        if self.accept_paused_until and time.monotonic() >= self.accept_paused_until:
            self.accept_paused_until = 0.0
            self.sel.register(self.lsock, selectors.EVENT_READ)

    def drop(self, c: socket.socket, why: str | None = None) -> None:
        """Forget a client (once; later events for it are ignored)."""
        if c not in self.inbox:
            return
        if why:
            self.log(f"disconnected a client: {why}")
        self.sel.unregister(c)
        del self.inbox[c], self.outbox[c]
        c.close()

    def queue(self, c: socket.socket, data: bytes) -> None:
        out = self.outbox[c]
        was_empty = not out
        out += data
        if len(out) > MAX_QUEUE_BYTES:
            self.drop(c, f"it fell {len(out) // _SIZE} frames behind (limit "
                         f"{MAX_QUEUE_BYTES // _SIZE})")
            return
        self.write(c)
        if was_empty and c in self.outbox and self.outbox[c]:
            self.sel.modify(c, selectors.EVENT_READ | selectors.EVENT_WRITE)

    def write(self, c: socket.socket) -> None:
        out = self.outbox[c]
        try:
            sent = c.send(out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.drop(c)
            return
        del out[:sent]
        if not out:
            self.sel.modify(c, selectors.EVENT_READ)

    def read(self, c: socket.socket) -> None:
        try:
            chunk = c.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            chunk = b""
        if not chunk:
            self.drop(c)
            return
        buf = self.inbox[c]
        buf += chunk
        whole = len(buf) - len(buf) % _SIZE
        if not whole:
            return
        out = bytes(buf[:whole])
        del buf[:whole]
        for other in list(self.outbox):
            if other is not c and other in self.outbox:
                self.queue(other, out)

    def handle(self, events: list[tuple[selectors.SelectorKey, int]]) -> None:
        for key, mask in events:
            s = key.fileobj
            if s is self.lsock:
                self.accept()
                continue
            assert isinstance(s, socket.socket)
            if mask & selectors.EVENT_WRITE and s in self.outbox:
                self.write(s)
            if mask & selectors.EVENT_READ and s in self.inbox:
                self.read(s)


def serve(host: str = "127.0.0.1", port: int = 0, poll_s: float = 0.0,
          log: Callable[[str], None] | None = None,
          ready: Callable[[int], None] | None = None) -> None:
    """Relay until interrupted. ``ready(port)`` is called once it listens (default: print
    ``PORT <n>``, what :class:`hil.rig.broker.Broker` reads). ``poll_s``: after each batch,
    busy-poll this long for the next before sleeping (a wake-up less per hop). ``log``:
    where a refused or disconnected client is reported (default stderr)."""
    lsock = socket.create_server((host, port))
    lsock.setblocking(False)
    if ready is None:
        print(f"PORT {lsock.getsockname()[1]}", flush=True)
    else:
        ready(lsock.getsockname()[1])
    relay = _Relay(lsock, log or (lambda text: print(f"hil relay: {text}", file=sys.stderr,
                                                     flush=True)))
    try:
        while True:
            timeout = 0.1 if relay.accept_paused_until else None
            relay.handle(_spin(lambda: relay.sel.select(0.0), poll_s) or
                         relay.sel.select(timeout))
            relay.resume_accepting()
    except KeyboardInterrupt:
        pass
    finally:  # a stop may land anywhere above: close every socket, forget nothing by hand
        for c in list(relay.inbox):
            c.close()
        relay.sel.close()
        lsock.close()
