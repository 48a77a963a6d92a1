"""What the ECU remembers between periods (``EcuState``: what a calibration engineer sees when
measuring the ECU): counters that mean what their names say and saturate instead of growing,
and no event state left behind once the event is over or a fault has ended it."""

import random
from dataclasses import replace

import pytest

from ecu.calibration import calibrate
from ecu.core import EcuInputs, initial_state, step
from ecu.modes import FAULT, IDLE, INIT, REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT

BASE = EcuInputs(pedal_raw=31, engine_speed_raw=6000, engine_torque_raw=1100,
                 wheel_fl_raw=4841, wheel_fr_raw=4841, trans_speed_raw=6000, gear_raw=1)
EVENT_MODES = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT)
CLEAN_EVENT_STATE = {"gain": 0, "integ": 0, "tc_unm": 0, "reengage_du": 0, "ramping": False,
                     "feedforward": False}


def pedal_event(k, press=True):
    """A 12.4 -> 62.4 % tip-in (or the reverse) at step 5, the torque following."""
    lo, hi = 31, 156
    p = lo + 25 * min(max(k - 4, 0), 5) if press else hi - 25 * min(max(k - 4, 0), 5)
    return replace(BASE, pedal_raw=p, engine_torque_raw=1100 + 10 * (p - 31),
                   wheel_fl_raw=BASE.wheel_fl_raw + k, wheel_fr_raw=BASE.wheel_fr_raw + k)


def trace(cal, inputs):
    st, states = initial_state(cal), []
    for x in inputs:
        st, out = step(st, x, cal)
        states.append((st, out))
    return states


def with_slip_closing(x, k):
    """Input speed a little below the engine's for a while, then locked."""
    return replace(x, trans_speed_raw=x.engine_speed_raw - (40 if k < 60 else 0))


def whole_event(cal, press=True):
    power_up = [pedal_event(0, press)] * 20
    return power_up + [with_slip_closing(pedal_event(k, press), k) for k in range(400)]


@pytest.mark.parametrize("press", [True, False])
@pytest.mark.parametrize("faults", [(), (80, 200, 201, 250)])
def test_steps_count_the_periods_since_the_mode_changed(cal, press, faults):
    inputs = [replace(x, wheels_ok=False) if k in faults else x
              for k, x in enumerate(whole_event(cal, press))]
    states = trace(cal, inputs)
    modes = [out.mode for _, out in states]
    assert {IDLE} <= set(modes) and set(modes) & set(EVENT_MODES)
    assert (FAULT in modes) == bool(faults)
    since = 0
    for k, (st, _) in enumerate(states):
        since = 0 if k == 0 or modes[k] != modes[k - 1] else since + 1
        assert st.steps == since or modes[k] == INIT, k


@pytest.mark.parametrize("press", [True, False])
def test_event_steps_count_from_the_start_of_the_event_through_reengagement(cal, press):
    states = trace(cal, whole_event(cal, press))
    start = next(k for k, (_, out) in enumerate(states) if out.mode in EVENT_MODES)
    for k, (st, out) in enumerate(states[start:], start=start):
        if out.mode == IDLE:
            break
        assert st.event_steps == k - start
        assert st.event_mode == states[start][1].mode


@pytest.mark.parametrize("press", [True, False])
def test_back_in_idle_nothing_of_the_event_is_left(cal, press):
    states = trace(cal, whole_event(cal, press))
    modes = [out.mode for _, out in states]
    back = next(k for k in range(1, len(modes)) if modes[k] == IDLE and modes[k - 1] == REENGAGE)
    for st, _ in states[back:]:
        assert {f: getattr(st, f) for f in CLEAN_EVENT_STATE} == CLEAN_EVENT_STATE
        assert st.clamp_raw == cal.clamp_max_raw


@pytest.mark.parametrize("press", [True, False])
def test_a_fault_ends_the_event_and_leaves_nothing_of_it(cal, press):
    """Whatever period of the event (I-law, feed-forward, re-engagement, ramp) it hits."""
    inputs = whole_event(cal, press)
    states = trace(cal, inputs)
    active = [k for k, (_, out) in enumerate(states) if out.mode in EVENT_MODES + (REENGAGE,)]
    assert any(states[k][0].feedforward for k in active) != press
    assert any(states[k][0].reengage_du for k in active)
    assert any(states[k][0].ramping for k in active)
    for at in active:
        faulty = list(inputs)
        faulty[at] = replace(faulty[at], wheels_ok=False)
        st, out = trace(cal, faulty)[at]
        assert out.mode == FAULT and st.steps == 0
        assert {f: getattr(st, f) for f in CLEAN_EVENT_STATE} == CLEAN_EVENT_STATE
        assert out.gain_raw == 0 and out.clutch_torque_cmd_raw == 0


def test_the_lock_counter_counts_periods_inside_the_lock_band(cal):
    inputs = [replace(BASE, trans_speed_raw=BASE.engine_speed_raw - s)
              for s in [0, 0, 0, cal.lock_slip_raw, -cal.lock_slip_raw, cal.lock_slip_raw + 1,
                        0, -cal.lock_slip_raw - 1, 0, 0]]
    counts = [st.lock_count for st, _ in trace(cal, inputs)]
    assert counts == [1, 2, 3, 4, 5, 0, 1, 0, 1, 2]


def test_good_and_filled_count_valid_periods(cal):
    rng = random.Random(5)
    ok = [False] * 3 + [rng.random() < 0.8 for _ in range(200)]  # invalid from power-up
    states = trace(cal, [replace(BASE, engine_ok=o) for o in ok])
    run = 0
    for k, (st, _) in enumerate(states):
        run = run + 1 if ok[k] else 0
        assert st.good_count == run
        assert st.filled == sum(ok[: k + 1])


def test_power_up_state(cal):
    st = initial_state(cal)
    assert st.mode == INIT and st.clamp_raw == cal.clamp_max_raw
    assert {f: getattr(st, f) for f in CLEAN_EVENT_STATE} == CLEAN_EVENT_STATE
    assert (st.steps, st.debounce, st.lock_count, st.good_count, st.filled, st.implausible) == \
        (0, 0, 0, 0, 0, 0)
    assert set(st.wheel_hist) == set(st.pedal_hist) == set(st.torque_hist) == {0}
    # the windows: acceleration over the pedal window and the debounce, and one more sample
    assert len(st.wheel_hist) == cal.accel_window_steps + cal.pedal_window_steps + \
        cal.debounce_steps + 1
    assert len(st.pedal_hist) == cal.pedal_window_steps + 1
    assert len(st.torque_hist) == cal.pedal_window_steps + cal.debounce_steps + 1


SATURATING = {"steps": 1 << 20, "event_steps": 1 << 20, "filled": 1 << 16,
              "good_count": 1 << 16, "lock_count": 255, "implausible": 255}


@pytest.mark.parametrize("counter", sorted(SATURATING))
def test_counters_saturate_at_their_limit(cal, counter):
    """A counter at its limit stays there (the C twin's fixed-width fields must not wrap)."""
    top = SATURATING[counter]
    st = trace(cal, [BASE] * 20)[-1][0]._replace(**{counter: top})
    x = BASE
    if counter == "implausible":  # a pedal step the torque does not follow
        x = replace(BASE, pedal_raw=200)
    for _ in range(4):
        st, _ = step(st, x, cal)
    assert getattr(st, counter) == top


def test_the_pedal_debounce_saturates(cal):
    st = trace(cal, [BASE] * 20)[-1][0]._replace(debounce=255)
    st, _ = step(st, replace(BASE, pedal_raw=255), cal)
    assert st.debounce == 255
    st = st._replace(debounce=-255)
    st, _ = step(st, replace(BASE, pedal_raw=0), cal)
    assert st.debounce == -255


@pytest.mark.parametrize("period_s", [0.010, 0.005])
def test_recovery_from_a_fault_outlasts_every_input_window(vehicle, period_s):
    """What the histories held while an input was invalid is gone before the ECU can act on
    it again: the recovery (``recover_steps`` valid periods) refills every window."""
    c = calibrate(vehicle, period_s)
    st = initial_state(c)
    assert c.recover_steps > max(len(st.pedal_hist), len(st.torque_hist)) + c.debounce_steps
