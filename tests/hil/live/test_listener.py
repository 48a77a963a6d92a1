"""The live view's listener: every frame of a real run decoded as ``hil decode`` decodes it,
on simulation time; EndOfRun and a failing bus recorded; a corrupt or unknown frame counted,
never raised; fed through a real python-can bus and Notifier."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import can
import pytest

from dbc.network import load_network
from hil.analysis.decode import decode_log
from hil.live.feed import LiveFeed
from hil.live.listener import BusFeed, all_signals

NET = load_network()


@pytest.fixture(scope="module")
def lockstep_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("ls")
    log = d / "run.blf"
    r = subprocess.run([sys.executable, "-m", "hil", "run", "tip-in", "--lockstep", "-i",
                        "virtual", "--param", "duration_s=1.5", "--log", str(log)],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    return log


def _fed(log: Path, periods: str = "time") -> tuple[BusFeed, LiveFeed]:
    feed = LiveFeed()
    listener = BusFeed(NET, feed, periods)
    for msg in can.LogReader(str(log)):
        listener.on_message_received(msg)
    return listener, feed


def test_every_frame_is_decoded_as_hil_decode_does_on_simulation_time(lockstep_log: Path):
    listener, feed = _fed(lockstep_log)
    new, _, lost = feed.since(0)
    assert lost == 0
    dec = decode_log(lockstep_log)
    times, values = dec.series("CLUTCH_DIAG", "AccelMeasured")
    live_t, live_v = new["CLUTCH_DIAG.AccelMeasured"]
    # from the scenario's second period (its first sync says SimTime 0, like the pre-roll's)
    running = [(t, v) for t, v in zip(times, values, strict=True) if t > 0.005]
    assert live_v == [v for _, v in running]  # the same frames, the same values
    assert max(abs(a - t) for a, (t, _) in zip(live_t, running, strict=True)) < 1e-6
    # the pre-roll is counted, not drawn
    assert feed.snapshot()["CLUTCH_DIAG"].count == len(times)
    assert listener.state == "ended"  # the EndOfRun sync
    assert listener.sim_s == pytest.approx(1.5, abs=0.02)


def test_a_clean_run_has_no_e2e_error_and_no_intrusion(lockstep_log: Path):
    for periods in ("time", "sync"):
        _, feed = _fed(lockstep_log, periods)
        tallies = feed.snapshot()
        assert sum(t.e2e_errors for t in tallies.values()) == 0
        assert sum(t.intrusions for t in tallies.values()) == 0
        assert tallies["EMS_1"].count > 100


def test_a_corrupt_frame_is_an_e2e_error_and_junk_is_never_raised(lockstep_log: Path):
    feed = LiveFeed()
    listener = BusFeed(NET, feed)
    frames = [m for m in can.LogReader(str(lockstep_log))][:400]
    ems = next(i for i, m in enumerate(frames) if m.arbitration_id == NET.spec("EMS_1").frame_id)
    bad = bytearray(frames[ems].data)
    bad[0] ^= 0xFF  # the CRC
    frames[ems] = can.Message(arbitration_id=frames[ems].arbitration_id, data=bytes(bad),
                              is_extended_id=False, timestamp=frames[ems].timestamp)
    frames.insert(ems + 1, can.Message(arbitration_id=NET.spec("TCU_1").frame_id, data=b"\x01",
                                       is_extended_id=False, timestamp=frames[ems].timestamp))
    frames.insert(ems + 1, can.Message(arbitration_id=0x7FF, data=b"\x00" * 8,
                                       is_extended_id=False, timestamp=frames[ems].timestamp))
    for msg in frames:
        listener.on_message_received(msg)
    assert feed.snapshot()["EMS_1"].e2e_errors == 1
    assert listener.frames > 300  # it went on after the junk


def test_the_bus_failing_is_recorded_as_gone():
    listener = BusFeed(NET, LiveFeed())
    listener.on_error(OSError("relay closed"))
    assert (listener.state, listener.error) == ("gone", "relay closed")


def test_over_a_real_python_can_bus_and_notifier(lockstep_log: Path):
    channel = "live-test-bus"
    feed = LiveFeed()
    got = threading.Event()
    listener = BusFeed(NET, feed)

    class Seen(can.Listener):
        def on_message_received(self, msg: can.Message) -> None:
            if msg.arbitration_id == NET.spec("HARNESS_SYNC").frame_id:
                got.set()

    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel)
    notifier = can.Notifier(rx, [listener, Seen()])
    try:
        for msg in list(can.LogReader(str(lockstep_log)))[:200]:
            tx.send(msg)
        assert got.wait(10)
    finally:
        notifier.stop()
        rx.shutdown()
        tx.shutdown()
    assert listener.frames > 0 and listener.state == "live"


def test_every_dbc_signal_can_be_picked():
    names = all_signals(NET)
    assert "EMS_1.EngineSpeed" in names and "TCU_1.ClampForceActual" in names
    assert len(names) == sum(len(m.signals) for m in NET.db.messages)


def test_a_second_sender_interleaving_is_an_intrusion_event(lockstep_log: Path):
    """A copy of a genuine EMS_1 frame right after it (its alive counter repeats): what a
    forger who replays frames gives away, whatever the listener's timing."""
    frames = list(can.LogReader(str(lockstep_log)))
    ems_id = NET.spec("EMS_1").frame_id
    at = [i for i, m in enumerate(frames) if m.arbitration_id == ems_id][100]
    frames.insert(at + 1, frames[at])
    feed = LiveFeed()
    listener = BusFeed(NET, feed)
    for msg in frames:
        listener.on_message_received(msg)
    tallies = feed.snapshot()
    assert tallies["EMS_1"].intrusions == 1
    assert sum(t.intrusions for name, t in tallies.items() if name != "EMS_1") == 0


def test_on_a_bus_without_syncs_frames_are_drawn_on_bus_time(lockstep_log: Path):
    """No HARNESS_SYNC within 2 s of bus time: a bus without a harness; what was held is
    drawn from the first frame on (and everything after it)."""
    sync_id = NET.spec("HARNESS_SYNC").frame_id
    frames = [m for m in can.LogReader(str(lockstep_log)) if m.arbitration_id != sync_id]
    assert frames[-1].timestamp - frames[0].timestamp > 2.0
    feed = LiveFeed()
    listener = BusFeed(NET, feed)
    for msg in frames:
        listener.on_message_received(msg)
    t, _ = feed.since(0)[0]["EMS_1.EngineSpeed"]
    assert t[0] == pytest.approx(frames[0].timestamp - frames[0].timestamp, abs=0.02)
    assert len(t) == feed.snapshot()["EMS_1"].count  # every frame drawn
    assert t == sorted(t)
