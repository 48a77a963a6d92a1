"""The friction learnt in events: the flywheel's balance gives the torque the clutch carries;
while it slips that is the capacity of the measured clamp, while it sticks at most that; one
factor on the clamp (mu_c / mu_true) follows, bounded, and a clutch stronger or weaker than
calibrated gets the clamp its torque needs."""

import pytest
from settled import settled

from ecu.calibration import calibrate
from ecu.core import EcuInputs, step
from ecu.friction import (
    FRICTION_SCALE_MAX_Q12,
    FRICTION_SCALE_MIN_Q12,
    FRICTION_SCALE_ONE_Q12,
    carried_torque,
    friction_scale,
    scaled_clamp,
)
from ecu.modes import IDLE
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
OFF = FF.with_changes(friction_rate_q8=0)
S1 = load_scenario("tip-in").with_overrides(duration_s=3.0)
SLIP = 400  # 10.5 rad/s, well clear of the lock band
ONE = FRICTION_SCALE_ONE_Q12


def _clamp_for(torque_nm: float, slip_raw: int = SLIP) -> int:
    """The clamp (0.1 N) that carries ``torque_nm`` at mu_c on the Stribeck curve at ``slip``."""
    needed = torque_nm * 1e6 * FF.clamp_per_unm_q32 / 2**32
    return round(needed * (1 + abs(slip_raw) * FF.friction_stribeck_q16 / 2**16 / 4096))


def test_the_shipped_law_learns_and_the_paper_law_does_not():
    assert FF.friction_rate_q8 > 0
    assert calibrate(vehicle_data(default_params())).friction_rate_q8 == 0
    assert friction_scale(ONE, 50_000_000, 100, SLIP, SLIP, OFF) == ONE


def test_the_carried_torque_is_the_engines_less_what_the_flywheel_took():
    inertia = default_params().flywheel_inertia_kg_m2
    lsb_rad_s = 0.25 * 3.141592653589793 / 30
    dw = 40  # LSB in one period: 104.7 rad/s^2
    expected_nm = 80.0 - inertia * dw * lsb_rad_s / (FF.task_period_us * 1e-6)
    got = carried_torque(2 * 8000, 5000 + dw, 5000, FF)  # 80 N m then and now
    assert got / 1e6 == pytest.approx(expected_nm, abs=0.01)


def test_a_slipping_clutch_weaker_than_calibrated_raises_the_factor_to_its_ratio():
    clamp = _clamp_for(60.0)
    carried = 50_000_000  # the clamp that should carry 60 N m carries 50
    scale = ONE
    for _ in range(40):
        scale = friction_scale(scale, carried, clamp, SLIP, SLIP, FF)
    assert scale == pytest.approx(ONE * 60 / 50, rel=0.005)


def test_a_slipping_clutch_stronger_than_calibrated_lowers_it_and_either_slip_sign_counts():
    clamp = _clamp_for(60.0)
    ahead = friction_scale(ONE, 69_000_000, clamp, SLIP, SLIP, FF)
    behind = friction_scale(ONE, -69_000_000, clamp, -SLIP, -SLIP, FF)
    assert ahead < ONE and ahead == behind


@pytest.mark.parametrize("torque_nm", [20.0, 60.0, 120.0])
def test_the_learner_goes_its_rate_of_the_way_to_the_periods_estimate_whatever_the_clamp(
        torque_nm):
    """A gentle tip-in's clutch learns as fast as a hard one's: a clutch 15 % stronger, one
    period, ``friction_rate_q8`` of the way from 1 to 1/1.15 (before, 30 % of a 1400 N
    clamp's error: half as fast at 20 N m, twice at 120)."""
    carried = int(torque_nm * 1.15e6)
    estimate = ONE * _clamp_for(torque_nm) // _clamp_for(torque_nm * 1.15)
    got = friction_scale(ONE, carried, _clamp_for(torque_nm), SLIP, SLIP, FF)
    assert got == pytest.approx(ONE + (estimate - ONE) * FF.friction_rate_q8 / 256, abs=2)
    assert ONE - got > 0.25 * (ONE - ONE / 1.15)


def test_under_10_nm_the_flywheels_speed_lsb_is_too_coarse_to_teach_the_factor():
    clamp = _clamp_for(5.0)
    assert friction_scale(ONE, 9_000_000, clamp, SLIP, SLIP, FF) == ONE
    assert friction_scale(ONE, 11_000_000, clamp, SLIP, SLIP, FF) < ONE


def test_a_torque_against_the_slip_or_a_slip_near_the_band_teaches_nothing():
    clamp = _clamp_for(60.0)
    assert friction_scale(ONE, -50_000_000, clamp, SLIP, SLIP, FF) == ONE
    low = FF.friction_slip_min_raw - 1
    assert friction_scale(ONE, 50_000_000, clamp, low, SLIP, FF) == ONE
    assert friction_scale(ONE, 50_000_000, clamp, SLIP, low, FF) == ONE


def test_a_stuck_clutch_only_lowers_the_factor_when_it_carries_more_than_it_should_hold():
    clamp = _clamp_for(60.0, slip_raw=0)
    assert friction_scale(ONE, 40_000_000, clamp, 0, 0, FF) == ONE  # holds less: no news
    assert friction_scale(ONE, 66_000_000, clamp, 0, 0, FF) < ONE  # holds more: stronger


def test_the_factor_stays_within_its_bounds():
    fast = FF.with_changes(friction_rate_q8=256)
    weak, strong = ONE, ONE
    for _ in range(20):
        weak = friction_scale(weak, 12_000_000, _clamp_for(60.0), SLIP, SLIP, fast)
        strong = friction_scale(strong, 300_000_000, _clamp_for(60.0), SLIP, SLIP, fast)
    assert (weak, strong) == (FRICTION_SCALE_MAX_Q12, FRICTION_SCALE_MIN_Q12)


def test_the_clamp_scales_by_the_factor_less_its_deadband_within_full_clamp():
    band = FF.friction_deadband_q12
    assert band > 0
    assert scaled_clamp(10_000, ONE + band, FF) == 10_000  # inside the band: as calibrated
    assert scaled_clamp(10_000, ONE - band, FF) == 10_000
    assert scaled_clamp(10_000, ONE * 3 // 4, FF) == round(10_000 * (ONE * 3 // 4 + band) / ONE)
    assert scaled_clamp(10_000, ONE * 5 // 4, FF) == round(10_000 * (ONE * 5 // 4 - band) / ONE)
    assert scaled_clamp(FF.clamp_max_raw, FRICTION_SCALE_MAX_Q12, FF) == FF.clamp_max_raw


def test_a_strong_clutch_on_the_plant_shunts_less_and_a_weak_one_wears_less():
    """S1 with the clutch's friction 15 % above and below the calibration's mu_c: learning
    it cuts the strong clutch's first peak (16.9 -> 6.9 % measured; 10.9 % without the hedge
    of test_friction_hedge) and the weak one's slip energy (2.93 -> 1.48 kJ; 1.43 kJ before
    the planned excess closed on J, whose slower closing slips longer; before the planned
    closing relocked the weak clutch in time, 4.0 -> 1.8 kJ), and leaves the nominal clutch
    within 0.1 point of its first peak. The weak clutch's plan is the nominal one here: on a
    clutch found weak it is longer (test_weak_plan), and slips more for a lower hump (2.09 kJ,
    relock 2.12 s), still less than without the learner."""
    nominal_plan = FF.with_changes(close_weak_span_q12=0)
    learnt, fixed = ({mu: trace_kpis(run(S1, cal, mu_scale=mu)) for mu in (0.85, 1.0, 1.15)}
                     for cal in (nominal_plan, OFF))
    assert fixed[1.15]["shunt_pct"] > 14.0 and learnt[1.15]["shunt_pct"] < 12.0
    assert learnt[0.85]["slip_energy_j"] < 0.55 * fixed[0.85]["slip_energy_j"]
    assert learnt[0.85]["relock_s"] < 2.0
    longer = trace_kpis(run(S1, FF, mu_scale=0.85))
    assert longer["slip_energy_j"] < 0.8 * fixed[0.85]["slip_energy_j"]
    assert longer["relock_s"] < 2.5
    assert learnt[1.0]["shunt_pct"] == pytest.approx(fixed[1.0]["shunt_pct"], abs=0.3)


def test_the_factor_learnt_in_one_event_carries_into_idle_and_the_next():
    """Nothing tells the ECU a clutch is strong before its first slip (S1 at +15 %: 10.9 %
    first peak learning from mu_c without the hedge, 6.9 % with it), so the factor
    is state, kept between events, not reset at idle."""
    st = settled(FF, IDLE, 30, 1000, friction_scale_q12=3560)
    x = EcuInputs(pedal_raw=30, engine_speed_raw=6000, engine_torque_raw=1100,
                  wheel_fl_raw=4000, wheel_fr_raw=4000, trans_speed_raw=6000, gear_raw=1)
    for _ in range(50):
        st, _ = step(st, x, FF)
    assert st.mode == IDLE and st.friction_scale_q12 == 3560
