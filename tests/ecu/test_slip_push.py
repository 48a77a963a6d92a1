"""The micro-slip term's push in control is limited to a fraction of the feed-forward torque:
any torque above the feed-forward one lifts the car above the acceleration it settles at, so
a slip far above the target (S2 crosses its backlash with ~30 rad/s) must not push the whole
P-term onto the wheels; pulling back, below the target, stays unlimited. In a tip-in whose
car already accelerates above its target the limit is lower: the push there only lifts the
car (the first peak), while a car behind its target (heavier than the model) needs it; that
holds across the backlash too."""

import pytest

from ecu.calibration import calibrate
from ecu.controller import slip_push
from hil.analysis.kpi import trace_kpis
from hil.params import build_calibration
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

# without the planned closing (close_plan_steps 0; tests/ecu/test_closing_plan): the
# mechanism here still closes every tip-out, and every tip-in of a calibration without a plan
FF = calibrate(vehicle_data(default_params()), law="feedforward").with_changes(
    close_plan_steps=0, ff_rise_unm=0)  # the closing before the plan, the ramp before the rise
UNLIMITED = FF.with_changes(slip_push_max_q8=0, slip_push_ahead_q8=0)  # no limit, ahead or not


def test_the_shipped_law_limits_the_push_and_zero_means_no_limit():
    assert 0 < FF.slip_push_max_q8 < 256
    assert slip_push(9_000_000, 60_000_000, UNLIMITED) == 9_000_000


@pytest.mark.parametrize("push_unm", [1_000_000, 9_000_000])
def test_a_push_is_at_most_its_fraction_of_the_feedforward_torque(push_unm):
    limit = round(60_000_000 * FF.slip_push_max_q8 / 256)
    assert slip_push(push_unm, 60_000_000, FF) == min(push_unm, limit)


def test_pulling_back_is_never_limited_and_no_feedforward_allows_no_push():
    assert slip_push(-9_000_000, 60_000_000, FF) == -9_000_000
    assert slip_push(5_000_000, -1_000_000, FF) == 0
    assert slip_push(1, -1_000_000, FF) == 0  # not even 1 uNm
    whole = FF.with_changes(slip_push_max_q8=256)  # a share of 1.0: the push <= the torque
    assert slip_push(5, -1, whole) == 0
    assert slip_push(5, 1, whole) == 1


def test_a_car_ahead_of_its_target_gets_the_lower_share_and_zero_means_the_same():
    assert 0 < FF.slip_push_ahead_q8 < FF.slip_push_max_q8
    ahead = round(60_000_000 * FF.slip_push_ahead_q8 / 256)
    assert slip_push(9_000_000, 60_000_000, FF, ahead=True) == ahead
    same = FF.with_changes(slip_push_ahead_q8=0)
    assert slip_push(9_000_000, 60_000_000, same, ahead=True) == \
        slip_push(9_000_000, 60_000_000, FF, ahead=False) > ahead


def test_the_smallest_share_still_limits():
    """A share of 1/256, ahead or not, limits the push to 1/256 of the feed-forward torque."""
    tiny_ahead = FF.with_changes(slip_push_ahead_q8=1)
    tiny = FF.with_changes(slip_push_max_q8=1, slip_push_ahead_q8=0)
    assert slip_push(9_000_000, 60_000_000, tiny_ahead, ahead=True) == round(60_000_000 / 256)
    assert slip_push(9_000_000, 60_000_000, tiny) == round(60_000_000 / 256)


T130 = load_scenario("tip-in").with_overrides(duration_s=3.0, torque_to_nm=130.0,
                                              engine_speed_rpm=1000.0)


def test_the_lower_share_ahead_takes_t130s_first_peak_inside_the_nominal_target():
    """T130 (10 -> 130 N m, 1st gear): the push at 6.25 % lifts the car 4.3 % above the
    acceleration it settles at; at 3.9 % once ahead of the target, 1.9 %."""
    shipped, same = (trace_kpis(run(T130, cal)) for cal in
                     (FF, FF.with_changes(slip_push_ahead_q8=0)))
    assert same["shunt_pct"] > 4.0
    assert shipped["shunt_pct"] < 3.0


def test_a_heavy_car_behind_its_target_keeps_the_whole_push():
    """S1 in a fully loaded car (1850 kg against the ECU's 1400): the lower share in every
    case leaves the slip larger and the closing humps 7.0 %; the car lags its target, so
    the shipped law keeps the 6.25 % there and the hump is 6.3 % (measured against the
    locked tail)."""
    s1 = load_scenario("tip-in").with_overrides(duration_s=3.0)
    always_low = FF.with_changes(slip_push_max_q8=FF.slip_push_ahead_q8, slip_push_ahead_q8=0)
    shipped, low = (trace_kpis(run(s1, cal, mass_kg=1850.0)) for cal in (FF, always_low))
    assert low["hump_pct"] > shipped["hump_pct"] + 0.5


def test_s2_no_longer_overshoots_the_acceleration_it_settles_at():
    """S2 (-10 -> 70 N m across the backlash, 1st gear): the unlimited push lifts the car
    9 % above its final acceleration; limited, the first peak stays inside the nominal 3 %
    target, and the clutch still relocks (at the cost of more slip: 1546 -> 1854 J)."""
    s2 = load_scenario("tip-in-backlash").with_overrides(duration_s=3.0)
    limited, unlimited = (trace_kpis(run(s2, cal)) for cal in (FF, UNLIMITED))
    assert unlimited["shunt_pct"] > 8.0
    assert limited["shunt_pct"] < 3.0
    assert limited["relock_s"] is not None and limited["relock_s"] < 2.0


def test_a_backlash_tip_in_ahead_of_its_target_gets_the_lower_share_too():
    """S2 (across the backlash, 1st gear) on a clutch 15 % stronger than calibrated: once the
    shaft lands the car runs ahead of its target, and the whole push lifted its first peak to
    8.4 %, over the 8 % target; at the lower share, 6.8 % (measured, the shipped
    calibration; with the friction learnt in fewer periods 7.0 against 5.6 %). The cost is
    the nominal S2's hump, 6.36 -> 6.49 % (read against matrix v3's fitted line): its slip
    is spent later."""
    shipped = build_calibration({})
    whole = shipped.with_changes(slip_push_ahead_q8=shipped.slip_push_max_q8)
    s2 = load_scenario("tip-in-backlash").with_overrides(duration_s=3.0)
    lower, full = (trace_kpis(run(s2, cal, mu_scale=1.15)) for cal in (shipped, whole))
    assert full["shunt_pct"] > lower["shunt_pct"] + 1.0 and lower["shunt_pct"] < 8.0
