"""Pedal-event detection at its boundaries: the debounce counts fast pedal windows one by one
in either direction, restarts on a reversal, and the pre-event acceleration picks the mode."""

import pytest

from ecu.modes import IDLE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT, classify_event, update_debounce


def test_a_window_exactly_at_the_threshold_counts_in_both_directions(cal):
    th = cal.pedal_rate_threshold_raw
    assert update_debounce(0, th, cal) == 1
    assert update_debounce(0, -th, cal) == -1
    assert update_debounce(3, th - 1, cal) == 0
    assert update_debounce(-3, -th + 1, cal) == 0


@pytest.mark.parametrize("sign", [1, -1])
def test_the_count_grows_by_one_per_window(cal, sign):
    th = cal.pedal_rate_threshold_raw
    count = 0
    for n in range(1, 6):
        count = update_debounce(count, sign * th, cal)
        assert count == sign * n


@pytest.mark.parametrize("sign", [1, -1])
def test_a_reversal_restarts_the_count(cal, sign):
    th = cal.pedal_rate_threshold_raw
    assert update_debounce(-sign * 4, sign * th, cal) == sign


def test_pre_event_acceleration_at_the_threshold_is_a_backlash_tip_in(cal):
    n, thr = cal.debounce_steps, cal.backlash_accel_threshold
    assert classify_event(n, thr, cal) == TIP_IN_BACKLASH
    assert classify_event(n, thr + 1, cal) == TIP_IN
    assert classify_event(-n, thr + 100, cal) == TIP_OUT
    assert classify_event(n - 1, thr + 100, cal) == IDLE
    assert classify_event(-n + 1, thr + 100, cal) == IDLE
