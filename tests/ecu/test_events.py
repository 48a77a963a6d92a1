"""One event through the core, at the edges the design states: when the ramp back starts, when
the re-engagement escalates, that the I-law never winds below zero torque, what the
plausibility window sees, the pre-event acceleration's window, the tip-out feed-forward to the
micro-newton-metre, a gear lost mid-event and the torque report's ceiling."""

from dataclasses import replace

import pytest

from ecu.calibration import calibrate
from ecu.core import EcuInputs, initial_state, step
from ecu.modes import IDLE, REENGAGE, TIP_IN, TIP_IN_BACKLASH, TIP_OUT

BASE = EcuInputs(pedal_raw=31, engine_speed_raw=6000, engine_torque_raw=1100,
                 wheel_fl_raw=4841, wheel_fr_raw=4841, trans_speed_raw=6000, gear_raw=1)
EVENT = (TIP_IN, TIP_IN_BACKLASH, TIP_OUT)


def tip(k, press=True, wheel_rate=1, slip=0, torque=None):
    """Period ``k`` of a 12.4 -> 62.4 % press (or the release) from period 5, the engine
    torque following (or ``torque``); wheels rising by ``wheel_rate`` LSB per period; the
    input speed ``slip`` below the engine's."""
    n = min(max(k - 4, 0), 5)
    p = 31 + 25 * n if press else 156 - 25 * n
    return replace(BASE, pedal_raw=p,
                   engine_torque_raw=1100 + 10 * (p - 31) if torque is None else torque,
                   wheel_fl_raw=BASE.wheel_fl_raw + wheel_rate * k,
                   wheel_fr_raw=BASE.wheel_fr_raw + wheel_rate * k,
                   trans_speed_raw=BASE.engine_speed_raw - slip)


def trace(cal, inputs, power_up=20):
    st, rows = initial_state(cal), []
    for x in [inputs[0]] * power_up + list(inputs):
        st, out = step(st, x, cal)
        rows.append((st, out))
    return rows[power_up:]


def first(rows, mode):
    return next(k for k, (_, o) in enumerate(rows) if o.mode == mode)


@pytest.mark.parametrize("locked_for", [None, 1, 2, 3, 4, 8])
def test_the_ramp_back_starts_with_reengagement_iff_the_lock_was_confirmed(cal, locked_for):
    """The slip inside the lock band for the last ``locked_for`` periods of the I-law (None:
    throughout): the clamp ramps back at once exactly if that is ``lock_confirm_steps`` or
    more; otherwise the re-engagement's I-law runs first. It starts from no extra
    acceleration."""
    end = first(trace(cal, [tip(k) for k in range(120)]), REENGAGE)
    since = 0 if locked_for is None else end - locked_for + 1
    rows = trace(cal, [tip(k, slip=0 if k >= since else 200) for k in range(120)])
    r = first(rows, REENGAGE)
    st, out = rows[r]
    assert r == end and st.reengage_du == 0
    assert st.lock_count == (locked_for or st.lock_count)
    assert st.ramping == (st.lock_count >= cal.lock_confirm_steps)
    if st.ramping:
        assert out.clamp_force_req_raw == min(rows[r - 1][1].clamp_force_req_raw +
                                              cal.clamp_ramp_raw, cal.clamp_max_raw)


def stuck_reengagement(cal, periods=420):
    """Wheels accelerating far faster than desired and a slip that never closes: the I-law
    holds the capacity at zero and the re-engagement goes on until it escalates."""
    return trace(cal, [tip(k, wheel_rate=50, slip=2000) for k in range(periods)])


def test_the_reengagement_offset_escalates_exactly_after_its_time(cal):
    rows = stuck_reengagement(cal)
    r = first(rows, REENGAGE)
    dus = [(st.steps, st.reengage_du) for st, o in rows[r:] if o.mode == REENGAGE]
    assert all(du <= cal.reengage_du_max for s, du in dus if s < cal.reengage_escalate_steps)
    after = [du for s, du in dus if s >= cal.reengage_escalate_steps]
    assert len(after) > 10
    assert after[0] == cal.reengage_du_max + cal.reengage_du_rate
    assert all(b - a == cal.reengage_du_rate for a, b in zip(after, after[1:], strict=False))


@pytest.mark.parametrize("form", ["after", "inside"])
def test_the_i_law_never_winds_below_zero_torque(vehicle, form):
    """With the wheels far ahead of the desired acceleration the capacity goes to zero and
    the integrator stops there (anti-windup), in the I-law and in the re-engagement: it may
    cross zero by the one step that took the capacity to zero, never further."""
    c = calibrate(vehicle, 0.010, schedule="constant", gain_form=form)
    rows = stuck_reengagement(c)
    active = [(st, o) for st, o in rows if o.mode in EVENT + (REENGAGE,)]
    assert {o.mode for _, o in active} >= {TIP_IN, REENGAGE}
    assert min(o.clamp_force_req_raw for _, o in active) == 0  # it did reach zero torque
    held = [(a.integ, b.integ) for (a, oa), (b, ob) in zip(active, active[1:], strict=False)
            if a.tc_unm == 0 and oa.mode == ob.mode]
    assert len(held) > 100 and all(after >= before for before, after in held)


def detection_period(cal, press=True):
    """The period a pedal event is detected in, with the torque following."""
    rows = trace(cal, [tip(k, press) for k in range(40)])
    return next(k for k, (_, o) in enumerate(rows) if o.mode in EVENT)


@pytest.mark.parametrize("press", [True, False])
@pytest.mark.parametrize(("rise_raw", "at", "follows"), [
    (30, "last", True),  # exactly the stated 3 N m, in the detection period itself
    (30, "first", True),  # ... or right after the window's oldest sample
    (29, "last", False),  # one LSB (0.1 N m) short
])
def test_the_torque_must_move_by_the_stated_amount_within_the_window(cal, press, rise_raw,
                                                                     at, follows):
    """Plausibility: the engine torque's change from the window's oldest to its newest sample
    (``pedal_window_steps + debounce_steps`` periods) must reach ``torque_follow_cnm`` (in the
    pedal's direction), wherever in the window it happened."""
    assert cal.torque_follow_cnm == 10 * 30
    k_det = detection_period(cal, press)
    window = cal.pedal_window_steps + cal.debounce_steps
    jump_at = k_det if at == "last" else k_det - window + 1
    sign, start = (1, 1100) if press else (-1, 2350)
    xs = [replace(tip(k, press), engine_torque_raw=start + sign * rise_raw * (k >= jump_at))
          for k in range(40)]
    rows = trace(cal, xs)
    detected = [k for k, (_, o) in enumerate(rows) if o.mode in EVENT]
    assert bool(detected) == follows
    assert not detected or detected[0] == k_det  # in the same period, not a later one


def test_the_pre_event_acceleration_is_measured_over_the_whole_window_before_the_pedal(cal):
    """One wheel rising by 1 LSB a period: 125 mrad/s^2 over the acceleration window before
    the pedal moved. Against a threshold of 110 that is a loaded driveline (TIP_IN); any
    shorter window would read less and choose the backlash mode."""
    steady = trace(cal, [replace(BASE, wheel_fl_raw=BASE.wheel_fl_raw + k)
                         for k in range(30)])
    assert steady[-1][1].accel_measured_raw == 125
    c = replace(cal, backlash_accel_threshold=110)
    xs = [replace(tip(k), wheel_fl_raw=BASE.wheel_fl_raw + k, wheel_fr_raw=BASE.wheel_fr_raw)
          for k in range(-30, 40)]  # rising well before the pedal moves at period 5
    modes = {o.mode for _, o in trace(c, xs, power_up=0)}
    assert TIP_IN in modes and TIP_IN_BACKLASH not in modes


def test_the_tip_out_feed_forward_is_the_margin_times_the_locked_torque(vehicle):
    """At the tip-out the capacity starts at ``tip_out_margin`` x (Tf - If n u), to the
    micro-newton-metre (gain inside the integrator: the capacity is the integrator)."""
    c = calibrate(vehicle, 0.010, schedule="constant", gain_form="inside")
    rows = trace(c, [tip(k, press=False) for k in range(40)])
    k = first(rows, TIP_OUT)
    st, out = rows[k]
    tf_cnm = (rows[k][0].torque_hist[-1])
    g = c.gear(1)
    locked_unm = tf_cnm * 10_000 - out.accel_desired_raw * g.ifn_q8 / 256
    assert st.tc_unm == pytest.approx(locked_unm * c.tip_out_margin_q8 / 256, abs=2)
    assert st.feedforward


def test_a_gear_lost_during_the_tip_out_feed_forward_commands_no_capacity(cal):
    """Neutral reported mid-event (the transmission frame valid, no gear): no calibration,
    so no feed-forward torque; the ECU neither fails nor invents one."""
    xs = [tip(k, press=False) for k in range(40)]
    k = first(trace(cal, xs), TIP_OUT)
    xs[k + 1] = replace(xs[k + 1], gear_raw=0)
    st, out = trace(cal, xs)[k + 1]
    assert out.mode == TIP_OUT and st.tc_unm == 0 and out.clutch_torque_cmd_raw == 0


def test_the_torque_report_saturates_below_the_signals_invalid_value(cal):
    """ClutchTorqueCmd's 65535 means "not available": a capacity beyond the signal's range
    reports 65534 (655.34 N m)."""
    rows = trace(cal, [tip(k) for k in range(20)])
    k = first(rows, TIP_IN)
    st = rows[k][0]._replace(integ=1 << 20)  # K * I far beyond 655 N m
    _, out = step(st, tip(k + 1), cal)
    assert out.mode == TIP_IN and out.clutch_torque_cmd_raw == 65534
    assert IDLE not in {out.mode}


@pytest.mark.parametrize(("rate_raw", "event"), [(4, True), (3, False)])
def test_the_pedal_rate_is_taken_over_the_whole_window(cal, rate_raw, event):
    """``pedal_rate_threshold_raw`` (8 LSB) over ``pedal_window_steps`` (2) periods: a pedal
    rising 4 LSB a period is a press, 3 is not."""
    assert cal.pedal_rate_threshold_raw == 2 * 4 and cal.pedal_window_steps == 2
    xs = [replace(BASE, pedal_raw=31 + rate_raw * max(k - 4, 0),
                  engine_torque_raw=1100 + 10 * rate_raw * max(k - 4, 0),
                  wheel_fl_raw=BASE.wheel_fl_raw + k, wheel_fr_raw=BASE.wheel_fr_raw + k)
          for k in range(30)]
    assert bool({o.mode for _, o in trace(cal, xs)} & set(EVENT)) == event


@pytest.mark.parametrize(("fall_raw", "held"), [(0, "debounce"), (5, "debounce"),
                                                (6, "whole fall")])
def test_the_tip_out_feed_forward_lasts_while_the_engine_torque_still_falls(cal, fall_raw,
                                                                             held):
    """After a tip-out the capacity follows the falling engine torque for at least
    ``debounce_steps`` periods, and on while the torque falls faster than
    ``torque_settled_cnm`` (50 cN m, 5 LSB) a period: exactly 5 LSB is settled."""
    k_det = detection_period(cal, press=False)
    xs = [tip(k, press=False) for k in range(60)]
    t0 = xs[k_det].engine_torque_raw
    xs = [replace(x, engine_torque_raw=max(t0 - fall_raw * (k - k_det), 1000))
          if k > k_det else x for k, x in enumerate(xs)]
    rows = trace(cal, xs)
    ff = [st.feedforward for st, o in rows[k_det:] if o.mode == TIP_OUT]
    assert len(ff) == cal.control_steps and (t0 - 1000) // 6 > len(ff)  # still falling
    expected = cal.debounce_steps + 1 if held == "debounce" else len(ff)
    assert ff[:expected] == [True] * expected and not any(ff[expected:])


def test_a_gain_beyond_the_signals_range_reports_its_ceiling(cal):
    """GainActual's 65535 means "not available": 65534 at most, whatever the calibration."""
    # the largest accepted gain, four times over in a gear scaled by 4.0: 80 000 LSB
    c = replace(cal, gain_tip_in=20_000, gain_max=65_534, schedule=0,
                gears=tuple(replace(g, gain_scale_q8=1024) for g in cal.gears))
    rows = trace(c, [tip(k) for k in range(20)])
    assert max(o.gain_raw for _, o in rows) == 65534
