"""Until the clutch slips in an event, its clamp assumes more friction than learnt
(:func:`ecu.friction.hedged`). The two ways of being wrong are not alike: too little clamp
shows at once as slip, which the learner measures and corrects; too much shows only as a
locked clutch carrying more than planned, and that is the first peak. At the first slip the
learner takes over from the hedged factor, so the clamp does not jump back."""

from settled import settled

from ecu.calibration import calibrate
from ecu.controller import clamp_command
from ecu.core import EcuInputs, step
from ecu.fixed import mul_shift_round
from ecu.friction import FRICTION_SCALE_MIN_Q12, FRICTION_SCALE_ONE_Q12, hedged, scaled_clamp
from ecu.modes import IDLE, TIP_IN, TIP_IN_BACKLASH
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
NONE = FF.with_changes(friction_hedge_q12=FRICTION_SCALE_ONE_Q12)
S1 = load_scenario("tip-in").with_overrides(duration_s=3.0)
ONE = FRICTION_SCALE_ONE_Q12


def test_the_shipped_law_hedges_and_the_paper_law_does_not():
    assert FF.friction_hedge_q12 < ONE
    assert calibrate(vehicle_data(default_params())).friction_hedge_q12 == ONE


def test_before_a_slip_the_factor_is_hedged_after_it_as_learnt():
    share = FF.friction_hedge_q12
    assert hedged(ONE, False, FF) == share
    assert hedged(4_500, False, FF) == mul_shift_round(4_500, share, 12)
    assert hedged(4_500, True, FF) == 4_500
    assert hedged(FRICTION_SCALE_MIN_Q12, False, FF) == FRICTION_SCALE_MIN_Q12  # bounded
    assert hedged(4_500, False, FF.with_changes(friction_rate_q8=0)) == 4_500  # no learner


def _tip_in(scale_q12: int, slipped: bool):
    """A state in the control phase of a tip-in in 1st gear, inputs steady."""
    return settled(FF, TIP_IN, 200, 1900, event_mode=TIP_IN, friction_scale_q12=scale_q12,
                   event_slipped=slipped, tc_unm=50_000_000)


def _inputs(slip_raw: int) -> EcuInputs:
    return EcuInputs(pedal_raw=200, engine_speed_raw=6000 + slip_raw, engine_torque_raw=1900,
                     wheel_fl_raw=4000, wheel_fr_raw=4000, trans_speed_raw=6000, gear_raw=1)


def test_the_clamp_is_hedged_until_the_clutch_slips_and_the_learner_starts_from_the_hedge():
    st, _ = step(_tip_in(ONE, False), _inputs(0), FF)
    assert not st.event_slipped and st.friction_scale_q12 == ONE
    hedge = FF.friction_hedge_q12
    assert st.clamp_raw == scaled_clamp(clamp_command(st.tc_unm, FF), hedge, FF)
    assert st.clamp_raw < scaled_clamp(clamp_command(st.tc_unm, FF), ONE, FF)
    slipping, _ = step(st, _inputs(FF.friction_slip_min_raw), FF)
    assert slipping.event_slipped and slipping.friction_scale_q12 == hedge  # handed over
    assert slipping.clamp_raw == scaled_clamp(clamp_command(slipping.tc_unm, FF), hedge, FF)
    below, _ = step(st, _inputs(FF.friction_slip_min_raw - 1), FF)
    assert not below.event_slipped and below.friction_scale_q12 == ONE


def test_a_factor_learnt_once_the_clutch_slipped_is_not_hedged_again_in_that_event():
    st, _ = step(_tip_in(3_700, True), _inputs(0), FF)
    assert st.event_slipped and st.friction_scale_q12 == 3_700
    assert st.clamp_raw == scaled_clamp(clamp_command(st.tc_unm, FF), 3_700, FF)


def test_a_new_event_hedges_again():
    """A tip-in from idle after an event that slipped (a level car: the backlash mode): the
    flag is cleared at its start."""
    st = settled(FF, IDLE, 30, 1100, event_slipped=True)
    torque = 1100
    for _ in range(40):
        torque = min(torque + 200, 1900)
        x = EcuInputs(pedal_raw=200, engine_speed_raw=6000, engine_torque_raw=torque,
                      wheel_fl_raw=4000, wheel_fr_raw=4000, trans_speed_raw=6000, gear_raw=1)
        st, _ = step(st, x, FF)
        if st.mode != IDLE:
            break
    assert st.mode in (TIP_IN, TIP_IN_BACKLASH) and not st.event_slipped


def test_a_strong_clutch_shunts_over_three_points_less_with_the_hedge():
    """S1 in 1st gear with the friction 15 % above mu_c: the clutch stays locked through the
    ramp (its clamp carries 15 % more than planned) until the learner sees it. Measured first
    peak 12.3 % without the hedge, 8.5 % with it (limit 8 %: a miss of the matrix, S1/g1/mu+15%,
    since hil tune cut the micro-slip target 9.2 -> 7.3 rad/s; 10.9 / 6.9 % before); the
    nominal clutch keeps its 3 % and the paper's wear."""
    strong = {name: trace_kpis(run(S1, cal, mu_scale=1.15)) for name, cal in
              (("hedged", FF), ("none", NONE))}
    assert strong["none"]["shunt_pct"] > 10.0
    assert strong["hedged"]["shunt_pct"] < strong["none"]["shunt_pct"] - 3.0
    nominal = trace_kpis(run(S1, FF))
    assert nominal["shunt_pct"] < 3.0 and nominal["slip_energy_j"] < 1410.0
