"""The control phase's length per event: a tip-in whose engine torque step is above the knee
re-engages a period earlier per ``control_cnm_per_step`` of it, never before
``control_min_steps``. Closing the slip spends If x slip of angular momentum as clutch torque
above the locked torque; a large step slips more and has the larger hump budget (5 % of the
step), and it relocks within 1.5 s only if the closing starts earlier."""

from dataclasses import replace

from unplanned import UNPLANNED_FF

from ecu.calibration import Calibration, calibrate
from ecu.controller import control_steps_for
from ecu.modes import TIP_IN, TIP_IN_BACKLASH, TIP_OUT
from ecu.reference_phase import control_periods
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = UNPLANNED_FF  # without the planned closing (tests/ecu/unplanned.py)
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


def test_first_gear_cuts_its_control_phase_one_and_seven_eighths_times_as_much():
    first, second = FF.gear(1), FF.gear(2)
    assert first.control_cut_q8 == 480 and second.control_cut_q8 == FF.gear(3).control_cut_q8 == 256
    above = FF.control_knee_cnm + 4 * FF.control_cnm_per_step
    assert control_steps_for(TIP_IN, above, FF, second) == FF.control_steps - 4
    assert control_steps_for(TIP_IN, above, FF, first) == FF.control_steps - 7  # 7.5 down
    most = FF.control_steps - FF.control_min_steps  # 12 periods in 2nd gear, 22.5 in 1st
    assert control_steps_for(TIP_IN, 10**9, FF, first) == FF.control_steps - 23 == \
        FF.control_steps - (most * 480 + 128) // 256  # half up
    assert control_steps_for(TIP_IN, 10**9, FF, second) == FF.control_min_steps


def test_a_tip_out_and_the_papers_law_keep_the_fixed_phase():
    assert control_steps_for(TIP_OUT, 10**6, FF) == FF.control_steps
    paper = calibrate(vehicle_data(default_params()))
    assert paper.control_cnm_per_step == 0
    assert control_steps_for(TIP_IN, 10**6, paper) == paper.control_steps


def test_the_float_twin_counts_the_same_periods():
    for gear in (1, 2, 3):
        for step_cnm in range(-2000, 20_000, 37):
            assert control_periods(FF, TIP_IN, step_cnm / 100, gear) == control_steps_for(
                TIP_IN, step_cnm, FF, FF.gear(gear)), (gear, step_cnm)
    assert control_periods(FF, TIP_OUT, 150.0, 1) == FF.control_steps


def test_a_large_tip_in_in_second_gear_relocks_within_the_target_only_closing_earlier():
    """S1 (10 -> 90 N m) in 2nd gear: 1.54 s to relock with the fixed 0.72 s phase, 1.5 s or
    less with the shortened one (measured 1.48 s); closing earlier costs under half a point
    of hump (5.02 against 4.95 %, measured against the locked tail)."""
    s1 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=2)
    short, fixed = (trace_kpis(run(s1, cal)) for cal in (FF, FIXED))
    assert fixed["relock_s"] > 1.5 >= short["relock_s"]
    assert short["hump_pct"] < fixed["hump_pct"] + 0.5


def test_first_gear_relocks_within_the_target_only_with_its_larger_cut():
    """T130 (10 -> 130 N m) in 1st gear: 1.61 s to relock with 2nd gear's cut and 1.51 s
    with 1.5x, 1.47 s with the shipped 1.875x (measured), and the same hump within 0.1
    point for it (6.05 against 6.01 and 6.03 %, against the rigid car); S1 relocks in time
    too."""
    def with_cut(q8: int) -> Calibration:
        return FF.with_changes(gears=tuple(replace(g, control_cut_q8=q8) if g.gear == 1
                                           else g for g in FF.gears))
    t130 = load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1, torque_to_nm=130.0,
                                                  engine_speed_rpm=1000.0)
    cut = trace_kpis(run(t130, FF))
    for weaker in (256, 384):
        kpis = trace_kpis(run(t130, with_cut(weaker)))
        assert kpis["relock_s"] > 1.5 >= cut["relock_s"]
        assert cut["hump_pct"] <= kpis["hump_pct"] + 0.1
    s1 = trace_kpis(run(load_scenario("tip-in").with_overrides(duration_s=3.0, gear=1), FF))
    assert s1["relock_s"] <= 1.5


def test_a_gentle_tip_in_at_the_knee_runs_exactly_as_with_the_fixed_phase():
    t50 = load_scenario("tip-in").with_overrides(duration_s=3.0, torque_to_nm=50.0)
    short, fixed = (trace_kpis(run(t50, cal)) for cal in (FF, FIXED))
    assert short == fixed
