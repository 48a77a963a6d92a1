"""The frame relay: every frame to every other client, in order, flags intact; a clear error
for a relay that is not there."""

import time

import can
import pytest

from hil.rig.broker import Broker

pytestmark = pytest.mark.slow  # a relay process


@pytest.fixture
def relay():
    with Broker(kind="relay") as b:
        yield b


def test_frames_reach_every_other_client_in_order(relay):
    buses = [can.Bus(interface="relay", channel=relay.channel) for _ in range(3)]
    try:
        for i in range(300):
            buses[0].send(can.Message(arbitration_id=0x120, data=i.to_bytes(2, "little"),
                                      is_extended_id=False))
        for b in buses[1:]:
            got = [int.from_bytes(b.recv(2.0).data, "little") for _ in range(300)]
            assert got == list(range(300))
        assert buses[0].recv(0.2) is None  # not echoed to the sender
    finally:
        for b in buses:
            b.shutdown()


def test_ids_lengths_and_flags_survive(relay):
    a = can.Bus(interface="relay", channel=relay.channel)
    b = can.Bus(interface="relay", channel=relay.channel)
    try:
        sent = [can.Message(arbitration_id=0x1ABCDEF0 & 0x1FFFFFFF, data=b"\x01\x02",
                            is_extended_id=True),
                can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
                can.Message(arbitration_id=0x100, is_remote_frame=True, dlc=8,
                            is_extended_id=False)]
        for m in sent:
            a.send(m)
        for m in sent:
            r = b.recv(2.0)
            assert (r.arbitration_id, r.is_extended_id, r.is_remote_frame, r.dlc) == \
                (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc)
            if not m.is_remote_frame:
                assert bytes(r.data) == bytes(m.data)
    finally:
        a.shutdown()
        b.shutdown()


def test_no_relay_is_a_clear_error():
    with pytest.raises(can.CanInitializationError, match="hil relay 127.0.0.1:1"):
        can.Bus(interface="relay", channel="127.0.0.1:1")


def frame(i: int) -> can.Message:
    return can.Message(arbitration_id=0x120, data=i.to_bytes(2, "little"), is_extended_id=False)


def test_batch_tx_holds_a_burst_until_the_sender_reads_then_sends_it_in_order(relay):
    a = can.Bus(interface="relay", channel=relay.channel, batch_tx=True)
    b = can.Bus(interface="relay", channel=relay.channel)
    try:
        for i in range(5):
            a.send(frame(i))
        assert b.recv(0.2) is None  # held by the sender
        assert a.recv(0.0) is None  # reading flushes the burst
        assert [int.from_bytes(b.recv(2.0).data, "little") for _ in range(5)] == list(range(5))
        for i in range(100):  # a long burst goes out every 64 frames without a read
            a.send(frame(i))
        assert [int.from_bytes(b.recv(2.0).data, "little") for _ in range(64)] == \
            list(range(64))
        assert b.recv(0.2) is None
        a.shutdown()  # shutting down sends what is held
        assert [int.from_bytes(b.recv(2.0).data, "little") for _ in range(36)] == \
            list(range(64, 100))
    finally:
        a.shutdown()
        b.shutdown()


def test_polling_client_and_relay_deliver_the_same_frames():
    with Broker(kind="relay", poll_s=0.002) as polling:
        a = can.Bus(interface="relay", channel=polling.channel, poll_s=0.002)
        b = can.Bus(interface="relay", channel=polling.channel, poll_s=0.002)
        try:
            for i in range(50):
                a.send(frame(i))
                assert int.from_bytes(b.recv(2.0).data, "little") == i
                b.send(frame(1000 + i))
                assert int.from_bytes(a.recv(2.0).data, "little") == 1000 + i
            assert a.recv(0.05) is None  # polling never invents a frame
        finally:
            a.shutdown()
            b.shutdown()


def test_a_client_that_never_reads_cannot_stop_the_others(relay):
    """It is disconnected once its queue is full; the others get every frame, in order, and
    the relay stays up."""
    import socket

    from canlink.relay import MAX_QUEUE_BYTES

    silent = socket.socket()  # connects, never reads
    silent.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    silent.connect(("127.0.0.1", relay.port))
    a = can.Bus(interface="relay", channel=relay.channel, batch_tx=True)
    b = can.Bus(interface="relay", channel=relay.channel)
    n = 3 * MAX_QUEUE_BYTES // 16  # more than the relay and the kernels queue for one client
    try:
        got = []
        for i in range(n):
            a.send(frame(i % 60000))
            if i % 64 == 63:
                a.flush()
                while (m := b.recv(0.0)) is not None:
                    got.append(int.from_bytes(m.data, "little"))
        a.flush()
        while len(got) < n and (m := b.recv(5.0)) is not None:
            got.append(int.from_bytes(m.data, "little"))
        assert got == [i % 60000 for i in range(n)]
        assert relay.alive()
        silent.settimeout(5.0)  # it was dropped: its stream ends (a timeout fails the test)
        while silent.recv(65536):
            pass
        c = can.Bus(interface="relay", channel=relay.channel)  # and new clients still join
        c.shutdown()
    finally:
        silent.close()
        a.shutdown()
        b.shutdown()


def test_clients_that_vanish_mid_stream_never_crash_the_relay(relay):
    import socket

    a = can.Bus(interface="relay", channel=relay.channel)
    b = can.Bus(interface="relay", channel=relay.channel)
    try:
        for i in range(200):
            s = socket.create_connection(("127.0.0.1", relay.port))
            s.sendall(b"\x00" * 7)  # half a record, then gone
            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
            s.close()  # a reset, not a clean close
            a.send(frame(i))
        assert [int.from_bytes(b.recv(5.0).data, "little") for _ in range(200)] == \
            list(range(200))
        assert relay.alive()
    finally:
        a.shutdown()
        b.shutdown()


def _connect_within(channel: str, seconds: float) -> can.BusABC:
    """A relay client, retrying while the relay (another process) has yet to notice that a
    client closed: its close and our connect race."""
    deadline = time.monotonic() + seconds
    while True:
        try:
            return can.Bus(interface="relay", channel=channel)
        except can.CanInitializationError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.01)  # polling an outcome, with a deadline


def test_connections_past_the_limit_are_refused_in_one_clear_error(relay):
    from canlink.relay import MAX_CLIENTS

    buses = [can.Bus(interface="relay", channel=relay.channel) for _ in range(MAX_CLIENTS)]
    try:
        with pytest.raises(can.CanInitializationError, match="refused the connection"):
            can.Bus(interface="relay", channel=relay.channel)
        buses.pop().shutdown()  # a free place is taken again, once the relay saw it close
        buses.append(_connect_within(relay.channel, 5.0))
        buses[0].send(frame(7))
        assert int.from_bytes(buses[-1].recv(5.0).data, "little") == 7
    finally:
        for bus in buses:
            bus.shutdown()


def test_a_process_holding_more_than_1024_descriptors_can_use_the_relay(relay):
    import os

    held = [os.open(os.devnull, os.O_RDONLY) for _ in range(1100)]
    try:
        a = can.Bus(interface="relay", channel=relay.channel)
        b = can.Bus(interface="relay", channel=relay.channel)
        assert b.fileno() >= 1024
        a.send(frame(5))
        assert int.from_bytes(b.recv(5.0).data, "little") == 5
        assert b.recv(0.01) is None
        a.shutdown()
        b.shutdown()
    finally:
        for fd in held:
            os.close(fd)


def test_a_relay_out_of_file_descriptors_keeps_relaying_and_says_why():
    """Out of descriptors, the relay refuses new clients for a while (one line on its
    stderr) instead of dying with a misleading "cannot bind"."""
    import resource
    import socket
    import subprocess
    import sys

    def few_descriptors() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (24, 24))

    relay = subprocess.Popen([sys.executable, "-m", "hil.rig.brokerd"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, preexec_fn=few_descriptors)
    extra = []
    try:
        port = int(relay.stdout.readline().split()[1])
        a = can.Bus(interface="relay", channel=f"127.0.0.1:{port}")
        b = can.Bus(interface="relay", channel=f"127.0.0.1:{port}")
        for _ in range(30):  # more connections than it has descriptors left
            extra.append(socket.create_connection(("127.0.0.1", port)))
        for i in range(20):
            a.send(frame(i))
            assert int.from_bytes(b.recv(5.0).data, "little") == i
        assert relay.poll() is None
        a.shutdown()
        b.shutdown()
    finally:
        for s in extra:
            s.close()
        relay.terminate()
        _, err = relay.communicate(timeout=10)
    assert "cannot accept a client (Too many open files)" in err
    assert "cannot bind" not in err
