"""Gain programs to the LSB (Eqs. 35-36), clamp command (Eq. 20), anti-windup, re-engagement."""

import pytest

from ecu.calibration import calibrate
from ecu.controller import clamp_command, gain, integrate, reengage_accel_offset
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
