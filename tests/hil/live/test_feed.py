"""The live feed: a bounded log of decoded samples read through per-page cursors, and
per-message tallies (count, cycle, jitter, errors)."""

import pytest

from hil.live.feed import LiveFeed, MessageTally


def test_a_reader_gets_every_sample_once_in_order():
    feed = LiveFeed()
    feed.add(0.00, "EMS_1", {"EngineSpeed": 1500.0, "EngineTorqueActual": 10.0})
    feed.add(0.01, "EMS_1", {"EngineSpeed": 1501.0, "EngineTorqueActual": 11.0})
    new, cursor, lost = feed.since(0)
    assert new["EMS_1.EngineSpeed"] == ([0.0, 0.01], [1500.0, 1501.0])
    assert lost == 0
    assert feed.since(cursor) == ({}, cursor, 0)
    feed.add(0.02, "EMS_1", {"EngineSpeed": 1502.0})
    assert feed.since(cursor)[0] == {"EMS_1.EngineSpeed": ([0.02], [1502.0])}


def test_two_pages_read_the_same_samples_with_their_own_cursors():
    feed = LiveFeed()
    feed.add(0.0, "TCU_1", {"ClampForceActual": 2000.0})
    first, c1, _ = feed.since(0)
    second, c2, _ = feed.since(0)
    assert first == second and c1 == c2


def test_a_page_that_falls_behind_loses_the_oldest_and_is_told_how_many():
    feed = LiveFeed(maxlen=5)
    for i in range(8):
        feed.add(i * 0.01, "ESC_2", {"VehicleSpeed": float(i)})
    new, _, lost = feed.since(0)
    assert lost == 3
    assert new["ESC_2.VehicleSpeed"][1] == [3.0, 4.0, 5.0, 6.0, 7.0]


def test_the_tally_counts_frames_and_measures_cycle_and_jitter():
    tally = MessageTally()
    for t in (0.0, 0.010, 0.021, 0.030):
        tally.add_frame(t)
    assert tally.count == 4
    assert tally.cycle_ms == pytest.approx(10.0)
    assert tally.jitter_ms == pytest.approx(0.8165, rel=1e-3)  # gaps 10, 11, 9 ms


def test_errors_are_counted_per_message_and_kind():
    feed = LiveFeed()
    feed.count_error("EMS_1", "e2e")
    feed.count_error("EMS_1", "intrusion")
    feed.count_error("EMS_1", "e2e")
    t = feed.snapshot()["EMS_1"]
    assert (t.e2e_errors, t.intrusions, t.count) == (2, 1, 0)
    with pytest.raises(KeyError):
        feed.count_error("EMS_1", "nonsense")
