"""The micro-slip target per gear: each gear's share of the calibration's target. The target
damps the first peak and, falling to 0 as the clutch closes, is where the re-engagement hump
comes from (the P-term rises by kp x target); above 1st gear the first peak has margin and
the hump has not, so 2nd and 3rd gear slip less."""

from dataclasses import replace

from unplanned import UNPLANNED_FF

from ecu.calibration import calibrate
from ecu.controller import slip_closing, slip_error
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = UNPLANNED_FF  # without the planned closing (tests/ecu/unplanned.py)
FULL = FF.with_changes(gears=tuple(replace(g, slip_target_q8=256) for g in FF.gears))


def test_first_gear_keeps_the_whole_target_and_the_higher_gears_a_share():
    shares = {g.gear: g.slip_target_q8 for g in FF.gears}
    assert shares[1] == 256 and 0 < shares[2] < 256 and 0 < shares[3] < 256
    assert all(g.slip_target_q8 == 256 for g in calibrate(vehicle_data(default_params())).gears)


def test_the_slip_error_is_measured_from_the_gears_target():
    second = FF.gear(2)
    target = round(FF.slip_target_raw * second.slip_target_q8 / 256)
    assert slip_error(1000, None, FF, second) == 1000 - target
    assert slip_error(-1000, None, FF, second) == 1000 - target  # by magnitude
    assert slip_error(1000, None, FF) == 1000 - FF.slip_target_raw  # no gear: the whole target


def test_a_gentle_tip_in_in_second_gear_humps_less_with_the_gears_share():
    """T50 (10 -> 50 N m) in 2nd gear: 8.32 % hump with the whole target, 7.37 % with the
    gear's share (measured against the locked tail), the first peak still 0 and the relock
    no later."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=2, torque_to_nm=50.0)
    shared, full = (trace_kpis(run(t50, cal)) for cal in (FF, FULL))
    assert full["hump_pct"] > shared["hump_pct"] + 0.5
    assert shared["shunt_pct"] < 1.0
    assert shared["relock_s"] <= full["relock_s"] + 0.02


def test_without_a_gear_the_target_falls_and_closes_at_the_laws_rate():
    """No valid gear: the fall's factor and the closing integral's scale are 1.0."""
    steps = 30
    left = max(0, 65536 - steps * FF.slip_release_q16)
    assert slip_error(1000, steps, FF) == 1000 - round(FF.slip_target_raw * left / 65536)
    assert slip_closing(1000, steps, None, FF) == slip_error(1000, steps, FF)
    rescaled = FF.with_changes(gears=tuple(replace(g, slip_scale_q8=512) for g in FF.gears))
    assert slip_closing(1000, steps, rescaled.gear(1), rescaled) == \
        2 * slip_error(1000, steps, rescaled, rescaled.gear(1))


def test_third_gears_target_falls_slower_than_the_lower_gears():
    factors = {g.gear: g.slip_release_q8 for g in FF.gears}
    assert factors[1] == factors[2] == 256 and 0 < factors[3] < 256
    third, first = FF.gear(3), FF.gear(1)
    steps = 65536 // FF.slip_release_q16 // 2  # into the re-engagement: half the fall
    target3 = 1000 - slip_error(1000, steps, FF, third)
    target1 = 1000 - slip_error(1000, steps, FF, first)
    whole3 = 1000 - slip_error(1000, None, FF, third)
    whole1 = 1000 - slip_error(1000, None, FF, first)
    assert target3 / whole3 > target1 / whole1 > 0.0  # a larger share of it left


def test_a_gentle_tip_in_in_third_gear_humps_less_over_the_slower_fall():
    """T50 in 3rd gear slips at its target when control ends, so it closes as the target
    falls: over 0.49 s an 8.17 % hump, over 0.67 s 6.57 % (measured against the locked
    tail), relocked by 1.35 s."""
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=3, torque_to_nm=50.0)
    fast = FF.with_changes(gears=tuple(replace(g, slip_release_q8=256) for g in FF.gears))
    slow, quick = (trace_kpis(run(t50, cal)) for cal in (FF, fast))
    assert quick["hump_pct"] > slow["hump_pct"] + 1.0
    assert quick["relock_s"] < slow["relock_s"] <= 1.5
