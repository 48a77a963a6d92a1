"""The control phase's length per event: a tip-in whose engine torque step is above the knee
re-engages a period earlier per ``control_cnm_per_step`` of it, never before
``control_min_steps``. Closing the slip spends If x slip of angular momentum as clutch torque
above the locked torque; a large step slips more and has the larger hump budget (5 % of the
step), and it relocks within 1.5 s only if the closing starts earlier."""

from ecu.calibration import calibrate
from ecu.controller import control_steps_for
from ecu.modes import TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.reference_phase import control_periods
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
FIXED = FF.with_changes(control_cnm_per_step=0)


def test_a_step_up_to_the_knee_controls_for_the_whole_phase():
    for step_cnm in (-5000, 0, FF.control_knee_cnm):
        assert control_steps_for(TIP_IN, step_cnm, FF) == FF.control_steps


def test_each_step_of_torque_above_the_knee_ends_the_control_a_period_earlier():
    per = FF.control_cnm_per_step
    above = FF.control_knee_cnm + 3 * per
    assert control_steps_for(TIP_IN, above, FF) == FF.control_steps - 3
    assert control_steps_for(TIP_IN_BACKLASH, above + per - 1, FF) == FF.control_steps - 3
    assert control_steps_for(TIP_IN, above + per, FF) == FF.control_steps - 4


def test_the_phase_never_falls_below_its_floor_nor_grows_past_control_steps():
    assert control_steps_for(TIP_IN, 10**9, FF) == FF.control_min_steps
    longer_floor = FF.with_changes(control_min_steps=FF.control_steps + 50)
    assert control_steps_for(TIP_IN, 10**9, longer_floor) == FF.control_steps


def test_a_tip_out_and_the_papers_law_keep_the_fixed_phase():
    assert control_steps_for(TIP_OUT, 10**6, FF) == FF.control_steps
    paper = calibrate(vehicle_data(default_params()))
    assert paper.control_cnm_per_step == 0
    assert control_steps_for(TIP_IN, 10**6, paper) == paper.control_steps


def test_the_float_twin_counts_the_same_periods():
    for step_cnm in range(-2000, 20_000, 37):
        assert control_periods(FF, TIP_IN, step_cnm / 100) == control_steps_for(
            TIP_IN, step_cnm, FF)
    assert control_periods(FF, TIP_OUT, 150.0) == FF.control_steps


def test_a_large_tip_in_in_second_gear_relocks_within_the_target_only_closing_earlier():
    """S1 (10 -> 90 N m) in 2nd gear: 1.53 s to relock with the fixed 0.72 s phase, 1.5 s or
    less with the shortened one (measured 1.47 s), its hump below 5 % either way."""
    s1 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=2)
    short, fixed = (trace_kpis(run(s1, cal)) for cal in (FF, FIXED))
    assert fixed["relock_s"] > 1.5 >= short["relock_s"]
    assert short["hump_pct"] < 5.0


def test_a_gentle_tip_in_at_the_knee_runs_exactly_as_with_the_fixed_phase():
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, torque_to_nm=50.0)
    short, fixed = (trace_kpis(run(t50, cal)) for cal in (FF, FIXED))
    assert short == fixed
