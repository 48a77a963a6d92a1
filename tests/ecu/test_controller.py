"""Gain programs to the LSB (Eqs. 35-36), clamp command (Eq. 20), anti-windup, re-engagement."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ecu.calibration import calibrate
from ecu.controller import (
    INTEG_AFTER_LIMIT,
    TC_MAX_UNM,
    clamp_command,
    gain,
    integrate,
    integrator_for,
    reengage_accel_offset,
    torque_from_integrator,
)
from ecu.modes import TIP_IN, TIP_IN_BACKLASH, TIP_OUT


def eq35(t):
    return 235 if t <= 0.3 + 1e-12 else 235 + 400 * (t - 0.3)


def eq36(t):
    return 125 if t <= 0.15 + 1e-12 else 125 + 300 * (t - 0.15)


@pytest.mark.parametrize("period_s", [0.010, 0.005])
def test_gain_programs_match_eqs_35_and_36_to_the_lsb(vehicle, period_s):
    cal = calibrate(vehicle, period_s, schedule="paper")
    for t in (0.0, 0.10, 0.14, 0.15, 0.16, 0.20, 0.29, 0.30, 0.31, 0.35, 0.5, 0.7):
        k = int(round(t / period_s))
        assert gain(TIP_IN, k, cal) == int(round(min(eq35(k * period_s), 500) * 10)), t
        assert gain(TIP_IN_BACKLASH, k, cal) == int(round(min(eq36(k * period_s), 500) * 10)), t


def test_constant_gains_are_the_papers(cal):
    assert [gain(m, 50, cal) for m in (TIP_IN, TIP_IN_BACKLASH, TIP_OUT)] == [2500, 1500, 200]


def test_gain_is_capped(cal_paper):
    assert gain(TIP_IN, 100_000, cal_paper) == cal_paper.gain_max


def test_clamp_command_is_eq_20_and_saturates(cal):
    # Tc = 61.2 N m, mu_c = 0.30, r_c = 0.17 m -> 1200 N -> 12000 raw
    assert clamp_command(61_200_000, cal) == 12000
    assert clamp_command(10**9, cal) == cal.clamp_max_raw
    assert clamp_command(-5, cal) == 0


def test_integrator_holds_against_saturation(cal):
    assert integrate(1000, 500, 2500, True, False, cal) == 1000
    assert integrate(1000, -500, 2500, False, True, cal) == 1000
    assert integrate(1000, -500, 2500, False, False, cal) == 500


def test_reengage_offset_slews_and_drops_on_the_final_approach(cal):
    du = 0
    seen = []
    for _ in range(30):
        du = reengage_accel_offset(du, 2000, False, cal)
        seen.append(du)
    assert seen[0] == cal.reengage_du_rate and seen[-1] == cal.reengage_du_max
    assert reengage_accel_offset(cal.reengage_du_max, 10, False, cal) == \
        cal.reengage_du_max - cal.reengage_du_rate
    assert reengage_accel_offset(5000, 0, True, cal) == 5000 + cal.reengage_du_rate


# -- the boundaries of each law, as the design states them ---------------------------------

def test_the_gain_programme_holds_k0_up_to_the_knee_and_rises_right_after(cal_paper):
    c = cal_paper
    assert gain(TIP_IN, c.sched_nobl_steps, cal_paper) == c.sched_nobl_k0
    assert gain(TIP_IN, c.sched_nobl_steps + 1, cal_paper) > c.sched_nobl_k0
    assert gain(TIP_IN, -5, cal_paper) == c.sched_nobl_k0  # before the event: as at it


@pytest.mark.parametrize("mode", [0, 1, 5, 6, 99])  # INIT, IDLE, REENGAGE, FAULT, unknown
def test_outside_a_pedal_event_the_gain_is_zero(cal, cal_paper, mode):
    assert gain(mode, 10, cal) == 0 and gain(mode, 10, cal_paper) == 0


@pytest.mark.parametrize("form", ["after", "inside"])
def test_an_empty_or_negative_integrator_commands_no_torque(vehicle, form):
    c = calibrate(vehicle, 0.010, gain_form=form)
    assert torque_from_integrator(0, 2500, c) == 0
    assert torque_from_integrator(-1000, 2500, c) == 0
    assert torque_from_integrator(10**12, 2500, c) == TC_MAX_UNM


def test_the_integrator_holds_even_against_the_smallest_error_when_saturated(cal):
    assert integrate(1000, 1, 2500, True, False, cal) == 1000
    assert integrate(1000, -1, 2500, False, True, cal) == 1000
    assert integrate(1000, 1, 2500, False, True, cal) > 1000  # the other way it integrates
    assert integrate(1000, -1, 2500, True, False, cal) < 1000


def test_gain_inside_the_integrator_integrates_k_times_e_times_t(vehicle):
    """Gain inside: I += K*e*T, uNm (K in 0.1 N m s/rad, e in mrad/s^2, T = 10 ms)."""
    c = calibrate(vehicle, 0.010, gain_form="inside")
    # K = 250 N m s/rad, e = 2 rad/s^2, T = 0.01 s -> 5 N m = 5e6 uNm
    assert integrate(0, 2000, 2500, False, False, c) == 5_000_000
    assert integrate(7_000_000, -2000, 2500, False, False, c) == 2_000_000
    assert integrate(-TC_MAX_UNM + 10, -2000, 2500, False, False, c) == -TC_MAX_UNM


def test_gain_after_the_integrator_integrates_e_times_t(cal):
    # e = 2 rad/s^2 for 10 ms = 0.02 rad/s = 2000 LSB of 1e-5 rad/s
    assert integrate(0, 2000, 2500, False, False, cal) == 2000
    assert integrate(INTEG_AFTER_LIMIT, 2000, 2500, False, False, cal) == INTEG_AFTER_LIMIT


def test_the_reengage_offset_targets_du_min_from_the_low_slip_threshold_both_ways(cal):
    low = cal.reengage_slip_low_raw
    start = (cal.reengage_du_max + cal.reengage_du_min) // 2
    up, down = start + cal.reengage_du_rate, start - cal.reengage_du_rate
    assert cal.reengage_du_max > cal.reengage_du_min
    for slip in (low, -low, 0):
        assert reengage_accel_offset(start, slip, False, cal) == down, slip
    for slip in (low + 1, -low - 1, -5000):
        assert reengage_accel_offset(start, slip, False, cal) == up, slip


def test_the_escalating_offset_saturates(cal):
    assert reengage_accel_offset(32767, 0, True, cal) == 32767


@given(tc=st.integers(0, TC_MAX_UNM), k=st.integers(1, 5000))
@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # cal is immutable
def test_the_bumpless_integrator_is_the_largest_one_the_torque_allows(cal, tc, k):
    """Gain after the integrator: the largest I with K*I <= Tc, capped at the integrator's
    limit, so the first step commands the torque the locked clutch carries (to one K)."""
    i = integrator_for(tc, k, cal)
    assert 0 <= i <= INTEG_AFTER_LIMIT and i * k <= tc
    assert i == INTEG_AFTER_LIMIT or (i + 1) * k > tc


@pytest.mark.parametrize(("tc", "k", "expected"), [
    (0, 2500, 0), (2499, 2500, 0), (2500, 2500, 1), (7500, 2500, 3), (7499, 2500, 2),
    (5, 1, 5), (TC_MAX_UNM, 1, INTEG_AFTER_LIMIT), (1000, 0, 0), (1000, -3, 0)])
def test_the_bumpless_integrator_at_its_edges(cal, tc, k, expected):
    assert integrator_for(tc, k, cal) == expected


def test_with_the_gain_inside_the_integrator_is_the_torque_itself(vehicle):
    c = calibrate(vehicle, 0.010, gain_form="inside")
    assert integrator_for(123_456, 2500, c) == 123_456
