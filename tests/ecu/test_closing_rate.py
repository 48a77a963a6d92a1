"""The slip-closing rate limit: the I-correction stops raising the clutch torque while the
slip's magnitude falls faster than a limit, so a correction chasing an acceleration the car
cannot reach (a car heavier than the ECU's model) does not spend the slip at once and hump
the car; in REENGAGE the limit rises with time, so a large slip still closes."""

from dataclasses import replace

import pytest

from ecu.calibration import calibrate
from ecu.controller import closing_too_fast
from ecu.core import EcuInputs, initial_state, step
from ecu.modes import REENGAGE, TIP_IN
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

# without the planned closing (close_plan_steps 0; tests/ecu/test_closing_plan): the
# mechanism here still closes every tip-out, and every tip-in of a calibration without a plan
FF = calibrate(vehicle_data(default_params()), law="feedforward").with_changes(
    close_plan_steps=0, ff_rise_unm=0)  # the closing before the plan, the ramp before the rise
OFF = FF.with_changes(close_rate_control_raw=0, close_rate_reengage_raw=0,
                      close_rate_rise_q8=0)
S1 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=2)


def test_the_shipped_law_limits_closing_and_the_paper_law_does_not():
    assert FF.close_rate_control_raw > 0 and FF.close_rate_reengage_raw > 0
    paper = calibrate(vehicle_data(default_params()))
    assert (paper.close_rate_control_raw, paper.close_rate_reengage_raw) == (0, 0)


@pytest.mark.parametrize("sign", [1, -1])
def test_in_control_a_fall_above_the_limit_is_too_fast_whatever_the_slips_sign(sign):
    limit = FF.close_rate_control_raw
    assert closing_too_fast(sign * 400, sign * (400 - limit - 1), None, FF)
    assert not closing_too_fast(sign * 400, sign * (400 - limit), None, FF)
    assert not closing_too_fast(sign * 400, sign * 420, None, FF)  # opening


def test_a_limit_of_zero_never_holds():
    assert not closing_too_fast(2000, 0, None, OFF)
    assert not closing_too_fast(2000, 0, 0, OFF)


def test_re_engaging_the_limit_starts_no_lower_and_rises_with_time():
    """(hil tune put the re-engaging start down to the control phase's 5.2 rad/s^2.)"""
    start = FF.close_rate_reengage_raw
    assert start >= FF.close_rate_control_raw
    assert closing_too_fast(1000, 1000 - start - 1, 0, FF)
    late = 256 * 2 // FF.close_rate_rise_q8  # steps in: the limit has risen by 2 LSB
    assert not closing_too_fast(1000, 1000 - start - 1, late, FF)


def _state_in(mode, cal, slip_prev_raw):
    """A state mid-event (in ``mode``, past the ramp and the window) with an integrator
    and a torque to move; inputs where the car does not accelerate (u > y) and the clutch
    slips 26 rad/s (above the micro-slip target), so both phases' errors are positive."""
    fresh = initial_state(cal)
    st = fresh._replace(
        mode=mode, event_mode=TIP_IN, steps=5, event_steps=200, integ=1000,
        tc_unm=60_000_000, clamp_raw=3000, ff_start_unm=40_000_000, slip_prev_raw=slip_prev_raw,
        wheel_hist=(16_000,) * len(fresh.wheel_hist), pedal_hist=(100,) * len(fresh.pedal_hist))
    x = EcuInputs(pedal_raw=100, engine_speed_raw=9000, engine_torque_raw=1900,
                  wheel_fl_raw=8000, wheel_fr_raw=8000, trans_speed_raw=9000 - 1000, gear_raw=2)
    return st, x


@pytest.mark.parametrize("mode", [TIP_IN, REENGAGE])
def test_the_integrator_holds_while_the_slip_closes_too_fast_and_moves_otherwise(mode):
    fast, x = _state_in(mode, FF, slip_prev_raw=1000 + 40)  # 40 LSB per period: too fast
    slow, _ = _state_in(mode, FF, slip_prev_raw=1000 + 1)
    held, _ = step(fast, x, FF)
    moved, _ = step(slow, x, FF)
    assert held.integ == fast.integ
    assert moved.integ > slow.integ
    assert moved.slip_prev_raw == held.slip_prev_raw == 1000  # remembered for the next period


def test_a_heavy_car_no_longer_humps_and_still_relocks():
    """S1 in 2nd gear with a gross car (1850 kg, the ECU's model is 1400 kg): without the
    limit the correction closes the slip within the control phase and the car humps ~10 %;
    with it the hump stays near the 5 % target and the clutch still relocks in time."""
    gross = replace(default_params(), mass_kg=1850.0)
    limited = trace_kpis(run(S1, FF, gross))
    unlimited = trace_kpis(run(S1, OFF, gross))
    assert unlimited["hump_pct"] > 8.0
    assert limited["hump_pct"] < 6.0
    assert limited["relock_s"] is not None and limited["relock_s"] < 2.5
